"""Review decisions: accept or reject mined samples without touching their shards.

Each decision is a file of its own, ``<store>/decisions/<sample_id>/<seq>.json`` (``seq`` zero-padded,
1, 2, ...), created exclusively and never rewritten: the folder is an append-only log. The current
decision of a sample replays its log in order — ``accept`` and ``reject`` push, ``undo`` pops the
latest push — so the latest decision wins and an undo restores the one before it.

Decisions are keyed by sample id only, never by stage keys: re-running or re-mining the pipeline
(new parameters, new shards) keeps them, and exports drop rejected samples (``egomine export``).
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from egomine.engine.context import check_item_id
from egomine.errors import EgomineError, InputError

ACTIONS = ("accept", "reject", "undo")
STATE = {"accept": "accepted", "reject": "rejected"}


@dataclass(frozen=True)
class Decision:
    sample_id: str
    seq: int
    action: str  # accept | reject | undo
    reason: str  # "manual", or the rule, e.g. "quality 0.31 < 0.4"
    time: str  # UTC, ISO 8601: when a person or rule decided (an audit trail, not part of any key)


def decisions_dir(store_root: str | Path) -> Path:
    return Path(store_root) / "decisions"


def _log(store_root: str | Path, sample_id: str) -> list[Decision]:
    folder = decisions_dir(store_root) / sample_id
    out = []
    for path in sorted(folder.glob("*.json")) if folder.is_dir() else []:
        try:
            d = json.loads(path.read_bytes())
            dec = Decision(**d)
            if dec.action not in ACTIONS or dec.sample_id != sample_id:
                raise ValueError(f"bad action {dec.action!r} or sample id {dec.sample_id!r}")
        except (ValueError, TypeError) as e:
            raise InputError(path, f"unreadable review decision: {e}") from e
        out.append(dec)
    return sorted(out, key=lambda d: d.seq)


def _append(store_root: str | Path, sample_id: str, action: str, reason: str) -> Decision:
    """Write the next decision of a sample; the exclusive link means two reviewers never overwrite."""
    folder = decisions_dir(store_root) / check_item_id(sample_id)
    folder.mkdir(parents=True, exist_ok=True)
    seq = max((d.seq for d in _log(store_root, sample_id)), default=0) + 1
    now = datetime.now(UTC).isoformat(timespec="seconds")
    while True:
        dec = Decision(sample_id, seq, action, reason, now)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", dir=folder)
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(json.dumps(dec.__dict__, sort_keys=True).encode())
                fh.flush()
                os.fsync(fh.fileno())
            os.link(tmp, folder / f"{seq:08d}.json")  # fails if that seq exists: never a partial or lost file
            return dec
        except FileExistsError:
            seq += 1
        finally:
            os.unlink(tmp)


def _current(log: list[Decision]) -> str | None:
    stack: list[str] = []
    for d in log:
        if d.action == "undo":
            if stack:
                stack.pop()
        else:
            stack.append(STATE[d.action])
    return stack[-1] if stack else None


def decisions(store_root: str | Path) -> dict[str, str]:
    """Current decision per reviewed sample: ``"accepted"`` or ``"rejected"`` (undone ones are absent)."""
    root = decisions_dir(store_root)
    out = {}
    for folder in sorted(root.iterdir()) if root.is_dir() else []:
        if folder.is_dir():
            state = _current(_log(store_root, folder.name))
            if state is not None:
                out[folder.name] = state
    return out


def history(store_root: str | Path, sample_id: str) -> list[Decision]:
    """Every decision ever made for a sample, oldest first."""
    return _log(store_root, sample_id)


def review(store_root: str | Path, accept: Iterable[str] = (), reject: Iterable[str] = (),
           threshold: float | None = None, undo: Iterable[str] = (),
           qualities: dict[str, float] | None = None) -> list[Decision]:
    """Record decisions and return them. ``threshold`` rejects every sample of ``qualities`` (sample id ->
    quality) below it that has no current decision, so a person's accept is never overridden by the rule.
    Ids are checked against ``qualities`` when it is given. Undo runs first, then accept, reject, threshold."""
    accept, reject, undo = list(accept), list(reject), list(undo)
    both = set(accept) & set(reject)
    if both:
        raise EgomineError(f"review: both accepted and rejected: {', '.join(sorted(both))}")
    if qualities is not None:
        unknown = sorted(set(accept + reject + undo) - set(qualities))
        if unknown:
            raise EgomineError(f"review: not in the shard index: {', '.join(unknown)}")
    if threshold is not None and qualities is None:
        raise EgomineError("review: a quality threshold needs the samples' qualities (the shard index)")
    for sid in accept + reject + undo:
        try:
            check_item_id(sid)
        except ValueError as e:
            raise EgomineError(f"review: {e}") from None
    out = [_append(store_root, s, "undo", "manual") for s in undo]
    out += [_append(store_root, s, "accept", "manual") for s in accept]
    out += [_append(store_root, s, "reject", "manual") for s in reject]
    if threshold is not None:
        current = decisions(store_root)
        out += [_append(store_root, s, "reject", f"quality {q:.4f} < {threshold}")
                for s, q in sorted((qualities or {}).items()) if q < threshold and s not in current]
    return out


def summary(store_root: str | Path, sample_ids: Iterable[str]) -> dict[str, Any]:
    """Counts of accepted / rejected / unreviewed among ``sample_ids``."""
    dec = decisions(store_root)
    ids = list(sample_ids)
    return {"accepted": sum(dec.get(s) == "accepted" for s in ids),
            "rejected": sum(dec.get(s) == "rejected" for s in ids),
            "unreviewed": sum(s not in dec for s in ids)}
