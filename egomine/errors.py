"""Errors that name what is wrong and where: a file and line, or a manifest field."""

from __future__ import annotations

from pathlib import Path


class EgomineError(Exception):
    """Base of the errors egomine reports to users (printed without a traceback by the CLI)."""


class InputError(EgomineError, ValueError):
    """Bad input data: the message names the file and, where there is one, the line."""

    def __init__(self, path: str | Path, message: str, line: int | None = None):
        self.path = str(path)
        self.line = line
        self.reason = message
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {message}")


class ManifestError(EgomineError, ValueError):
    """A manifest field is missing, mistyped or points nowhere; the message names the field."""

    def __init__(self, field: str, message: str, path: str | Path | None = None):
        self.field = field
        self.path = str(path) if path else None
        prefix = f"{self.path}: " if self.path else ""
        super().__init__(f"{prefix}{field}: {message}")


class StoreError(EgomineError, OSError):
    """The store cannot be used (not a folder, not writable, disk full); the message names the path."""


# Exit codes of ``egomine run`` (and of the other commands where they apply); README "Exit codes".
EXIT_OK = 0  # every selected item ended ok, or skipped for a reason of its data
EXIT_PROBLEMS = 1  # `egomine check` found problems in the data
EXIT_REFUSED = 2  # refused before or during work: bad command line, manifest, input file or store
EXIT_ITEMS_FAILED = 3  # the run finished but some items failed (exceptions); the first reasons are printed
EXIT_NOTHING_PRODUCED = 4  # no item reached the target (no items, none matched --items, 0 shards written)
EXIT_INTERRUPTED = 130
