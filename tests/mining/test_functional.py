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


class _Segmenter:
    """Box prompts come back as the box's pixels (none with ``empty``); counts its calls."""

    def __init__(self, empty: bool = False):
        self.calls, self.empty = 0, empty

    def set_image(self, image: np.ndarray) -> None:
        self.shape = image.shape[:2]

    def predict(self, box=None, **_):
        from egomine.backends.base import SegmentResult
        from egomine.geometry.masks import box_mask

        self.calls += 1
        mask = np.zeros(self.shape, bool) if self.empty else box_mask(self.shape, box)
        return SegmentResult(mask=mask, score=0.5)


def _correspond(method: str, point, seg: _Segmenter | None = None, **params) -> dict:
    """The correspond stage on the crafted spoon (take pre-contact view) with a corresponder that
    answers ``point`` by ``method`` for a functional point from the use clip (no image evidence when
    ``method`` is the box position), and ``seg`` as the segmenter of the use view."""
    from types import SimpleNamespace

    from egomine.backends.base import CorrespondResult
    from egomine.engine.context import Params
    from egomine.geometry.masks import mask_to_png

    blobs = {"object_mask": mask_to_png(_spoon()), "object_solid": mask_to_png(_spoon())}
    pre = SimpleNamespace(data={"precontact_frame": 10, "object_box": (20, 15, 190, 46), "grasp_points": GRASP.tolist()},
                          blob=blobs.__getitem__)
    fun = SimpleNamespace(data={"window": "use", "frame": 90, "box": (10, 10, 50, 50), "target_box": (60, 10, 100, 50),
                                "path": "tooluse"})
    corr = SimpleNamespace(evidence=method != BOX_POSITION, score=0.1, map=lambda p: CorrespondResult(point, 0.1, method))
    backends = {"correspond": SimpleNamespace(correspondence=lambda *a: corr), "segment": seg or _Segmenter()}
    frames = SimpleNamespace(read=lambda f: np.zeros((60, 200, 3), np.uint8))
    ctx = SimpleNamespace(params=Params({**stages.correspond.PARAMS, **params}), inputs={"functional": fun, "precontact": pre},
                          dataset=SimpleNamespace(frames=lambda v: frames), item=SimpleNamespace(data={"video_id": "v"}),
                          backend=backends.__getitem__)
    out = stages.correspond.run(ctx)
    out.data["_blobs"] = out.blobs
    return out.data


def test_a_use_point_without_image_evidence_becomes_the_far_end_of_the_tool_unsegmented():
    # The box position lands on the handle of a turned tool; the far end is in the bowl. The use
    # view's tool and target are not segmented for a point that would not be carried.
    seg = _Segmenter()
    out = _correspond(BOX_POSITION, (60.0, 30.0), seg)
    assert out["method"] == f"farthest_unmatched({BOX_POSITION})" and out["path"] == "tooluse"
    x, y = out["point"]
    assert 140 <= x < 190 and 15 <= y < 46
    assert seg.calls == 0 and out["_blobs"] == {} and "use_point" not in out
    kept = _correspond(BOX_POSITION, (120.0, 30.0), box_position=True)  # the old behaviour, on request
    assert kept["method"] == BOX_POSITION and kept["point"][0] < 140


def test_a_use_point_matched_in_the_image_is_kept_and_inset():
    seg = _Segmenter()
    out = _correspond("affine", (185.0, 30.0), seg)
    assert out["method"] == "affine"
    assert 160 < out["point"][0] < 185  # moved a tenth of the way toward the grasp points, still in the bowl
    # The use view's point: the tool's pixel nearest the target, 3 px inside the tool; masks for QA.
    assert seg.calls == 2 and list(out["use_point"]) == [46.0, 13.0] and set(out["_blobs"]) == {"tool_mask", "target_mask"}


def test_a_corresponder_with_only_match_point_still_carries_the_use_point():
    # A third-party backend written before Corresponder.correspondence: every point is matched.
    from types import SimpleNamespace

    from egomine.backends.base import CorrespondResult, correspondence_of

    old = SimpleNamespace(match_point=lambda si, sb, p, di, db: CorrespondResult((p[0] + 100.0, p[1]), 0.7, "nn"))
    corr = correspondence_of(old, np.zeros((4, 4, 3), np.uint8), (0, 0, 3, 3), np.zeros((4, 4, 3), np.uint8), (0, 0, 3, 3))
    assert corr.evidence and corr.map((1.0, 2.0)).point == (101.0, 2.0)


def test_empty_use_view_masks_fall_back_to_the_far_end():
    out = _correspond("affine", (185.0, 30.0), _Segmenter(empty=True))
    assert out["method"] == "farthest_unmatched(no_use_mask)" and 140 <= out["point"][0] < 190
