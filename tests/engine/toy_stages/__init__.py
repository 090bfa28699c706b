"""A three-stage toy pipeline for engine tests: items -> double -> total (and a side branch)."""

CALLS: list[tuple[str, str]] = []
BROKEN: set[str] = set()  # item ids on which ``double`` raises, outside its params (a bug, a lost file)
