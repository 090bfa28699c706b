"""A run with everything cached is decided in the parent process: no executor, no worker, the
record index trusted only while the record files are the ones it saw."""

from __future__ import annotations

import json
import os
import stat

import pytest

from egomine.engine import executors, runner
from egomine.engine.store import Store
from egomine.fileio import atomic_write
from tests.engine import toy_stages
from tests.engine.test_engine import SPECS, manifest, run


def _no_executor(monkeypatch):
    def refuse(*a, **k):
        raise AssertionError("a run with everything cached made an executor")

    monkeypatch.setattr(runner, "make_executor", refuse)
    monkeypatch.setattr(executors, "ProcessPoolExecutor", refuse)
    monkeypatch.setattr(runner, "registered_run", refuse)


def test_noop_run_starts_no_executor_or_worker(tmp_path, monkeypatch):
    m = manifest(tmp_path)
    first = run(m, ["total", "side"], workers=2, executor="process")
    assert first.dispatched == 4
    _no_executor(monkeypatch)
    again = run(m, ["total", "side"], workers=2, executor="process")
    assert again.dispatched == 0 and again.executed == 0 and toy_stages.CALLS == []
    assert again.stages["total"].cached == 4 and again.stages["side"].ok == 4


def test_noop_run_without_an_index_reads_the_records_and_still_starts_nothing(tmp_path, monkeypatch):
    m = manifest(tmp_path)
    run(m)
    for p in (m.store_path / "index").rglob("*"):
        if p.is_file():
            p.unlink()
    _no_executor(monkeypatch)
    again = run(m)
    assert again.dispatched == 0 and again.stages["total"].cached == 4
    assert list((m.store_path / "index" / "records").glob("seg-*"))  # learned again


def test_a_record_changed_after_it_was_indexed_is_read_again(tmp_path):
    m = manifest(tmp_path)
    run(m)
    st = Store(m.store_path)
    key = st.latest_key("total", "it2")
    path = st.record_path("total", key)
    doc = json.loads(path.read_bytes())
    doc["status"], doc["reason"], doc["outputs"] = "failed", "exception", {}
    path.write_text(json.dumps(doc))  # in place: same inode, another size and mtime
    again = run(m)
    assert toy_stages.CALLS == [("total", "it2")] and again.dispatched == 1


def test_failed_results_are_never_taken_from_the_index(tmp_path):
    m = manifest(tmp_path, {"double": {"fail_value": 2}})
    run(m)
    assert list((m.store_path / "index" / "records").glob("seg-*"))
    again = run(m)
    assert toy_stages.CALLS == [("double", "it2")] and again.dispatched == 1  # retried, as without the index
    assert again.stages["double"].failed == 1 and again.stages["total"].cached == 4


def test_segments_are_merged_past_the_limit(tmp_path, monkeypatch):
    monkeypatch.setattr("egomine.engine.recindex.MAX_SEGMENTS", 2)
    for i in range(4):
        run(manifest(tmp_path, {"total": {"offset": i}}))
    segs = list((tmp_path / "store" / "index" / "records").glob("seg-*"))
    assert len(segs) <= 2
    toy_stages.CALLS.clear()
    assert run(manifest(tmp_path, {"total": {"offset": 1}})).executed == 0


def test_force_recomputes_and_the_index_follows(tmp_path):
    m = manifest(tmp_path)
    run(m)
    again = run(m, force=True)
    assert sorted(i for s, i in toy_stages.CALLS) == ["it0", "it1", "it2", "it3"] and again.dispatched == 4
    assert run(m).executed == 0 and toy_stages.CALLS == []


@pytest.mark.parametrize("umask,mode", [(0o002, 0o664), (0o022, 0o644), (0o077, 0o600)])
def test_store_files_respect_the_umask(tmp_path, umask, mode, monkeypatch):
    from egomine import fileio

    old = os.umask(umask)
    monkeypatch.setattr(fileio, "_MODE", [])
    try:
        atomic_write(tmp_path / "a" / "f", b"x")
        run(manifest(tmp_path / "m"))
    finally:
        os.umask(old)
        fileio._MODE.clear()
    assert stat.S_IMODE((tmp_path / "a" / "f").stat().st_mode) == mode
    files = [p for p in (tmp_path / "m" / "store").rglob("*") if p.is_file()]
    assert files and {stat.S_IMODE(p.stat().st_mode) for p in files} == {mode}


def test_finalize_sees_every_items_current_record_whatever_items_selected(tmp_path, monkeypatch):
    seen = []

    def finalize(run_ctx, records):
        seen.append(sorted((it.id, rec.status if rec else None) for it, rec in records))

    specs = dict(SPECS)
    specs["total"] = runner.StageSpec(**{**SPECS["total"].__dict__, "finalize": finalize})
    m = manifest(tmp_path)
    runner.run_pipeline(m, "total", specs=specs, progress=False, items=["it1"])
    assert seen[-1] == [("it0", None), ("it1", "ok"), ("it2", None), ("it3", None)]
    runner.run_pipeline(m, "total", specs=specs, progress=False)
    assert seen[-1] == [(f"it{i}", "ok") for i in range(4)]
    n = len(seen)
    runner.run_pipeline(m, "total", specs=specs, progress=False)  # nothing changed: finalize is not redone
    assert len(seen) == n
    runner.run_pipeline(m, "total", specs=specs, progress=False, items=["it2"], force=True)
    assert len(seen) == n + 1 and seen[-1] == [(f"it{i}", "ok") for i in range(4)]  # a rewritten record
