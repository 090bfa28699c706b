"""Safe ids and paths: dataset ids become path parts, so they are checked before use."""

from __future__ import annotations

import os
import re
from pathlib import Path

_ID = re.compile(r"[A-Za-z0-9_.:-]+")


def validate_id(value: str, what: str) -> str:
    """``value`` if it is a safe id (``[A-Za-z0-9_.:-]``, no ``..``); else ValueError naming ``what``."""
    if not isinstance(value, str) or not _ID.fullmatch(value) or ".." in value:
        raise ValueError(f"invalid {what} {value!r}: ids may use only letters, digits and _ . : - (no '..')")
    return value


def safe_join(root: Path, *parts: str) -> Path:
    """Join ``parts`` under ``root`` and refuse any result (after resolving symlinks) outside ``root``."""
    base = Path(root).resolve()
    for part in parts:
        if Path(part).is_absolute():
            raise ValueError(f"absolute path part {part!r} refused under {base}")
    target = base.joinpath(*parts).resolve()
    if target != base and base not in target.parents:
        raise ValueError(f"path {'/'.join(parts)!r} escapes {base}")
    return target


def atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to a temporary file beside ``path``, flush it to disk and rename it into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
