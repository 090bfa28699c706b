"""Runs a requested stage, plus whatever upstream results are missing or stale, for every item.

Per item, stages run in DAG order; each result is looked up by its key first, so finished work
is never redone and a change to one stage's parameters recomputes exactly that stage and what
lies downstream. Items are independent, which is what the executors parallelise.
"""

from __future__ import annotations

import fnmatch
import json
import logging
import os
import time
import traceback
from collections import Counter, defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from egomine.engine.context import DATASET_ITEM, Item, RunContext, StageContext, StageResult, check_item_id
from egomine.engine.itemkeys import _key, dataset_fingerprint, item_key, item_rows, key_material
from egomine.engine.outcome import Outcome, jsonable
from egomine.engine.recindex import RecordIndex, Row, stat_token, token_str
from egomine.engine.stage import StageSpec, discover, topological_order
from egomine.engine.store import CorruptObjectError, ResultRecord
from egomine.engine.validate import validate_stage_config
from egomine.errors import EgomineError
from egomine.fileio import Token, atomic_write, sha256_hex
from egomine.manifest import Manifest

log = logging.getLogger(__name__)


class RunAborted(EgomineError, RuntimeError):
    """--fail-fast stopped the run at a failed item."""


# What one stage of one item ended as: (stage, status, reason, cached, key, token of its record
# file as "inode:mtime_ns:size", None when unknown).
Event = tuple[str, str, "str | None", bool, str, "str | None"]


@dataclass
class StageTally:
    ok: int = 0
    skipped: int = 0
    failed: int = 0
    cached: int = 0
    reasons: Counter = field(default_factory=Counter)

    def add(self, status: str, reason: str | None, cached: bool) -> None:
        setattr(self, status, getattr(self, status) + 1)
        if cached:
            self.cached += 1
        if reason:
            self.reasons[reason] += 1


@dataclass
class RunSummary:
    stages: dict[str, StageTally] = field(default_factory=lambda: defaultdict(StageTally))
    items: int = 0
    seconds: float = 0.0

    # (stage, item) -> result key and status of this run, for the stages' finalize hooks.
    keys: dict[tuple[str, str], str] = field(default_factory=dict)
    status: dict[tuple[str, str], str] = field(default_factory=dict)
    tokens: dict[tuple[str, str], str | None] = field(default_factory=dict)
    computed: set[tuple[str, str]] = field(default_factory=set)  # (stage, item) written by this run
    targets: list[str] = field(default_factory=list)
    # The dataset stage's record (None if it did not run) and the input-file problems it holds.
    dataset_record: ResultRecord | None = None
    problems: list[str] = field(default_factory=list)
    dispatched: int = 0  # items sent to the executor (the others were all cached, checked in the parent)

    def merge(self, item_id: str, events: Iterable[Event]) -> None:
        stages, keys, status, tokens = self.stages, self.keys, self.status, self.tokens
        for stage, st, reason, cached, key, token in events:
            t = stages[stage]
            if st == "ok":
                t.ok += 1
            elif st == "skipped":
                t.skipped += 1
            else:
                t.failed += 1
            t.cached += cached
            if not cached:
                self.computed.add((stage, item_id))
            if reason:
                t.reasons[reason] += 1
            keys[(stage, item_id)] = key
            status[(stage, item_id)] = st
            tokens[(stage, item_id)] = token

    def failed(self) -> list[tuple[str, str]]:
        """(stage, item) of every failed result, in item order; the dataset stage's as (stage, "")."""
        out = [(s, i) for (s, i), st in sorted(self.status.items(), key=lambda kv: kv[0][1]) if st == "failed"]
        if self.dataset_record is not None and self.dataset_record.status == "failed":
            out.insert(0, (self.dataset_record.stage, ""))
        return out

    def produced(self) -> int:
        """How many results of the target stages are ok (the dataset stage: its items)."""
        n = sum(1 for (s, _), st in self.status.items() if st == "ok" and s in self.targets)
        if self.dataset_record is not None and self.dataset_record.stage in self.targets:
            n += self.items if self.dataset_record.status == "ok" else 0
        return n

    @property
    def executed(self) -> int:
        return sum(t.ok + t.skipped + t.failed - t.cached for t in self.stages.values())


# -- executing one stage -----------------------------------------------------------------------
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
            message: str | None, seconds: float) -> tuple[ResultRecord, Token]:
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
        outputs=outputs, message=message, seconds=round(seconds, 4), material=material,
    )
    return rec, run.store.write_record(rec)


def run_dataset_stage(run: RunContext, spec: StageSpec, force: bool = False) -> tuple[ResultRecord, bool]:
    params = run.params(spec.name)
    material = key_material(run, spec, DATASET_ITEM, {"files": sha256_hex(repr(sorted(
        dataset_fingerprint(run).items())).encode())})
    key = _key(material)
    rec = None if force else run.store.read_record(spec.name, key)
    if rec is not None and rec.status == "failed":
        rec = None  # a failure (an exception) is retried by the next run; skips are data and stay
    if rec is not None:
        run.store.point_latest(spec.name, DATASET_ITEM, key)
        return rec, True
    ctx = StageContext(run, spec, None, key, params)
    t0 = time.perf_counter()
    out, message = _execute(run, ctx)
    return _commit(run, spec, DATASET_ITEM, key, material, out, message, time.perf_counter() - t0)[0], False


def _retry(status: str, reason: str | None, spec: StageSpec, ok: dict[str, bool]) -> bool:
    """Whether a stored record is recomputed rather than reused: failures (exceptions: a bug since
    fixed, a file since restored, memory) are retried by every run, and so is an ``upstream_not_ok``
    skip whose inputs are all ok now (its upstream was retried). Skips for reasons of the data stay.
    ``ok`` says, per upstream stage, whether its result is ok."""
    if status == "failed":
        return True
    return reason == "upstream_not_ok" and all(ok[i] for i in spec.inputs if i not in spec.optional and i in ok)


def items_from(run: RunContext, rec: ResultRecord) -> list[Item]:
    """The items of a dataset stage's record, with their hashes (kept beside the record index:
    hashing 10,000 items' JSON would be most of a no-op run)."""
    if rec.status != "ok":
        return []
    data = StageResult(run.store, rec).data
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
    """Run the item-scope stages of ``plan`` for one item; returns (stage, status, reason, cached, key)."""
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
        if rec is not None and _retry(rec.status, rec.reason, spec, {i: r.ok for i, r in results.items()}):
            rec = None
        cached = rec is not None
        if cached:
            run.store.point_latest(name, item.id, key)
        else:
            bad = [i for i in spec.inputs if i not in spec.optional and not results[i].ok]
            t0 = time.perf_counter()
            if bad:
                up = results[bad[0]].record
                out, message = Outcome("skipped", reason="upstream_not_ok", numbers={
                    "stage": up.stage, "status": up.status, "reason": up.reason}), None
            else:
                ctx = StageContext(run, spec, item, key, run.params(name), {i: results[i] for i in spec.inputs})
                out, message = _execute(run, ctx)
            material = key_material(run, spec, item.id, upstream)
            rec, token = _commit(run, spec, item.id, key, material, out, message, time.perf_counter() - t0)
            if rec.status == "skipped" and rec.reason != "upstream_not_ok":
                log.info("%s %s skipped: %s %s", name, item.id, rec.reason, rec.numbers)
            elif rec.status == "failed":
                log.warning("%s %s failed: %s", name, item.id, rec.message)
                if fail_fast:
                    raise RunAborted(f"{name} failed on {item.id}: {rec.message}")
        results[name] = StageResult(run.store, rec)
        events.append((name, rec.status, rec.reason, cached, key, token_str(token)))
    return events


def _current(run: RunContext, name: str, row: Row) -> tuple[Row, bool] | None:
    """(row as the record file says now, whether it was read from the file), None if there is no record."""
    key, token, status, reason = row
    if token is not None and status is not None and stat_token(run.store.records_str, name, key) == token:
        return row, False
    rec, tok = run.store.read_record_token(name, key)
    if rec is None:
        return None
    return (key, token_str(tok), rec.status, rec.reason), True


def cached_events(run: RunContext, index: RecordIndex, item: Item, plan: list[str],
                  force: set[str]) -> tuple[str, list[Event] | None]:
    """(memo, the item's events) if every stage of ``plan`` is a cache hit that stays, checked in
    this process (the record index, else the record file); events None when something must run."""
    memo, rows = item_rows(run, index, item, plan)
    if force.intersection(plan):
        return memo, None
    ok: dict[str, bool] = {}
    events: list[Event] = []
    seen: list[Row] = []
    learned = False
    records, stat = run.store.records_str, os.stat
    for name, row in zip(plan, rows, strict=True):
        key, token, status, reason = row
        from_file = True
        if token is not None and status is not None:  # _current's check, inline: 10^5 times in a no-op
            try:
                st = stat(f"{records}/{name}/{key[:2]}/{key}.json")
                from_file = f"{st.st_ino}:{st.st_mtime_ns}:{st.st_size}" != token
            except OSError:
                pass
        if from_file:
            cur = _current(run, name, (key, None, None, None))
            if cur is None:
                return memo, None
            row = cur[0]
            key, token, status, reason = row
            learned = True
        if status == "failed" or (reason == "upstream_not_ok" and _retry(status, reason, run.specs[name], ok)):
            return memo, None
        if from_file:  # perhaps written by a run killed before it moved the pointer
            run.store.point_latest(name, item.id, key)
        ok[name] = status == "ok"
        events.append((name, status, reason, True, key, token))
        seen.append(row)
    if learned:
        index.learn(memo, seen)
    return memo, events


def select_items(items: list[Item], patterns: list[str] | None) -> list[Item]:
    if not patterns:
        return items
    return [it for it in items if any(fnmatch.fnmatchcase(it.id, p) for p in patterns)]


def plan_for(specs: dict[str, StageSpec], target: str | list[str]) -> tuple[list[str], list[str]]:
    """(dataset stages, item stages) needed for the targets. Item stages implicitly need the one
    dataset stage, which yields the items."""
    targets = [target] if isinstance(target, str) else list(target)
    try:
        order = topological_order(specs, targets)
    except KeyError as e:
        raise EgomineError(e.args[0]) from None
    sources = [s for s in sorted(specs) if specs[s].scope == "dataset"]
    if len(sources) != 1:
        raise ValueError(f"a pipeline needs exactly one dataset-scope stage, found {sources}")
    return sources, [s for s in order if specs[s].scope == "item"]


def run_pipeline(
    manifest: Manifest,
    target: str | list[str],
    *,
    items: list[str] | None = None,
    force: bool = False,
    fail_fast: bool = False,
    workers: int | None = None,
    executor: str | None = None,
    progress: bool = True,
    specs: dict[str, StageSpec] | None = None,
) -> RunSummary:
    """Bring ``target`` (and everything it needs) up to date for the manifest's items.

    Every item is first checked here, in this process, against the record index (one pass, no
    stage run, no model loaded): only items with something to compute go to the executor, so a
    run with everything cached starts no worker process."""
    t0 = time.perf_counter()
    specs = specs or discover()
    run = RunContext(manifest, specs)
    dataset_stages, item_stages = plan_for(specs, target)
    validate_stage_config(run)
    targets = {target} if isinstance(target, str) else set(target)
    forced = targets if force else set()
    summary = RunSummary(targets=sorted(targets))
    item_list: list[Item] = []
    for name in dataset_stages:
        rec, cached = run_dataset_stage(run, specs[name], force=name in forced)
        summary.stages[name].add(rec.status, rec.reason, cached)
        summary.dataset_record = rec
        if rec.status == "failed":
            log.error("%s failed: %s", name, rec.message)
            if fail_fast:
                raise RunAborted(f"{name} failed: {rec.message}")
        item_list = items_from(run, rec)
        if rec.status == "ok":
            summary.problems = [str(p) for p in StageResult(run.store, rec).data.get("problems", [])]
    chosen = select_items(item_list, items)
    summary.items = len(chosen)
    index = RecordIndex(run.store).load()
    pending: list[Item] = []
    memos: dict[str, str] = {}
    if item_stages:
        for it in chosen:
            memo, events = cached_events(run, index, it, item_stages, forced)
            if events is None:
                pending.append(it)
                memos[it.id] = memo
            else:
                summary.merge(it.id, events)
    summary.dispatched = len(pending)
    try:
        if pending:
            from egomine.engine.executors import make_executor, registered_run, spread

            ex = make_executor(executor or manifest.executor.kind, workers or manifest.executor.workers,
                               manifest.executor.address)
            with registered_run(run.store.root) as (rank, runs):
                order = spread(pending, rank, runs)  # concurrent runs on one store start apart
                for item_id, events in ex.map_items(run, order, item_stages, forced, fail_fast, progress):
                    summary.merge(item_id, events)
                    if len(events) == len(item_stages):
                        index.learn(memos[item_id], [(k, t, st, r) for _, st, r, _, k, t in events])
    finally:
        index.flush()  # what this run learned, also when it stops early
    for attempt in range(len(chosen) + 1):
        try:
            _finalize(run, index, item_stages, item_list, summary)
            break
        except CorruptObjectError as e:
            if attempt == len(chosen):
                raise
            # The object is removed: re-processing (all cached but the record naming it) repairs it.
            log.warning("finalize: %s", e)
            index = RecordIndex(run.store)  # rows may name the removed object: read the records
            for it in chosen:
                process_item(run, it, item_stages, set(), fail_fast)
    summary.seconds = time.perf_counter() - t0
    return summary


def _finalize(run: RunContext, index: RecordIndex, item_stages: list[str], all_items: list[Item],
              summary: RunSummary) -> None:
    """Call each stage's finalize with every item's current record of it, whatever ``--items``
    selected (the shard index is the union of all items' shards); skipped when nothing it reads
    or writes changed since the last time (the memo in ``index/finalize/``)."""
    for name in item_stages:
        spec = run.specs[name]
        if spec.finalize is None:
            continue
        # item, key, status (None: no record), token of the record file
        current: list[tuple[Item, str, str | None, str | None]] = []
        pos = item_stages.index(name)
        for it in all_items:
            key = summary.keys.get((name, it.id))
            if key is not None:
                current.append((it, key, summary.status[(name, it.id)], summary.tokens.get((name, it.id))))
                continue
            _, rows = item_rows(run, index, it, item_stages)  # an item --items left out
            cur = _current(run, name, rows[pos])
            current.append((it, rows[pos][0], cur[0][2] if cur else None, cur[0][1] if cur else None))
        memo = sha256_hex(json.dumps({
            "stage": run.key_template(name).identity, "manifest": run.manifest.name,
            "records": [[it.id, key, status] for it, key, status, _ in current]}).encode())
        memo_path = run.store.root / "index" / "finalize" / f"{name}.{run.manifest.name}.json"
        rewritten = any((name, it.id) in summary.computed for it in all_items)  # e.g. --force
        if not rewritten and _memo_matches(run, memo_path, memo):
            continue
        records = [(it, run.store.read_record(name, key) if status is not None else None)
                   for it, key, status, _ in current]
        spec.finalize(run, records)
        _write_memo(run, memo_path, memo)
        index.flush()


def _memo_matches(run: RunContext, path: Path, memo: str) -> bool:
    try:
        doc = json.loads(path.read_bytes())
    except (OSError, ValueError):
        return False
    return isinstance(doc, dict) and doc.get("memo") == memo and doc.get("outputs") == run.store.output_listing()


def _write_memo(run: RunContext, path: Path, memo: str) -> None:
    atomic_write(path, json.dumps({"memo": memo, "outputs": run.store.output_listing()}).encode(), durable=False)
