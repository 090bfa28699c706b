"""Detections as stored by the ``detect`` stage, and the contact evidence read from them."""

from __future__ import annotations

import base64
import functools
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from egomine.io.detections import hand_object
from egomine.types import (
    HAND_SIDES,
    HAND_STATES,
    Box,
    FrameDetections,
    HandDetection,
    HandSide,
    HandState,
    ObjectDetection,
    box_area,
    box_centre,
    box_intersection,
    box_iou,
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


# A stored window: its frame numbers, and its hands and objects as rows of these columns (float64,
# rounded to 6 decimals as every stored float is), base64 in one string each. A JSON object per
# detection cost about 45 ms per item to write and read back in five stages (bench, wild: 8 % of the
# item); the rows cost about 2.
HAND_COLUMNS = ("frame", "x1", "y1", "x2", "y2", "score", "state", "side", "offset_x", "offset_y")
OBJECT_COLUMNS = ("frame", "x1", "y1", "x2", "y2", "score")


def _rows_b64(rows: list[list[float]], width: int) -> str:
    a = np.round(np.asarray(rows, np.float64).reshape(-1, width), 6)
    return base64.b64encode(np.ascontiguousarray(a, "<f8").tobytes()).decode("ascii")


def _rows(text: str, width: int) -> np.ndarray:
    raw = base64.b64decode(text.encode("ascii"), validate=True)
    if len(raw) % (8 * width):
        raise ValueError(f"a stored detection window's rows are {len(raw)} bytes, not rows of {width} float64")
    return np.frombuffer(raw, "<f8").reshape(-1, width)


def pack_window(window: dict[int, FrameDetections]) -> dict:
    """``window`` (frame -> detections) as the ``detect`` stage stores it (read by ``load_window``)."""
    hands = [[f, *h.box, h.score, int(h.state), int(h.side), *h.offset] for f, d in window.items() for h in d.hands]
    objects = [[f, *o.box, o.score] for f, d in window.items() for o in d.objects]
    return {"frames": [int(f) for f in window], "hand_columns": list(HAND_COLUMNS),
            "hand_rows": _rows_b64(hands, len(HAND_COLUMNS)), "object_columns": list(OBJECT_COLUMNS),
            "object_rows": _rows_b64(objects, len(OBJECT_COLUMNS))}


def _unpack(w: dict) -> dict[int, FrameDetections]:
    return dict(_unpack_rows(w["hand_rows"], w["object_rows"], tuple(w["frames"])))


# Five stages of an item read the same stored window, one after another in one worker; the detections
# are immutable, so the last few windows unpacked are kept (about 12 ms an item on wild).
@functools.lru_cache(maxsize=4)
def _unpack_rows(hand_rows: str, object_rows: str, frames: tuple[int, ...]) -> dict[int, FrameDetections]:
    hands: dict[int, list[HandDetection]] = {}
    objects: dict[int, list[ObjectDetection]] = {}
    for f, x1, y1, x2, y2, score, state, side, ox, oy in _rows(hand_rows, len(HAND_COLUMNS)).tolist():
        try:
            st, sd = HAND_STATES[state], HAND_SIDES[side]
        except KeyError:
            raise ValueError(f"a stored detection window has a hand of state {state} / side {side}, "
                             "not a HandState / HandSide") from None
        hands.setdefault(int(f), []).append(HandDetection((x1, y1, x2, y2), score, st, sd, (ox, oy)))
    for f, x1, y1, x2, y2, score in _rows(object_rows, len(OBJECT_COLUMNS)).tolist():
        objects.setdefault(int(f), []).append(ObjectDetection((x1, y1, x2, y2), score))
    return {f: FrameDetections(f, tuple(hands.get(f, ())), tuple(objects.get(f, ()))) for f in frames}


def stored_window(source: DetectionSource, frames: Iterable[int], hand_min_score: float,
                  object_min_score: float) -> dict[int, FrameDetections]:
    """The detections of ``frames`` from ``source`` (its ``get(frame)``) with the hands and objects
    scoring below the thresholds dropped (``pack_window`` stores them)."""
    got = {}
    for f in frames:
        d = source.get(f)
        hands = tuple(h for h in d.hands if h.score >= hand_min_score)
        objects = tuple(o for o in d.objects if o.score >= object_min_score)
        got[f] = type(d)(f, hands, objects)
    return got


def load_window(data: dict, which: str) -> dict[int, FrameDetections]:
    """The per-frame detections of window ``which`` ("take" or "use") written by ``detect``: packed
    rows (``pack_window``), or one JSON object per frame (``to_json``: records before detect v3)."""
    w = data.get(which, {})
    if "hand_rows" in w:
        return _unpack(w)
    return {int(f): from_json(int(f), d) for f, d in w.items()}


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
                   margin_px: float = 0.0, offset_tolerance: float | None = None) -> ObjectDetection | None:
    """The hand's object by the detector's offset rule, if its box meets the hand box grown by
    ``margin_px`` (box jitter of a pixel or two must not lose a real contact). Never another
    object that merely overlaps: that would mine a neighbour of the tool. With ``offset_tolerance``,
    the offset's end must also lie in the object's box grown by that share of its longer side: the
    offset points at its object's centre, and where the tool's own detection is missing in a frame
    the nearest remaining centre is another object's (a sponge or a bowl beside it)."""
    obj = hand_object(hand, objects)
    if obj is None or box_intersection(expand_box(hand.box, margin_px), obj.box) is None:
        return None
    if offset_tolerance is not None:
        cx, cy = box_centre(hand.box)
        px, py = cx + hand.offset[0], cy + hand.offset[1]
        x1, y1, x2, y2 = expand_box(obj.box, offset_tolerance * max(obj.box[2] - obj.box[0], obj.box[3] - obj.box[1]))
        if not (x1 <= px <= x2 and y1 <= py <= y2):
            return None
    return obj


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


def fused_box(frames: dict[int, FrameDetections], f: int, contact_frame: int, carried: Box, radius: int,
              min_iou: float = 0.3) -> tuple[Box, int]:
    """The object's box in frame ``f`` as the per-side median of ``carried`` (the contact box carried
    there, or the box detected in ``f`` itself) and the detections matching it in the frames within
    ``radius`` of ``f`` and before ``contact_frame``. The object lies still until the hand takes it,
    so these are estimates of one box, each jittered on its own (a detector's corners move a few
    pixels from frame to frame; on a 5 px handle that is half the box). The neighbours' boxes are not
    registered to ``f``: the radius must stay short against camera motion (bench: 0.2 s is worse on
    `hard` than 0.1 s, 0.05 s worse on `wild`). Returns (box, how many estimates)."""
    boxes = [carried]
    for q in range(f - radius, min(f + radius + 1, contact_frame)):
        d = frames.get(q)
        if d is None or not d.objects:
            continue
        best = max(d.objects, key=lambda o: box_iou(o.box, carried))
        if box_iou(best.box, carried) >= min_iou:
            boxes.append(best.box)
    med = np.median(np.asarray(boxes, np.float64), axis=0)
    return (float(med[0]), float(med[1]), float(med[2]), float(med[3])), len(boxes)
