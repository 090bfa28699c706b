"""Runs a requested stage, plus whatever upstream results are missing or stale, for every item.

The plan (the dataset stage, then the item stages the targets need), the check of every item
against the record index in this process, and the run: items with something to compute go to an
executor, which runs each with ``egomine.engine.item_run.process_item``; then the stages'
finalize hooks. Per item, stages run in DAG order; each result is looked up by its key first, so
finished work is never redone and a change to one stage's parameters recomputes exactly that
stage and what lies downstream. Items are independent, which is what the executors parallelise.
"""

from __future__ import annotations

import fnmatch
import json
import logging
import os
import time
from collections import Counter, defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from egomine.engine.context import Item, RunContext, StageResult
from egomine.engine.executors import LocalExecutor, ProcessExecutor, registered_run, spread
from egomine.engine.item_run import Event, RunAborted, items_from, process_item, retried, run_dataset_stage
from egomine.engine.itemkeys import item_rows
from egomine.engine.ray_exec import RayExecutor
from egomine.engine.recindex import RecordIndex, Row, stat_token, token_str
from egomine.engine.stage import StageSpec, dataset_stages, discover, item_order
from egomine.engine.store import CorruptObjectError, ResultRecord
from egomine.engine.validate import validate_stage_config
from egomine.errors import EgomineError
from egomine.fileio import atomic_write, sha256_hex
from egomine.manifest import Manifest

log = logging.getLogger(__name__)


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
    # Seconds from the run's start to the first and the last item the executor returned (None: none
    # dispatched): the executor's start-up and its steady rate, apart (egomine bench scale).
    first_item_s: float | None = None
    last_item_s: float | None = None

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
            where = (stage, item_id)  # one key for the three maps: 10^5 events in a no-op run
            if cached:
                t.cached += 1
            else:
                self.computed.add(where)
            if reason:
                t.reasons[reason] += 1
            keys[where] = key
            status[where] = st
            tokens[where] = token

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
        if status == "failed" or (reason == "upstream_not_ok" and retried(status, reason, run.specs[name], ok)):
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
        order = item_order(specs, targets)
    except KeyError as e:
        raise EgomineError(e.args[0]) from None
    sources = dataset_stages(specs)
    if len(sources) != 1:
        raise ValueError(f"a pipeline needs exactly one dataset-scope stage, found {sources}")
    return sources, order


def make_executor(kind: str, workers: int, address: str | None = None):
    if kind == "ray":
        return RayExecutor(workers, address)
    if kind == "process" or workers > 1:
        return ProcessExecutor(workers)
    return LocalExecutor()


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
        data = StageResult(run.store, rec).data if rec.status == "ok" else None
        item_list = items_from(run, rec, data)
        if data is not None:
            summary.problems = [str(p) for p in data.get("problems", [])]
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
            ex = make_executor(executor or manifest.executor.kind, workers or manifest.executor.workers,
                               manifest.executor.address)
            with registered_run(run.store.root) as (rank, runs):
                order = spread(pending, rank, runs)  # concurrent runs on one store start apart
                for item_id, events in ex.map_items(run, order, item_stages, forced, fail_fast, progress):
                    summary.last_item_s = time.perf_counter() - t0
                    if summary.first_item_s is None:
                        summary.first_item_s = summary.last_item_s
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
