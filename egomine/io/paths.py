"""Safe ids and paths: dataset ids become path parts, so they are checked before use."""

from __future__ import annotations

import re
from pathlib import Path

_ID = re.compile(r"[A-Za-z0-9_.:-]+")


def validate_id(value: str, what: str) -> str:
    """``value`` if it is a safe id (``[A-Za-z0-9_.:-]``, no ``..``); else ValueError naming ``what``."""
    if not isinstance(value, str) or not _ID.fullmatch(value) or ".." in value:
        raise ValueError(f"invalid {what} {value!r}: ids may use only letters, digits and _ . : - (no '..')")
    return value


def safe_join(root: Path, *parts: str) -> Path:
    """Join ``parts`` under ``root``, refusing absolute parts and ``..`` components.

    The check is on the names, not on where symlinks lead: a participant folder, an annotation
    CSV or a frames folder the user linked in from another disk is followed (their layout, their
    links), while a ``../`` in a name read from a file or manifest can never climb out of ``root``.
    The result is ``root`` (made absolute, its own links resolved) joined with the parts as given.
    """
    base = Path(root).resolve()
    names: list[str] = []
    for part in parts:
        text = str(part)
        if Path(text).is_absolute():
            raise ValueError(f"absolute path part {text!r} refused under {base}")
        if ".." in re.split(r"[\\/]", text):
            raise ValueError(f"path {'/'.join(map(str, parts))!r} escapes {base} ('..' refused)")
        names.extend(n for n in text.split("/") if n not in ("", "."))
    return base.joinpath(*names)
