"""Broken inputs and a damaged store, through the whole pipeline: each case ends in a recorded
failed/skipped result (or a clear error naming the file or field), the rest of the run goes on, and
nothing already finished is lost."""

from __future__ import annotations

import csv
import io
import os
import pickle
import shutil
from pathlib import Path

import pytest

from egomine.engine.runner import run_pipeline
from egomine.engine.store import Store
from egomine.io.epic import read_narrations
from tests.conftest import make_manifest
from tests.scale.helpers import snapshot

VIDEO = "P01_101"
FRAMES = Path("P01/rgb_frames") / VIDEO
PICKLE = Path("hand-objects/P01") / f"{VIDEO}.pkl"


def faulty_copy(src: Path, dst: Path) -> Path:
    """A hard-linked copy of the dataset; ``replace`` below never writes through a link."""
    shutil.copytree(src, dst, copy_function=os.link)
    return dst


def replace(path: Path, data: bytes | None) -> None:
    path.unlink()
    if data is not None:
        path.write_bytes(data)


def records(store: Path, stage: str) -> dict[str, dict]:
    s = Store(store)
    out = {}
    for p in (store / "latest" / stage).glob("*.json"):
        rec = s.read_record(stage, s.latest_key(stage, p.stem))
        out[p.stem] = rec
    return out


def mine(root: Path, store: Path, **kw):
    m = make_manifest(root, store, dataset={"root": str(root), "narrations": ["EPIC_100_train.csv"],
                                            "verb_classes": "EPIC_100_verb_classes.csv",
                                            "noun_classes": "EPIC_100_noun_classes.csv",
                                            "video_info": "EPIC_100_video_info.csv", "frames": "rgb_frames",
                                            "detections": "hand-objects"})
    return m, run_pipeline(m, "shard", progress=False, **kw)


@pytest.fixture(scope="module")
def baseline_run(synth_root, tmp_path_factory) -> tuple[dict, dict]:
    """(shard status per item, store snapshot) of the undamaged dataset."""
    store = tmp_path_factory.mktemp("baseline")
    mine(synth_root, store)
    return {k: r.status for k, r in records(store, "shard").items()}, snapshot(store)


@pytest.fixture
def baseline(baseline_run) -> dict:
    return baseline_run[0]


def _take_frame(root: Path, item: str) -> int:
    with open(root / "EPIC_100_train.csv", newline="") as fh:
        row = next(r for r in csv.DictReader(fh) if r["narration_id"] == item)
    return (int(row["start_frame"]) + int(row["stop_frame"])) // 2


@pytest.mark.parametrize("damage", ["garbage", "truncated", "missing"])
def test_damaged_jpeg_fails_one_item_and_the_run_goes_on(synth_root, tmp_path, baseline, damage):
    item = sorted(baseline)[0]
    root = faulty_copy(synth_root, tmp_path / "data")
    # Every frame of the item's take window is damaged: some stage must read one.
    lo = _take_frame(root, item) - 60
    for f in range(max(lo, 1), lo + 120):
        p = root / FRAMES / f"frame_{f:010d}.jpg"
        if p.exists():
            data = p.read_bytes()
            replace(p, {"garbage": os.urandom(len(data) // 3 + 1), "truncated": data[: len(data) // 2],
                        "missing": None}[damage])
    m, summary = mine(root, tmp_path / "store")
    assert summary.items == len(baseline)
    shard = records(tmp_path / "store", "shard")
    failed = [r for st in m.store_path.joinpath("latest").iterdir() for r in records(m.store_path, st.name).values()
              if r.status == "failed"]
    assert shard[item].status != "ok"
    assert failed and all("frame" in r.message or ".jpg" in r.message for r in failed), [r.message for r in failed]
    others = {k: r.status for k, r in shard.items() if k != item}
    assert others == {k: v for k, v in baseline.items() if k != item}


@pytest.mark.parametrize("payload", [
    b"garbage, not a pickle",
    pickle.dumps({"not": "a list"}),
    pickle.dumps([b"\x08\x96\x01 protobuf garbage \xff\xff\xff"] * 500, protocol=2),
    b"cos\nsystem\n(S'echo pwned'\ntR.",  # a hostile global
])
def test_broken_detections_become_failed_records(synth_root, tmp_path, baseline, payload):
    root = faulty_copy(synth_root, tmp_path / "data")
    hoa = root / PICKLE
    replace(hoa, payload if len(payload) > 50 or not payload.startswith(b"\x80") else payload)
    m, summary = mine(root, tmp_path / "store")
    detect = records(m.store_path, "detect")
    assert set(detect) == set(baseline)
    assert all(r.status == "failed" and str(hoa) in r.message for r in detect.values()), \
        [r.message for r in detect.values()]
    assert all(r.status == "skipped" and r.reason == "upstream_not_ok"
               for r in records(m.store_path, "shard").values())


def test_malformed_narration_rows_are_skipped_and_named(synth_root, tmp_path, baseline):
    root = faulty_copy(synth_root, tmp_path / "data")
    csv_path = root / "EPIC_100_train.csv"
    lines = csv_path.read_text().splitlines()
    first = next(csv.reader([lines[1]]))

    def row(**change) -> str:
        cols = dict(zip(next(csv.reader([lines[0]])), first, strict=True)) | change
        buf = io.StringIO()
        csv.writer(buf, lineterminator="").writerow(cols.values())
        return buf.getvalue()

    bad = [
        "P01_101_90,P01,P01_101,00:00:01.040",  # too few columns
        row(narration_id="../../etc"),  # an id escaping the store's folders
        row(narration_id="P01_101_91", start_frame="fifty"),  # not a number
        row(narration_id="P01_101_92", video_id="../P01_101"),
        row(narration_id="P01_101_93", start_timestamp="1:xx"),
        "\x00\xff garbage \",,,\"",
    ]
    replace(csv_path, ("\n".join(lines + bad) + "\n").encode())
    m, summary = mine(root, tmp_path / "store")
    assert summary.items == len(baseline)
    assert {k: r.status for k, r in records(m.store_path, "shard").items()} == baseline
    assert not any(".." in p.name for p in m.store_path.rglob("*"))
    problems = read_narrations(csv_path).problems
    assert sorted(p.line for p in problems) == list(range(len(lines) + 1, len(lines) + 1 + len(bad)))


def test_narration_of_a_video_without_frames_is_a_failed_item(synth_root, tmp_path, baseline):
    root = faulty_copy(synth_root, tmp_path / "data")
    csv_path = root / "EPIC_100_train.csv"
    lines = csv_path.read_text().splitlines()
    extra = lines[1].replace("P01_101_0", "P01_909_0").replace("P01,P01_101,", "P01,P01_909,", 1)
    replace(csv_path, ("\n".join(lines + [extra]) + "\n").encode())
    m, summary = mine(root, tmp_path / "store")
    assert summary.items == len(baseline) + 1
    shard = records(m.store_path, "shard")
    assert {k: r.status for k, r in shard.items() if k != "P01_909_0"} == baseline
    assert shard["P01_909_0"].status != "ok"


def test_damaged_store_records_and_objects_recover(synth_root, tmp_path, baseline_run):
    m, _ = mine(synth_root, tmp_path / "store")
    store = Store(m.store_path)
    recs = sorted((m.store_path / "records").rglob("*.json"))
    for i, p in enumerate(recs[::3]):  # garbage, truncated, and JSON of the wrong shape
        replace(p, [b"\xff\x00not json", p.read_bytes()[:40], b'{"key": 1, "outputs": []}'][i % 3])
    objs = sorted(p for p in (m.store_path / "objects").rglob("*") if p.is_file())
    for p in objs[::4]:
        data = bytearray(p.read_bytes())
        data[len(data) // 2] ^= 0xFF
        replace(p, bytes(data))
    mine(synth_root, m.store_path)  # a run goes through, repairing every object it reads
    leftover = m.store_path / "objects" / ".tmp-killed-writer"
    leftover.write_bytes(b"half")
    os.utime(leftover, (0, 0))
    found = store.scrub()  # finds the corrupt objects no stage read (inputs of cached results)
    assert found["tmp_removed"] == 1 and not leftover.exists()
    mine(synth_root, m.store_path)
    assert store.scrub()["corrupt_removed"] == 0
    for p in (m.store_path / "objects").rglob("*"):
        if p.is_file() and not p.name.startswith(".tmp-"):
            store.get_bytes(p.name)  # raises on a corrupt object
    assert snapshot(m.store_path) == baseline_run[1]
