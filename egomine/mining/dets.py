"""Detections as stored by the ``detect`` stage, and the contact evidence read from them."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from egomine.io.detections import hand_object
from egomine.types import (
    Box,
    FrameDetections,
    HandDetection,
    HandSide,
    HandState,
    ObjectDetection,
    box_area,
    box_intersection,
)

if TYPE_CHECKING:
    from egomine.io.dataset import DetectionSource

CONTACT_STATES = (HandState.PORTABLE_OBJECT, HandState.STATIONARY_OBJECT)


def window(centre: int, before: int, after: int, num_frames: int) -> list[int]:
    return list(range(max(1, centre - before), min(num_frames, centre + after) + 1))


def to_json(d: FrameDetections) -> dict:
    return {
        "hands": [{"box": list(h.box), "score": h.score, "state": int(h.state), "side": int(h.side),
                   "offset": list(h.offset)} for h in d.hands],
        "objects": [{"box": list(o.box), "score": o.score} for o in d.objects],
    }


def from_json(frame: int, d: dict) -> FrameDetections:
    hands = tuple(HandDetection(tuple(h["box"]), h["score"], HandState(h["state"]), HandSide(h["side"]),
                                tuple(h["offset"])) for h in d["hands"])
    objects = tuple(ObjectDetection(tuple(o["box"]), o["score"]) for o in d["objects"])
    return FrameDetections(frame, hands, objects)


def stored_window(source: DetectionSource, frames: Iterable[int], hand_min_score: float,
                  object_min_score: float) -> dict[str, dict]:
    """The detections of ``frames`` from ``source`` (its ``get(frame)``) with the hands and objects
    scoring below the thresholds dropped, as the ``detect`` stage stores them (``to_json``, keyed
    by the frame number as a string)."""
    got = {}
    for f in frames:
        d = source.get(f)
        hands = [h for h in d.hands if h.score >= hand_min_score]
        objects = [o for o in d.objects if o.score >= object_min_score]
        got[str(f)] = to_json(type(d)(f, tuple(hands), tuple(objects)))
    return got


def load_window(data: dict, which: str) -> dict[int, FrameDetections]:
    """The per-frame detections of window ``which`` ("take" or "use") written by ``detect``."""
    return {int(f): from_json(int(f), d) for f, d in data.get(which, {}).items()}


def hand_of(d: FrameDetections, side: HandSide | int) -> HandDetection | None:
    hands = [h for h in d.hands if h.side == side]
    return max(hands, key=lambda h: h.score) if hands else None


def in_contact(h: HandDetection | None) -> bool:
    return h is not None and h.state in CONTACT_STATES


def overlap_fraction(a: Box, b: Box) -> float:
    """Area of a∩b over the area of the smaller box."""
    inter = box_intersection(a, b)
    if inter is None:
        return 0.0
    return box_area(inter) / max(1e-6, min(box_area(a), box_area(b)))


def contact_object(hand: HandDetection, objects: Sequence[ObjectDetection],
                   margin_px: float = 0.0) -> ObjectDetection | None:
    """The hand's object by the detector's offset rule, if its box meets the hand box grown by
    ``margin_px`` (box jitter of a pixel or two must not lose a real contact). Never another
    object that merely overlaps: that would mine a neighbour of the tool."""
    obj = hand_object(hand, objects)
    if obj is not None and box_intersection(expand_box(hand.box, margin_px), obj.box) is not None:
        return obj
    return None


def vote_active_side(frames: Iterable[FrameDetections], portable_weight: float,
                     stationary_weight: float) -> tuple[HandSide | None, dict[str, float]]:
    """The hand that is in contact most, portable contact counting more than stationary."""
    votes = {HandSide.LEFT: 0.0, HandSide.RIGHT: 0.0}
    for d in frames:
        for h in d.hands:
            if h.state == HandState.PORTABLE_OBJECT:
                votes[h.side] += portable_weight
            elif h.state == HandState.STATIONARY_OBJECT:
                votes[h.side] += stationary_weight
    numbers = {"votes_left": votes[HandSide.LEFT], "votes_right": votes[HandSide.RIGHT]}
    if max(votes.values()) <= 0:
        return None, numbers
    # Ties go to the right hand, the more common active hand in egocentric kitchens.
    return (HandSide.RIGHT if votes[HandSide.RIGHT] >= votes[HandSide.LEFT] else HandSide.LEFT), numbers


def expand_box(box: Box, margin: float, size: tuple[int, int] | None = None) -> Box:
    x1, y1, x2, y2 = box[0] - margin, box[1] - margin, box[2] + margin, box[3] + margin
    if size is not None:
        w, h = size
        x1, y1, x2, y2 = max(0.0, x1), max(0.0, y1), min(w - 1.0, x2), min(h - 1.0, y2)
    return (x1, y1, x2, y2)


def scale_box(box: Box, factor: float, size: tuple[int, int]) -> Box:
    cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
    hw, hh = (box[2] - box[0]) * factor / 2, (box[3] - box[1]) * factor / 2
    return expand_box((cx - hw, cy - hh, cx + hw, cy + hh), 0.0, size)


def feature_mask(shape: tuple[int, int], exclude: Iterable[Box], margin_px: float,
                 region: Box | None = None) -> np.ndarray:
    """True where features may be taken: inside ``region`` (or everywhere), outside hands."""
    h, w = shape
    mask = np.zeros((h, w), bool) if region is not None else np.ones((h, w), bool)
    if region is not None:
        x1, y1, x2, y2 = (int(round(v)) for v in region)
        mask[max(0, y1):y2 + 1, max(0, x1):x2 + 1] = True
    for b in exclude:
        x1, y1, x2, y2 = (int(round(v)) for v in expand_box(b, margin_px))
        mask[max(0, y1):max(0, y2 + 1), max(0, x1):max(0, x2 + 1)] = False
    return mask
