"""What an item writes becomes durable together when the item ends: one sync, not one fsync a file,
and where that sync fails nothing of the item reads as done."""

from __future__ import annotations

import errno
import os
import sys

import pytest

from egomine import fileio
from egomine.engine.store import ResultRecord, Store
from egomine.errors import StoreError
from egomine.fileio import atomic_write, deferred_sync
from tests.engine.test_engine import manifest, run


@pytest.fixture
def counted(monkeypatch):
    """(fsync calls, syncfs calls); syncfs succeeds."""
    fsyncs: list[int] = []
    syncs: list[object] = []
    monkeypatch.setattr(os, "fsync", lambda fd: fsyncs.append(fd))
    monkeypatch.setattr(fileio, "_syncfs", lambda root: syncs.append(root) or True)
    return fsyncs, syncs


def test_writes_in_a_scope_are_synced_once_when_it_ends(tmp_path, counted):
    fsyncs, syncs = counted
    with deferred_sync(tmp_path):
        for i in range(5):
            atomic_write(tmp_path / f"f{i}", b"x")
        with deferred_sync(tmp_path):  # nested: the outer scope syncs
            atomic_write(tmp_path / "g", b"y")
        assert not fsyncs and not syncs  # nothing synced before the scope ends
        assert (tmp_path / "f3").read_bytes() == b"x"  # but every file is already in place
    assert syncs == [tmp_path] and not fsyncs
    atomic_write(tmp_path / "h", b"z")  # outside a scope: a write syncs itself
    assert len(fsyncs) == 1 and len(syncs) == 1
    atomic_write(tmp_path / "i", b"z", durable=False)
    with deferred_sync(tmp_path):
        atomic_write(tmp_path / "j", b"z", durable=False)  # nothing durable written: no sync
    assert len(fsyncs) == 1 and len(syncs) == 1


def test_without_syncfs_each_file_written_is_fsynced(tmp_path, monkeypatch):
    synced: list[int] = []
    monkeypatch.setattr(os, "fsync", lambda fd: synced.append(os.fstat(fd).st_ino))
    monkeypatch.setattr(fileio, "_syncfs", lambda root: False)
    with deferred_sync(tmp_path):
        atomic_write(tmp_path / "a", b"1")
        atomic_write(tmp_path / "b", b"2")
        atomic_write(tmp_path / "gone", b"3")
        (tmp_path / "gone").unlink()  # removed before the scope ends: nothing to sync
        assert not synced
    assert sorted(synced) == sorted(os.stat(tmp_path / n).st_ino for n in "ab")


@pytest.mark.skipif(sys.platform != "linux", reason="syncfs(2) is Linux's")
def test_syncfs_is_found_and_works_here(tmp_path):
    assert fileio._syncfs(tmp_path)  # else every item would fall back to a file-by-file fsync


def test_an_item_writes_its_results_under_one_sync(tmp_path, counted):
    _, syncs = counted
    s = run(manifest(tmp_path))
    assert s.executed > s.items == 4
    assert len(syncs) == 4  # one per item, whatever its number of stages and files
    syncs.clear()
    run(manifest(tmp_path))  # all cached: nothing written, nothing synced
    assert syncs == []


def test_a_failed_sync_leaves_no_record_of_the_item_but_keeps_shared_objects(tmp_path, monkeypatch):
    store = Store(tmp_path / "store")
    shared = store.put_bytes(b"an object another item wrote")

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    monkeypatch.setattr(fileio, "_syncfs", lambda root: False)
    rec = ResultRecord(key="k" * 64, stage="detect", item="P01_01_0", status="ok",
                       outputs={"data": shared, "mask": "x"})
    with pytest.raises(StoreError, match="disk is full"), store.item_scope():
        rec.outputs["mask"] = store.put_bytes(b"this item's mask")
        store.write_record(rec)
    assert store.read_record("detect", rec.key) is None and store.latest_key("detect", "P01_01_0") is None
    assert store.has(shared) and store.has(rec.outputs["mask"])  # objects stay: others may name them
    assert not list(store.root.rglob(".tmp-*"))
