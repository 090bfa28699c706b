"""What a stage's ``run`` returns, and the exception shared code raises to skip an item."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np


def jsonable(value: Any) -> Any:
    """numpy scalars/arrays and tuples to plain JSON values (stage data and numbers).

    Floats are rounded to 6 decimals so that results do not depend on the last bits of a
    platform's arithmetic; non-finite floats become None (JSON has no NaN).
    """
    t = type(value)
    if t is float:
        return round(value, 6) if math.isfinite(value) else None
    if t is int or t is str or t is bool or value is None:
        return value
    if t is dict:
        return {str(k): jsonable(v) for k, v in value.items()}
    if t is list or t is tuple:
        return _sequence(value)
    if isinstance(value, np.ndarray):
        return _sequence(value.tolist())
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating | float):
        return jsonable(float(value))
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return _sequence(value)
    return value


def _sequence(values: list | tuple) -> list:
    # Boxes, points and per-frame rows are lists of plain floats and ints: those are converted
    # here, without a call per number (a record holds tens of thousands); anything else recurses.
    out = []
    for v in values:
        t = type(v)
        if t is float:
            out.append(round(v, 6) if math.isfinite(v) else None)
        elif t is int or t is str or t is bool or v is None:
            out.append(v)
        else:
            out.append(jsonable(v))
    return out


@dataclass
class Outcome:
    status: str  # ok | skipped
    data: dict[str, Any] = field(default_factory=dict)
    blobs: dict[str, bytes] = field(default_factory=dict)
    reason: str | None = None
    numbers: dict[str, Any] = field(default_factory=dict)


def ok(data: dict[str, Any] | None = None, blobs: dict[str, bytes] | None = None, **numbers: Any) -> Outcome:
    return Outcome("ok", jsonable(data or {}), dict(blobs or {}), None, jsonable(numbers))


def skip(reason: str, **numbers: Any) -> Outcome:
    return Outcome("skipped", reason=reason, numbers=jsonable(numbers))
