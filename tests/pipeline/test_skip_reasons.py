"""Every skip reason of the mining stages is reachable by a crafted input, with its numbers."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from egomine.backends.base import SegmentResult
from egomine.engine.context import Params
from egomine.engine.stage import discover
from egomine.geometry.masks import mask_to_png
from egomine.mining import dets
from egomine.mining.tooluse import use_point
from egomine.types import FrameDetections, HandDetection, HandSide, HandState, ObjectDetection

SPECS = discover()
W, H = 456, 256


class Frames:
    def __init__(self, n: int, image=None):
        self.num_frames, self.size = n, (W, H)
        self.image = np.zeros((H, W, 3), np.uint8) if image is None else image

    def read(self, f: int) -> np.ndarray:
        return self.image


class Dataset:
    def __init__(self, frames: Frames, detections: dict[int, FrameDetections] | None = None):
        self._frames, self._dets = frames, detections or {}

    def frames(self, video):
        return self._frames

    def detections(self, video):
        return SimpleNamespace(get=lambda f: self._dets.get(f, FrameDetections(f)))

    def frame_rate(self, video):
        return 50.0


class Segmenter:
    """Returns the box filled, or nothing when ``empty``."""

    def __init__(self, empty: bool = False):
        self.empty = empty

    def set_image(self, image):
        self.shape = image.shape[:2]

    def predict(self, points=None, labels=None, box=None, multimask=True, mask_prior=None, coarse=False):
        m = np.zeros(self.shape, bool)
        if not self.empty and box is not None:
            m[int(box[1]):int(box[3]) + 1, int(box[0]):int(box[2]) + 1] = True
        return SegmentResult(m, 0.5)


def result(data: dict, blobs: dict | None = None, ok: bool = True):
    rec = SimpleNamespace(reason=None if ok else "x", key="k", numbers={})
    return SimpleNamespace(data=data, ok=ok, blob=lambda n: blobs[n], record=rec)


def run(stage: str, *, item=None, inputs=None, dataset=None, segmenter=None, **params):
    spec = SPECS[stage]
    p = Params({**spec.params, **params})
    ctx = SimpleNamespace(params=p, inputs=inputs or {}, dataset=dataset, seed=1, key="k",
                          item=SimpleNamespace(id="P01_101_0", data=item or {}),
                          backend=lambda cap: segmenter or Segmenter())
    return spec.run(ctx)


def hand(box, state=HandState.PORTABLE_OBJECT, offset=(0.0, 0.0)):
    return HandDetection(box, 0.9, state, HandSide.RIGHT, offset)


ITEM = {"video_id": "P01_101", "take": {"start_frame": 50}, "use": None}
TOOL = (100.0, 100.0, 140.0, 120.0)
HAND_ON_TOOL = (135.0, 110.0, 170.0, 150.0)


def det_window(frames: dict[int, FrameDetections]) -> dict:
    return {"size": [W, H], "frame_rate": 50.0, "take": {str(f): dets.to_json(d) for f, d in frames.items()},
            "use": {str(f): dets.to_json(d) for f, d in frames.items()}}


def test_detect_skips():
    empty = Dataset(Frames(200))
    assert run("detect", item=ITEM, dataset=empty).reason == "no_hands_detected"
    late = {**ITEM, "take": {"start_frame": 500}}  # a narration past the end of a short video
    out = run("detect", item=late, dataset=Dataset(Frames(10)))
    assert out.reason == "window_outside_video" and out.numbers["num_frames"] == 10


def test_contact_skips():
    no_contact = {f: FrameDetections(f, (hand(HAND_ON_TOOL, HandState.NO_CONTACT),), (ObjectDetection(TOOL, 0.9),))
                  for f in range(40, 60)}
    out = run("contact", item=ITEM, inputs={"detect": result(det_window(no_contact))}, dataset=Dataset(Frames(200)))
    assert out.reason == "no_contact_state" and out.numbers["frames_searched"] > 0
    no_object = {f: FrameDetections(f, (hand(HAND_ON_TOOL),), ()) for f in range(40, 60)}
    out = run("contact", item=ITEM, inputs={"detect": result(det_window(no_object))}, dataset=Dataset(Frames(200)))
    assert out.reason == "no_contact_frame"


def _contact_data(cf=50):
    return {"contact_frame": cf, "side": int(HandSide.RIGHT), "object_box": TOOL, "hand_box": HAND_ON_TOOL,
            "contact_points": [[137.0, 112.0]]}


def test_precontact_skips():
    always_touching = {f: FrameDetections(f, (hand(HAND_ON_TOOL),), (ObjectDetection(TOOL, 0.9),)) for f in range(1, 51)}
    inputs = {"detect": result(det_window(always_touching)), "contact": result(_contact_data())}
    out = run("precontact", item=ITEM, inputs=inputs, dataset=Dataset(Frames(200)))
    assert out.reason == "object_never_visible"
    hand_away = {f: FrameDetections(f, (hand((300.0, 200.0, 340.0, 240.0), HandState.NO_CONTACT),),
                                    (ObjectDetection(TOOL, 0.9),)) for f in range(1, 51)}
    inputs = {"detect": result(det_window(hand_away)), "contact": result(_contact_data())}
    # Blank frames: no features, so every candidate's homography is rejected, with the counts.
    out = run("precontact", item=ITEM, inputs=inputs, dataset=Dataset(Frames(200)), plate=False)
    assert out.reason == "homography_rejected" and out.numbers["rejected_too_few_matches"] >= 1
    # Textured frames and an identity motion pass the checks; an empty object mask then skips.
    rng = np.random.default_rng(0)
    texture = (rng.random((H, W, 3)) * 255).astype(np.uint8)
    out = run("precontact", item=ITEM, inputs=inputs, dataset=Dataset(Frames(200, texture)), plate=False,
              segmenter=Segmenter(empty=True))
    assert out.reason == "empty_object_mask"


def _use_item():
    return {**ITEM, "use": {"start_frame": 50}}


def test_tooluse_skips():
    assert run("tooluse", item=ITEM, inputs={}, dataset=Dataset(Frames(200))).reason == "no_use_narration"
    idle = {f: FrameDetections(f, (hand(HAND_ON_TOOL, HandState.NO_CONTACT),), (ObjectDetection(TOOL, 0.9),))
            for f in range(1, 80)}
    out = run("tooluse", item=_use_item(), inputs={"detect": result(det_window(idle))}, dataset=Dataset(Frames(200)))
    assert out.reason == "no_tool_target_contact"
    target = (110.0, 100.0, 150.0, 120.0)  # IoU 0.6 with the held tool in every frame
    stuck = {f: FrameDetections(f, (hand(HAND_ON_TOOL, offset=(-30.0, -20.0)),),
                                (ObjectDetection(TOOL, 0.9), ObjectDetection(target, 0.9))) for f in range(1, 80)}
    out = run("tooluse", item=_use_item(), inputs={"detect": result(det_window(stuck))}, dataset=Dataset(Frames(200)))
    assert out.reason == "iou_never_below_threshold" and out.numbers["iou_below"] == pytest.approx(0.3)
    near = (125.0, 100.0, 165.0, 120.0)  # the same target, IoU 0.23 with the tool before frame 50
    meet = {f: FrameDetections(f, (hand(HAND_ON_TOOL, offset=(-30.0, -20.0)),),
                               (ObjectDetection(TOOL, 0.9), ObjectDetection(near if f < 50 else target, 0.9)))
            for f in range(1, 80)}
    out = run("tooluse", item=_use_item(), inputs={"detect": result(det_window(meet))}, dataset=Dataset(Frames(200)))
    assert out.status == "ok" and out.data["precontact_frame"] < 50 and out.data["target_box"] == list(near)
    # Its point is taken by correspond (use_point); with empty masks there is none to carry.
    found = use_point(Segmenter(empty=True), Frames(200).read(out.data["precontact_frame"]), out.data["tool_box"],
                      out.data["target_box"], 3)
    assert found.point is None and not found.tool_mask.any()


class SwallowingSegmenter(Segmenter):
    """The target's mask is its box grown by 30 px: it covers the whole tool held over it."""

    def predict(self, points=None, labels=None, box=None, multimask=True, mask_prior=None, coarse=False):
        grow = 30 if box is not None and box[0] > 120 else 0
        return super().predict(box=(box[0] - grow, box[1] - grow, box[2] + grow, box[3] + grow))


def test_the_use_point_stays_on_a_tool_whose_target_mask_swallowed_it():
    near, target = (125.0, 100.0, 165.0, 120.0), (110.0, 100.0, 150.0, 120.0)
    meet = {f: FrameDetections(f, (hand(HAND_ON_TOOL, offset=(-30.0, -20.0)),),
                               (ObjectDetection(TOOL, 0.9), ObjectDetection(near if f < 50 else target, 0.9)))
            for f in range(1, 80)}
    out = run("tooluse", item=_use_item(), inputs={"detect": result(det_window(meet))}, dataset=Dataset(Frames(200)))
    assert out.status == "ok", out.reason
    x, y = use_point(SwallowingSegmenter(), Frames(200).read(out.data["precontact_frame"]), out.data["tool_box"],
                     out.data["target_box"], 3).point
    assert TOOL[0] <= x <= TOOL[2] and TOOL[1] <= y <= TOOL[3]  # on the tool, not on the target


def test_segment_skips_an_empty_part():
    mask = np.zeros((H, W), bool)
    mask[100:121, 100:141] = True
    pre = result({"grasp_points": [[105.0, 110.0]], "object_box": TOOL, "precontact_frame": 40},
                 {"object_mask": mask_to_png(mask)})
    out = run("segment", item=ITEM, inputs={"precontact": pre, "correspond": result({"point": [135.0, 110.0]})},
              dataset=Dataset(Frames(200)), segmenter=Segmenter(empty=True))
    assert out.reason == "empty_mask" and out.numbers["graspable_area"] == 0
