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
