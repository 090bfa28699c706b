"""The functional point's checks on the take's pre-contact view (egomine.mining.functional), on a
crafted spoon: a handle on the left, a bowl on the right."""

from __future__ import annotations

import numpy as np

import stages.correspond
import stages.functional
from egomine.backends.base import BOX_POSITION
from egomine.geometry.sampling import far_end_point
from egomine.mining.functional import FAR_FRAC, inset_toward, too_near_grasp


def _spoon() -> np.ndarray:
    m = np.zeros((60, 200), bool)
    m[28:33, 20:140] = True  # the handle
    m[15:46, 140:190] = True  # the bowl
    return m


GRASP = np.array([[30.0, 30.0], [50.0, 30.0]])  # on the handle, mean (40, 30)


def test_a_point_near_the_grasp_points_is_too_near_and_one_at_the_far_end_is_not():
    mask = _spoon()
    # The farthest object pixel from (40, 30) is a bowl corner, about 150 px away.
    assert too_near_grasp(np.array([60.0, 30.0]), GRASP, mask, 0.5)  # on the handle
    assert not too_near_grasp(np.array([170.0, 30.0]), GRASP, mask, 0.5)  # in the bowl
    assert not too_near_grasp(np.array([60.0, 30.0]), GRASP, mask, 0.1)  # 20 px is beyond 10 %


def test_inset_moves_the_point_the_given_share_toward_the_grasp_points():
    p = inset_toward(np.array([140.0, 30.0]), GRASP, 0.1)
    assert np.allclose(p, [130.0, 30.0])
    assert np.allclose(inset_toward(np.array([140.0, 30.0]), GRASP, 0.0), [140.0, 30.0])
    assert np.allclose(inset_toward([140.0, 50.0], GRASP, 1.0), [40.0, 30.0])


def test_the_far_end_is_one_share_for_both_stages_and_lies_in_the_bowl():
    assert stages.functional.PARAMS["far_frac"] == stages.correspond.PARAMS["far_frac"] == FAR_FRAC
    x, y = far_end_point(_spoon(), GRASP, FAR_FRAC)
    assert 140 <= x < 190 and 15 <= y < 46


def _correspond(method: str, point, **params) -> dict:
    """The correspond stage on the crafted spoon (take pre-contact view) with a corresponder that
    answers ``point`` by ``method`` for a functional point from the use clip."""
    from types import SimpleNamespace

    from egomine.backends.base import CorrespondResult
    from egomine.engine.context import Params
    from egomine.geometry.masks import mask_to_png

    blobs = {"object_mask": mask_to_png(_spoon()), "object_solid": mask_to_png(_spoon())}
    pre = SimpleNamespace(data={"precontact_frame": 10, "object_box": (20, 15, 190, 46), "grasp_points": GRASP.tolist()},
                          blob=blobs.__getitem__)
    fun = SimpleNamespace(data={"window": "use", "frame": 90, "box": (0, 0, 50, 50), "point": (25, 25), "path": "tooluse"})
    corresponder = SimpleNamespace(match_point=lambda *a: CorrespondResult(point, 0.1, method))
    frames = SimpleNamespace(read=lambda f: np.zeros((60, 200, 3), np.uint8))
    ctx = SimpleNamespace(params=Params({**stages.correspond.PARAMS, **params}), inputs={"functional": fun, "precontact": pre},
                          dataset=SimpleNamespace(frames=lambda v: frames), item=SimpleNamespace(data={"video_id": "v"}),
                          backend=lambda cap: corresponder)
    return stages.correspond.run(ctx).data


def test_a_use_point_without_image_evidence_becomes_the_far_end_of_the_tool():
    # The box position lands on the handle of a turned tool; the far end is in the bowl.
    out = _correspond(BOX_POSITION, (60.0, 30.0))
    assert out["method"] == f"farthest_unmatched({BOX_POSITION})" and out["path"] == "tooluse"
    x, y = out["point"]
    assert 140 <= x < 190 and 15 <= y < 46
    kept = _correspond(BOX_POSITION, (120.0, 30.0), box_position=True)  # the old behaviour, on request
    assert kept["method"] == BOX_POSITION and kept["point"][0] < 140


def test_a_use_point_matched_in_the_image_is_kept_and_inset():
    out = _correspond("affine", (185.0, 30.0))
    assert out["method"] == "affine"
    assert 160 < out["point"][0] < 185  # moved a tenth of the way toward the grasp points, still in the bowl
