"""The whole pipeline on synthetic clips: shards whose labels overlap the truth, caching, status."""

from __future__ import annotations

import numpy as np
import pytest

from egomine.bench.evaluate import evaluate_store
from egomine.engine import item_run, runner
from egomine.engine.status import pipeline_status
from egomine.shards.index import ShardIndex
from egomine.synth.truth import load_ground_truth
from tests.conftest import make_manifest


@pytest.fixture(scope="module")
def mined(synth_root, tmp_path_factory):
    m = make_manifest(synth_root, tmp_path_factory.mktemp("store"))
    summary = runner.run_pipeline(m, "shard", progress=False)
    return m, summary


def test_demo_produces_shards_whose_labels_overlap_the_truth(mined, synth_root):
    m, summary = mined
    assert summary.items == 3
    index = ShardIndex.load(m.store_path / "shards" / "index-test.json")
    assert len(index) >= 2
    truth = load_ground_truth(synth_root)
    precision = []
    for entry in index:
        s = index.open_sample(entry.sample_id)
        # The functional point a sample ships lies on its functional part (crop pixels).
        fx, fy = np.rint(np.asarray(s.meta["points"]["functional"], float).reshape(-1, 2)[0]).astype(int)
        assert s.label()[fy, fx] == 2
        gt = truth[s.sample_id]
        frame = s.meta["frames"]["precontact"]
        if frame not in gt.precontact_frames:
            continue
        x1, y1, x2, y2 = s.meta["crop_box"]
        g_true, f_true = (mk[y1:y2, x1:x2] for mk in gt.part_masks(frame))
        label = s.label()
        assert label.shape == g_true.shape
        assert s.meta["affordances"][0] == "grasp" and s.meta["affordances"][1] == gt.functional_affordance
        precision.append(((g_true[label == 1]).mean(), (f_true[label == 2]).mean()))
    # Most of what the shards call graspable is the true handle, and the same for the functional part
    # (the median over samples: the classical backends miss some thin handles, see the benchmark).
    assert len(precision) >= 2
    assert np.median([g for g, _ in precision]) > 0.6 and np.median([f for _, f in precision]) > 0.6


def test_accuracy_against_truth(mined):
    m, _ = mined
    s = evaluate_store(m).summary()
    assert s["precontact_valid_pct"] >= 66
    assert s["homography_median_px"] < 2.0
    assert s["functional_inside_pct"] >= 66


def test_second_run_executes_no_stage_body(mined, monkeypatch):
    m, _ = mined
    calls = []
    real = item_run._execute
    monkeypatch.setattr(item_run, "_execute", lambda run, ctx: calls.append(ctx.spec.name) or real(run, ctx))
    again = runner.run_pipeline(m, "shard", progress=False)
    assert calls == [] and again.executed == 0
    assert again.stages["shard"].cached == 3


def test_status_tells_what_happened(mined):
    m, summary = mined
    status, n = pipeline_status(m)
    assert n == 3
    assert status["shard"].ok == summary.stages["shard"].ok
    assert status["shard"].missing == 0 and status["shard"].stale == 0
    # A parameter change makes precontact and everything after it stale, nothing before.
    m2 = m.model_copy(update={"stages": {"precontact": {"ratio": 0.7}}})
    m2.path = m.path
    st2, _ = pipeline_status(m2)
    assert st2["contact"].stale == 0 and st2["detect"].stale == 0
    assert st2["precontact"].stale == 3
    assert st2["segment"].ok == 0 and st2["shard"].ok == 0


def test_process_pool_gives_identical_objects(mined, tmp_path):
    m, _ = mined
    m2 = make_manifest(m.dataset_root, tmp_path / "store2")
    runner.run_pipeline(m2, "shard", workers=2, executor="process", progress=False)
    objs = lambda mm: sorted(p.name for p in (mm.store_path / "objects").rglob("*") if p.is_file())  # noqa: E731
    assert objs(m) == objs(m2)
    shards = lambda mm: sorted(p.name for p in (mm.store_path / "shards").glob("*.mcap"))  # noqa: E731
    assert shards(m) == shards(m2) and shards(m)


def test_every_record_says_where_its_cpu_time_went(mined):
    from egomine.engine.results import item_results, manifest_items

    m, _ = mined
    run, items = manifest_items(m)
    res = item_results(run, items[0])
    pre = res["precontact"].record.profile
    # precontact decodes frames, extracts and matches features, estimates homographies, segments.
    assert {"cpu", "decode", "features", "matching", "estimation", "segmentation"} <= set(pre)
    for rec in (r.record for r in res.values()):
        ops = sum(v for k, v in rec.profile.items() if k != "cpu")
        assert rec.profile["cpu"] >= 0 and ops <= rec.profile["cpu"] + 0.01
