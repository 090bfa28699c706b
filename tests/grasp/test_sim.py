"""Short seeded MuJoCo trials: determinism, a knife picked by its handle, the evaluation summary."""

from __future__ import annotations

import json

import numpy as np
import pytest

from egomine.grasp import sim
from egomine.grasp.evaluate import evaluate


def test_ray_cast_labels_both_parts_of_a_tool():
    _, depth, labels = sim.observe(sim.make_scene("hammer", 4))
    assert depth.shape == (sim.INTRINSICS.height, sim.INTRINSICS.width)
    assert (labels == sim.GRASPABLE).sum() > 100 and (labels == sim.FUNCTIONAL).sum() > 100
    assert (labels == sim.TARGET).sum() > 100
    tool = (labels == sim.GRASPABLE) | (labels == sim.FUNCTIONAL)
    # The tool lies on the table: nearer the camera than the table around it, by at most its height.
    ring = (labels == 0) & (depth > 0)
    assert np.median(depth[tool]) < np.median(depth[ring])


def test_trials_repeat_exactly_and_a_knife_is_picked_by_its_handle():
    first = [sim.run_trial("knife", s, "task") for s in (0, 1)]
    again = [sim.run_trial("knife", s, "task") for s in (0, 1)]
    key = ("correct_affordance", "grasp_success", "interaction_success")
    assert [[getattr(o, k) for k in key] for o in first] == [[getattr(o, k) for k in key] for o in again]
    assert [o.details["rise_m"] for o in first] == [o.details["rise_m"] for o in again]
    picked = [o for o in first if o.grasp_success]
    assert picked, [o.details for o in first]
    assert all(o.details["finger_parts"] == [[sim.GRASPABLE], [sim.GRASPABLE]] for o in picked)
    assert all(o.details["rise_m"] >= 0.05 for o in picked)


def test_mask_source_callable_steers_the_grasp():
    # Swapped masks: "task" mode then grasps the functional part, which is the wrong affordance.
    _, _, labels = sim.observe(sim.make_scene("hammer", 2))

    def swapped(depth: np.ndarray, obj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return labels == sim.FUNCTIONAL, labels == sim.GRASPABLE

    out = sim.run_trial("hammer", 2, "task", mask_source=swapped)
    assert out.details["n_grasps"] > 0
    assert not out.correct_affordance


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="tool kind"):
        sim.run_trial("saw", 0)
    with pytest.raises(ValueError, match="mode"):
        sim.run_trial("knife", 0, mode="throw")
    with pytest.raises(ValueError, match="unknown tools"):
        evaluate(1, tools=("saw",))


def test_evaluate_reports_three_rates_per_mode():
    r = evaluate(1, modes=("task", "baseline"), seed=0, tools=("spoon",))
    assert set(r["modes"]) == {"task", "baseline"}
    for mode in r["modes"].values():
        for rate in ("correct_affordance", "grasp_success", "interaction_success"):
            assert 0.0 <= mode[rate] <= 1.0
            assert mode["counts"][rate] == round(mode[rate])
        assert mode["interaction_success"] <= mode["grasp_success"]
        assert set(mode["per_tool"]) == {"spoon"}
    assert evaluate(1, modes=("task", "baseline"), seed=0, tools=("spoon",)) == r  # deterministic for a seed
    json.dumps(r)  # plain data, ready for a report
