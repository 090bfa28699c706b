"""Running one item: its stages in DAG order, each result looked up by its key first and computed
(then written to the store, objects before the record) only when it is missing or retried; and
the dataset stage, which yields the items. The executors call ``process_item`` in whatever
process they run the item in.
"""

from __future__ import annotations

import json
import logging
import time
import traceback
from pathlib import Path

from egomine.engine.context import DATASET_ITEM, Item, RunContext, StageContext, StageResult, check_item_id
from egomine.engine.itemkeys import dataset_key, item_key, key_material
from egomine.engine.outcome import Outcome, jsonable
from egomine.engine.recindex import token_str
from egomine.engine.stage import StageSpec
from egomine.engine.store import CorruptObjectError, ResultRecord
from egomine.errors import EgomineError
from egomine.fileio import Token, atomic_write
from egomine.timing import Profile

log = logging.getLogger(__name__)


class RunAborted(EgomineError, RuntimeError):
    """--fail-fast stopped the run at a failed item."""


# What one stage of one item ended as: (stage, status, reason, cached, key, token of its record
# file as "inode:mtime_ns:size", None when unknown).
Event = tuple[str, str, "str | None", bool, str, "str | None"]


def _execute(run: RunContext, ctx: StageContext) -> tuple[Outcome | None, str | None]:
    """(outcome, None) on success or skip; (None, message) when the stage raised."""
    try:
        out = ctx.spec.run(ctx)
        if not isinstance(out, Outcome):
            raise TypeError(f"stage {ctx.spec.name} returned {type(out).__name__}, not an Outcome")
        return out, None
    except CorruptObjectError:
        raise  # the store's fault, not the item's: process_item recomputes, nothing is recorded
    except Exception as e:  # a failed item is data: the run goes on
        tb = traceback.extract_tb(e.__traceback__)[-1]
        return None, f"{type(e).__name__}: {e} (at {Path(tb.filename).name}:{tb.lineno})"


def _commit(run: RunContext, spec: StageSpec, item_id: str, key: str, material: dict, out: Outcome | None,
            message: str | None, seconds: float, profile: dict[str, float] | None = None) -> tuple[ResultRecord, Token]:
    outputs: dict[str, str] = {}
    if out is not None and out.status == "ok":
        # Objects first, record last: a crash in between leaves nothing that reads as done.
        outputs["data"] = run.store.put_json(out.data)
        for name, blob in sorted(out.blobs.items()):
            outputs[name] = run.store.put_bytes(blob)
    rec = ResultRecord(
        key=key, stage=spec.name, item=item_id,
        status="failed" if out is None else out.status,
        reason="exception" if out is None else out.reason,
        numbers={} if out is None else jsonable(out.numbers),
        outputs=outputs, message=message, seconds=round(seconds, 4), material=material, profile=profile or {},
    )
    return rec, run.store.write_record(rec)


def run_dataset_stage(run: RunContext, spec: StageSpec, force: bool = False) -> tuple[ResultRecord, bool]:
    params = run.params(spec.name)
    key, material = dataset_key(run, spec)
    rec = None if force else run.store.read_record(spec.name, key)
    if rec is not None and rec.status == "failed":
        rec = None  # a failure (an exception) is retried by the next run; skips are data and stay
    if rec is not None:
        run.store.point_latest(spec.name, DATASET_ITEM, key)
        return rec, True
    ctx = StageContext(run, spec, None, key, params)
    t0, prof = time.perf_counter(), Profile()
    out, message = _execute(run, ctx)
    return _commit(run, spec, DATASET_ITEM, key, material, out, message, time.perf_counter() - t0,
                   prof.stop())[0], False


def retried(status: str, reason: str | None, spec: StageSpec, ok: dict[str, bool]) -> bool:
    """Whether a stored record is recomputed rather than reused: failures (exceptions: a bug since
    fixed, a file since restored, memory) are retried by every run, and so is an ``upstream_not_ok``
    skip whose inputs are all ok now (its upstream was retried). Skips for reasons of the data stay.
    ``ok`` says, per upstream stage, whether its result is ok."""
    if status == "failed":
        return True
    return reason == "upstream_not_ok" and all(ok[i] for i in spec.inputs if i not in spec.optional and i in ok)


def items_from(run: RunContext, rec: ResultRecord, data: dict | None = None) -> list[Item]:
    """The items of a dataset stage's record, with their hashes (kept beside the record index:
    hashing 10,000 items' JSON would be most of a no-op run). ``data``: the record's data where the
    caller has read it already (parsing 10,000 items' JSON is a tenth of a no-op run)."""
    if rec.status != "ok":
        return []
    data = StageResult(run.store, rec).data if data is None else data
    items = [Item(check_item_id(d["id"]), d) for d in data.get("items", [])]
    memo = run.store.root / "index" / "items" / f"{rec.outputs['data']}.json"
    try:
        hashes = json.loads(memo.read_bytes())
        if not isinstance(hashes, list) or len(hashes) != len(items):
            raise ValueError("stale")
    except (OSError, ValueError):
        hashes = [it.hash for it in items]
        try:
            atomic_write(memo, json.dumps(hashes).encode(), durable=False)
        except OSError:
            pass  # a read-only store: hashed again next time
    for it, h in zip(items, hashes, strict=True):
        it.__dict__["hash"] = h  # the cached_property's slot
    return items


def process_item(run: RunContext, item: Item, plan: list[str], force: set[str],
                 fail_fast: bool = False) -> list[tuple[str, str, str | None, bool, str]]:
    """Run the item-scope stages of ``plan`` for one item; returns (stage, status, reason, cached, key).
    What the item writes is made durable once, when it ends (``Store.item_scope``), not file by file."""
    with run.store.item_scope():
        for _ in range(2 * len(plan)):
            try:
                return _process_item(run, item, plan, force, fail_fast)
            except CorruptObjectError as e:
                # The bad object is gone now, so the record naming it is a miss and recomputes it.
                log.warning("%s: %s", item.id, e)
        return _process_item(run, item, plan, force, fail_fast)


def _process_item(run: RunContext, item: Item, plan: list[str], force: set[str],
                  fail_fast: bool) -> list[Event]:
    keys: dict[str, str] = {}
    results: dict[str, StageResult] = {}
    events: list[Event] = []
    for name in plan:
        spec = run.specs[name]
        key, upstream = item_key(run, spec, item, keys)
        keys[name] = key
        rec, token = (None, None) if name in force else run.store.read_record_token(name, key)
        if rec is not None and retried(rec.status, rec.reason, spec, {i: r.ok for i, r in results.items()}):
            rec = None
        cached = rec is not None
        if cached:
            run.store.point_latest(name, item.id, key)
        else:
            bad = [i for i in spec.inputs if i not in spec.optional and not results[i].ok]
            t0, prof = time.perf_counter(), Profile()
            if bad:
                up = results[bad[0]].record
                out, message = Outcome("skipped", reason="upstream_not_ok", numbers={
                    "stage": up.stage, "status": up.status, "reason": up.reason}), None
            else:
                ctx = StageContext(run, spec, item, key, run.params(name), {i: results[i] for i in spec.inputs})
                out, message = _execute(run, ctx)
            material = key_material(run, spec, item.id, upstream)
            rec, token = _commit(run, spec, item.id, key, material, out, message, time.perf_counter() - t0,
                                 prof.stop())
            if rec.status == "skipped" and rec.reason != "upstream_not_ok":
                log.info("%s %s skipped: %s %s", name, item.id, rec.reason, rec.numbers)
            elif rec.status == "failed":
                log.warning("%s %s failed: %s", name, item.id, rec.message)
                if fail_fast:
                    raise RunAborted(f"{name} failed on {item.id}: {rec.message}")
        results[name] = StageResult(run.store, rec)
        events.append((name, rec.status, rec.reason, cached, key, token_str(token)))
    return events


