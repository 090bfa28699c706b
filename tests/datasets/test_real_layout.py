"""Datasets as users have them: a partial extraction that starts at frame 10,000, a participant folder
linked in from another disk, and the whole dataset moved to another root."""

from __future__ import annotations

import os
import pickle
import shutil
from dataclasses import replace
from pathlib import Path

import pytest

from egomine.engine import runner
from egomine.engine.context import DATASET_ITEM
from egomine.engine.store import Store
from egomine.io.dataset import Dataset
from egomine.io.epic import (
    frame_rate_for,
    read_narrations,
    read_video_info,
    write_narrations_csv,
    write_video_info_csv,
)
from tests.conftest import make_manifest

OFFSET = 9999  # frame 1 of the synthetic video becomes frame 10,000


def _statuses(m, summary) -> dict[tuple[str, str], tuple[str, str | None]]:
    store = Store(m.store_path)
    return {(stage, item): (rec.status, rec.reason) for (stage, item), key in summary.keys.items()
            if (rec := store.read_record(stage, key)) is not None}


def renumber_and_link(src: Path, root: Path, elsewhere: Path, offset: int = OFFSET) -> None:
    """``src`` (synthetic EPIC layout) rewritten as a partial extraction starting at frame
    ``offset + 1``, with its participant folder on another 'disk' linked into ``root``."""
    shutil.copytree(src, root, ignore=lambda d, names: {"P01", "ground_truth"} & set(names) if d == str(src) else ())
    table = read_narrations(src / "EPIC_100_train.csv")
    (vid,) = {n.video_id for n in table.rows}
    rate = frame_rate_for(vid)
    dt = offset / rate
    write_narrations_csv(root / "EPIC_100_train.csv", [
        replace(n, start_frame=n.start_frame + offset, stop_frame=n.stop_frame + offset,
                start_sec=n.start_sec + dt, stop_sec=n.stop_sec + dt) for n in table.rows])
    info = read_video_info(src / "EPIC_100_video_info.csv")
    write_video_info_csv(root / "EPIC_100_video_info.csv", [
        replace(v, extra={"duration": v.extra["duration"] + dt}) for v in info.values()])
    # Detections: item i is frame i + 1, so the frames before the extraction get empty items.
    pkl = root / "hand-objects" / "P01" / f"{vid}.pkl"
    items = pickle.loads(pkl.read_bytes())
    pkl.write_bytes(pickle.dumps([b""] * offset + items, protocol=2))
    frames = elsewhere / "P01" / "rgb_frames" / vid
    frames.mkdir(parents=True)
    for f in sorted((src / "P01" / "rgb_frames" / vid).iterdir()):
        k = int(f.stem.split("_")[1])
        shutil.copy2(f, frames / f"frame_{k + offset:010d}.jpg")
    os.symlink(elsewhere / "P01", root / "P01", target_is_directory=True)


@pytest.fixture(scope="module")
def original(tmp_path_factory):
    from egomine.synth import generate

    src = tmp_path_factory.mktemp("orig")
    generate(src, preset="easy", seed=3, n_videos=1, interactions_per_video=3)
    m = make_manifest(src, tmp_path_factory.mktemp("orig-store"))
    return src, _statuses(m, runner.run_pipeline(m, "shard", progress=False))


def test_partial_extraction_from_frame_10000_with_a_linked_participant_folder_mines_end_to_end(
        original, tmp_path):
    src, expected = original
    root, elsewhere = tmp_path / "data", tmp_path / "other-disk"
    renumber_and_link(src, root, elsewhere)
    m = make_manifest(root, tmp_path / "store")
    ds = Dataset(m.dataset, m.base_dir)
    assert ds.check() == []
    frames = ds.frames("P01_101")
    assert 1 not in frames.frames_present and min(frames.frames_present) == OFFSET + 1
    assert frames.size == (456, 256)
    got = _statuses(m, runner.run_pipeline(m, "shard", progress=False))
    assert got == expected
    assert sum(1 for (stage, _), (status, _) in got.items() if stage == "shard" and status == "ok") == 3


def test_a_dataset_moved_to_another_root_recomputes_nothing(original, tmp_path):
    src, _ = original
    root, elsewhere = tmp_path / "here" / "data", tmp_path / "other-disk"
    renumber_and_link(src, root, elsewhere)
    store = tmp_path / "store"
    first = runner.run_pipeline(make_manifest(root, store), "shard", progress=False)
    assert first.executed > 0
    index = sorted(p.read_bytes() for p in (store / "shards").glob("index-*.json"))
    moved = tmp_path / "there" / "data"
    moved.parent.mkdir()
    os.rename(root, moved)  # the link inside still points at the other disk
    m = make_manifest(moved, store)
    again = runner.run_pipeline(m, "shard", progress=False)
    assert again.executed == 0 and again.keys == first.keys
    assert sorted(p.read_bytes() for p in (store / "shards").glob("index-*.json")) == index
    s = Store(store)
    items = s.get_json(s.read_record("clips", s.latest_key("clips", DATASET_ITEM)).outputs["data"])["items"]
    assert all(it["take"]["source"].startswith("EPIC_100_train.csv:") for it in items)
    # A frame replaced by one of the same size is seen: the video's items recompute.
    frame = elsewhere / "P01" / "rgb_frames" / "P01_101" / f"frame_{OFFSET + 50:010d}.jpg"
    data = bytearray(frame.read_bytes())
    i = len(data) // 2
    data[i] = data[i] ^ 0x01 if data[i] ^ 0x01 != 0xFF else data[i] ^ 0x02
    frame.unlink()
    frame.write_bytes(bytes(data))
    assert len(data) == frame.stat().st_size
    assert runner.run_pipeline(m, "shard", progress=False).executed > 0
