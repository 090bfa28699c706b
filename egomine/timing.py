"""Where a stage's CPU time goes: seconds per operation (decode, features, matching, estimation,
segmentation), accumulated per process around the calls that cost, and stored in each record
(``ResultRecord.profile``) beside its CPU seconds, so ``egomine bench`` can show what each change
costs. Floor 1: imports nothing of egomine. CPU time (``time.process_time``) counts the threads
OpenCV may start; the wrapper's own cost is about a microsecond a call.
"""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Iterator
from contextlib import contextmanager

OPERATIONS = ("decode", "features", "matching", "estimation", "segmentation")
_spent: dict[str, float] = defaultdict(float)


@contextmanager
def timed(operation: str) -> Iterator[None]:
    """Count the CPU time of the block against ``operation``."""
    t0 = time.process_time()
    try:
        yield
    finally:
        _spent[operation] += time.process_time() - t0


class Profile:
    """CPU seconds of a stretch of work: in all, and per operation (``start`` ... ``stop``)."""

    def __init__(self) -> None:
        self._cpu0 = time.process_time()
        self._before = dict(_spent)

    def stop(self) -> dict[str, float]:
        out = {"cpu": round(time.process_time() - self._cpu0, 4)}
        for op, v in _spent.items():
            d = v - self._before.get(op, 0.0)
            if d > 0:
                out[op] = round(d, 4)
        return out
