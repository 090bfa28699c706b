"""A three-stage toy pipeline for engine tests: items -> double -> total (and a side branch)."""

CALLS: list[tuple[str, str]] = []
