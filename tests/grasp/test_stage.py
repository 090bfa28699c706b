"""The grasp_eval stage on mined synthetic clips, scored against the generator's ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from egomine.bench.grasp_video import contacts_on_part, evaluate_grasps
from egomine.engine import runner
from egomine.engine.results import item_results, manifest_items
from tests.conftest import make_manifest


@pytest.fixture(scope="module")
def graspable_store(synth_root, tmp_path_factory):
    m = make_manifest(synth_root, tmp_path_factory.mktemp("grasp-store"))
    runner.run_pipeline(m, "grasp_eval", progress=False)
    return m


def test_task_grasps_on_the_true_graspable_part(graspable_store):
    s, per_item = evaluate_grasps(graspable_store)
    assert s["items"] >= 3 and s["scored_items"] >= 2
    assert s["task_items_pct"] >= 66.0
    # Contacts sit on the mined outline, a pixel or two off the true part at worst.
    assert s["task_on_part_tol_pct"] >= 80.0
    assert s["task_on_part_pct"] >= 50.0
    # Without the affordance the grasps are not kept on the graspable part.
    assert s["baseline_on_part_tol_pct"] < s["task_on_part_tol_pct"]
    run, items = manifest_items(graspable_store)
    for it in items:
        ge = item_results(run, it)["grasp_eval"]
        if not ge.ok:
            continue
        for g in ge.data["grasps"]["task"]:
            assert g["width_m"] <= 0.085 and len(g["contacts_px"]) == 2
            assert np.allclose(np.asarray(g["rotation"]).T @ np.asarray(g["rotation"]), np.eye(3), atol=1e-5)
        assert ge.blob("depth_mm")  # for the QA point cloud


def test_too_thin_objects_skip_with_no_task_grasp(graspable_store, tmp_path):
    # Raised by 1 mm there is nothing for a finger to press on beside the object.
    m = make_manifest(graspable_store.dataset_root, graspable_store.store_path,
                      stages={"grasp_eval": {"object_thickness_m": 0.001}})
    runner.run_pipeline(m, "grasp_eval", progress=False)
    run, items = manifest_items(m)
    recs = [item_results(run, it)["grasp_eval"].record for it in items]
    assert recs and all(r.status == "skipped" and r.reason == "no_task_grasp" for r in recs)
    assert all(r.numbers["task_outline_too_thin"] > 0 for r in recs)


def test_contacts_on_part_strict_and_within_tolerance():
    part = np.zeros((20, 20), bool)
    part[5:10, 5:10] = True
    other = np.zeros_like(part)
    other[5:10, 10:15] = True
    assert contacts_on_part(np.array([[5, 5], [9, 9]]), part, other, 2.0) == (True, True)
    assert contacts_on_part(np.array([[4, 6], [9, 9]]), part, other, 2.0) == (False, True)  # 1 px outside
    assert contacts_on_part(np.array([[2, 6], [9, 9]]), part, other, 2.0) == (False, False)  # 3 px outside
    assert contacts_on_part(np.array([[10, 6], [9, 9]]), part, other, 2.0) == (False, False)  # on the other part
