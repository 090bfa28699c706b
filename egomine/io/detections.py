"""Hand-object detections for any video: the hand's object, scaling, JSON lines and raw 100DOH arrays.

JSON lines format (one record per frame, pixels of a frame size the caller states)::

    {"frame": 12, "hands": [{"box": [x1, y1, x2, y2], "score": 0.9, "state": 3, "side": 1,
                             "offset": [dx, dy]}],
     "objects": [{"box": [x1, y1, x2, y2], "score": 0.8}]}

``state`` and ``side`` are the HandState / HandSide numbers or names (``"PORTABLE_OBJECT"``, ``"RIGHT"``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from egomine.errors import InputError
from egomine.fileio import atomic_write
from egomine.types import (
    Box,
    FrameDetections,
    HandDetection,
    HandSide,
    HandState,
    ObjectDetection,
    box_centre,
    box_iou,
)


def hand_object(hand: HandDetection, objects: Sequence[ObjectDetection]) -> ObjectDetection | None:
    """The object whose box centre is nearest to hand centre + offset; None for NO_CONTACT or no objects."""
    if hand.state == HandState.NO_CONTACT or not objects:
        return None
    cx, cy = box_centre(hand.box)
    px, py = cx + hand.offset[0], cy + hand.offset[1]

    def dist(o: ObjectDetection) -> float:
        ox, oy = box_centre(o.box)
        return (ox - px) ** 2 + (oy - py) ** 2

    return min(objects, key=dist)  # min keeps the first on ties: deterministic


def _scale_box(b: Box, sx: float, sy: float) -> Box:
    return (b[0] * sx, b[1] * sy, b[2] * sx, b[3] * sy)


def scale_detections(d: FrameDetections, sx: float, sy: float) -> FrameDetections:
    """Detections with x multiplied by ``sx`` and y by ``sy`` (boxes and offsets)."""
    hands = tuple(
        HandDetection(
            _scale_box(h.box, sx, sy), h.score, h.state, h.side, (h.offset[0] * sx, h.offset[1] * sy)
        )
        for h in d.hands
    )
    objects = tuple(ObjectDetection(_scale_box(o.box, sx, sy), o.score) for o in d.objects)
    return FrameDetections(d.frame, hands, objects)


def threshold_detections(
    d: FrameDetections, hand_threshold: float, object_threshold: float
) -> FrameDetections:
    """Only the hands and objects scoring at least their threshold (order kept)."""
    return FrameDetections(
        d.frame,
        tuple(h for h in d.hands if h.score >= hand_threshold),
        tuple(o for o in d.objects if o.score >= object_threshold),
    )


def merge_detections(primary: FrameDetections, secondary: FrameDetections, iou: float = 0.5) -> FrameDetections:
    """``primary`` (e.g. human-annotated) with what only ``secondary`` (a detector) adds: hands of a
    side ``primary`` lacks, and objects overlapping none of ``primary``'s by ``iou`` or more."""
    sides = {h.side for h in primary.hands}
    hands = primary.hands + tuple(h for h in secondary.hands if h.side not in sides)
    objects = primary.objects + tuple(
        o for o in secondary.objects if all(box_iou(o.box, p.box) < iou for p in primary.objects)
    )
    return FrameDetections(primary.frame, hands, objects)


def _enum(cls: type, value: object):
    if isinstance(value, str):
        return cls[value.upper()]
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{cls.__name__} must be an int or name, got {value!r}")
    return cls(value)


def _numbers(value: object, n: int, what: str) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != n:
        raise ValueError(f"{what} must be a list of {n} numbers, got {value!r}")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ValueError(f"{what} must hold finite numbers, got {value!r}")
        out.append(float(v))
    return tuple(out)


def _score(rec: dict) -> float:
    return _numbers([rec.get("score")], 1, "score")[0]


def _record(rec: object, sx: float, sy: float) -> FrameDetections:
    if not isinstance(rec, dict) or not isinstance(rec.get("frame"), int) or isinstance(rec["frame"], bool):
        raise ValueError("each line must be an object with an integer 'frame'")
    hands = tuple(
        HandDetection(
            _numbers(h.get("box"), 4, "box"),
            _score(h),
            _enum(HandState, h.get("state", 0)),
            _enum(HandSide, h.get("side", 1)),
            _numbers(h.get("offset", [0, 0]), 2, "offset"),
        )
        for h in rec.get("hands", [])
    )
    objects = tuple(
        ObjectDetection(_numbers(o.get("box"), 4, "box"), _score(o)) for o in rec.get("objects", [])
    )
    return scale_detections(FrameDetections(rec["frame"], hands, objects), sx, sy)


def read_detections_jsonl(
    path: Path,
    width: int,
    height: int,
    *,
    target_size: tuple[int, int] | None = None,
) -> dict[int, FrameDetections]:
    """Read per-frame detections given in pixels of ``width`` x ``height``, rescaled to ``target_size``."""
    sx, sy = (1.0, 1.0) if target_size is None else (target_size[0] / width, target_size[1] / height)
    out: dict[int, FrameDetections] = {}
    try:
        lines = Path(path).read_bytes().splitlines()
    except OSError as e:
        raise InputError(path, f"cannot read detections: {e.strerror or e}") from e
    for line_no, raw in enumerate(lines, start=1):
        try:
            text = raw.decode("utf-8-sig" if line_no == 1 else "utf-8")
        except UnicodeDecodeError as e:
            raise InputError(path, f"bytes that are not UTF-8 text ({raw[e.start:e.start + 4]!r})", line_no) from e
        if not text.strip():
            continue
        try:
            d = _record(json.loads(text), sx, sy)
        except (ValueError, KeyError, TypeError, AttributeError) as e:
            raise InputError(path, f"bad detections record: {e}", line_no) from e
        if d.frame in out:
            raise InputError(path, f"frame {d.frame} appears twice", line_no)
        out[d.frame] = d
    return out


def write_detections_jsonl(path: Path, detections: Sequence[FrameDetections]) -> None:
    """Write one JSON line per frame (sorted by frame), in the pixels the detections are in."""
    lines = []
    for d in sorted(detections, key=lambda d: d.frame):
        rec = {
            "frame": d.frame,
            "hands": [
                {
                    "box": list(h.box),
                    "score": h.score,
                    "state": int(h.state),
                    "side": int(h.side),
                    "offset": list(h.offset),
                }
                for h in d.hands
            ],
            "objects": [{"box": list(o.box), "score": o.score} for o in d.objects],
        }
        lines.append(json.dumps(rec, sort_keys=True))
    atomic_write(path, ("\n".join(lines) + "\n").encode("utf-8"))


def from_100doh(hand_dets: np.ndarray | None, obj_dets: np.ndarray | None, frame: int) -> FrameDetections:
    """Convert raw 100DOH detector arrays (original-image pixels) into FrameDetections.

    ``hand_dets`` rows are ``[x1, y1, x2, y2, score, state, mag, dx, dy, side]``; the offset point is
    ``centre + mag * 10000 * (dx, dy)``, so the offset vector is ``mag * 10000 * (dx, dy)``.
    ``obj_dets`` rows use their first 5 numbers. Either may be None (the detector's "nothing found").
    """
    hands: list[HandDetection] = []
    for r in np.asarray(hand_dets if hand_dets is not None else np.zeros((0, 10)), dtype=np.float64):
        if r.shape[0] < 10:
            raise ValueError(f"100DOH hand row needs 10 numbers, got {r.shape[0]}")
        scale = r[6] * 10000.0
        hands.append(
            HandDetection(
                tuple(float(v) for v in r[:4]),
                float(r[4]),
                HandState(int(r[5])),
                HandSide(int(r[9])),
                (float(scale * r[7]), float(scale * r[8])),
            )
        )
    objects = [
        ObjectDetection(tuple(float(v) for v in r[:4]), float(r[4]))
        for r in np.asarray(obj_dets if obj_dets is not None else np.zeros((0, 5)), dtype=np.float64)
    ]
    return FrameDetections(frame, tuple(hands), tuple(objects))
