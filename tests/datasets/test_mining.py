"""Ego4D-layout and generic-layout datasets mined end to end to shards, from the synthetic scenes."""

from __future__ import annotations

import pytest

from egomine.engine import runner
from egomine.engine.context import DATASET_ITEM
from egomine.engine.store import Store
from egomine.shards.index import ShardIndex
from egomine.synth.truth import load_ground_truth
from tests.datasets.conftest import ego4d_manifest, generic_manifest


def _results(m, summary, stage: str) -> dict[str, tuple]:
    """item -> (record, data) of one stage."""
    store = Store(m.store_path)
    out = {}
    for (name, item), key in summary.keys.items():
        if name == stage:
            rec = store.read_record(stage, key)
            out[item] = (rec, store.get_json(rec.outputs["data"]) if rec.status == "ok" else None)
    return out


def _items(m) -> dict[str, dict]:
    store = Store(m.store_path)
    rec = store.read_record("clips", store.latest_key("clips", DATASET_ITEM))
    return {it["id"]: it for it in store.get_json(rec.outputs["data"])["items"]}


def _shards(m) -> ShardIndex:
    (path,) = (m.store_path / "shards").glob("index-*.json")
    return ShardIndex.load(path)


@pytest.fixture(scope="module", params=["fho+jsonl", "fho only"])
def ego4d_mined(request, ego4d_root, tmp_path_factory):
    extra = {} if request.param == "fho+jsonl" else {"detections": None}
    m = ego4d_manifest(ego4d_root, tmp_path_factory.mktemp("store"), **extra)
    return m, runner.run_pipeline(m, "shard", progress=False)


def test_ego4d_contact_is_the_annotated_frame_and_shards_are_written(ego4d_mined, ego4d_root):
    m, summary = ego4d_mined
    truth = load_ground_truth(ego4d_root)
    items = _items(m)
    assert sorted(items) == sorted(truth) and len(items) == 2
    contact = _results(m, summary, "contact")
    for item_id, it in items.items():
        critical = it["take"]["critical_frames"]
        rec, data = contact[item_id]
        assert rec.status == "ok"
        assert data["contact_source"] == "fho" and rec.numbers["annotated_contact"] == 1
        assert data["contact_frame"] == critical["contact_frame"] == truth[item_id].contact_frame
        assert it["use"] is not None and "critical_frames" in it["use"]
    pre = _results(m, summary, "precontact")
    sources = []
    for item_id, (rec, data) in pre.items():
        if rec.status != "ok":
            continue
        sources.append(data["precontact_source"])
        annotated = {v for k, v in items[item_id]["take"]["critical_frames"].items() if k.startswith("pre")}
        assert (data["precontact_frame"] in annotated) == (data["precontact_source"] == "fho")
    assert "fho" in sources
    index = _shards(m)
    assert len(index) == summary.stages["shard"].ok >= 1
    for entry in index:
        s = index.open_sample(entry.sample_id)
        assert s.meta["frames"]["precontact"] < s.meta["frames"]["contact"]
        assert s.label().shape == s.image().shape[:2]


def test_generic_video_mined_end_to_end(generic_root, epic_synth, tmp_path):
    root, rate = generic_root
    m = generic_manifest(root, rate, tmp_path / "store")
    summary = runner.run_pipeline(m, "shard", progress=False)
    truth = load_ground_truth(epic_synth)  # the same narration ids and frame numbers as the EPIC original
    assert summary.items == 2
    contact = _results(m, summary, "contact")
    for item_id, (rec, data) in contact.items():
        assert rec.status == "ok", rec.reason
        assert data["contact_source"] == "detections"
        assert abs(data["contact_frame"] - truth[item_id].contact_frame) <= 2
    assert len(_shards(m)) == summary.stages["shard"].ok >= 1
