"""Values that vary over an item's window, as per-frame series for the QA recording's plots.

* ``hand_clearance``: per take-window frame, the gap (px) between each hand box and the box of the
  object the hand takes (the detection that overlaps the contact stage's object box most), and the
  fraction of that object box the hands cover. Computed from the stored detections.
* ``frame_records``: generic: every numeric field of every list of per-frame records a stage stored
  (dicts with an integer ``"frame"``, e.g. precontact's ``candidates``: inliers, reprojection error,
  clean-view scores) and of every mapping keyed by frame number. Nothing is assumed about the names,
  so a stage that starts storing a new per-frame score gets a plot without a change here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from egomine.mining import dets
from egomine.types import Box, box_intersection, box_iou

Series = dict[str, dict[int, float]]
# Fields of per-frame records that name other frames rather than measure something.
_NOT_VALUES = {"frame", "partner"}
MIN_OBJECT_IOU = 0.1  # below this, no detection in the frame is taken to be the contact object


def box_gap_px(a: Box, b: Box) -> float:
    """Distance (px) between two boxes: 0 when they touch or overlap."""
    dx = max(0.0, max(a[0], b[0]) - min(a[2], b[2]))
    dy = max(0.0, max(a[1], b[1]) - min(a[3], b[3]))
    return math.hypot(dx, dy)


def _cover(obj: Box, hand: Box) -> float:
    inter = box_intersection(obj, hand)
    area = (obj[2] - obj[0]) * (obj[3] - obj[1])
    return 0.0 if inter is None or area <= 0 else (inter[2] - inter[0]) * (inter[3] - inter[1]) / area


def hand_clearance(detect_data: Mapping[str, Any], object_box: Box) -> Series:
    """Per take-window frame: ``clearance_px/<side>`` for each detected hand, and ``hand_cover``."""
    out: Series = {}
    for f, d in sorted(dets.load_window(dict(detect_data), "take").items()):
        ious = [box_iou(tuple(o.box), object_box) for o in d.objects]
        if not ious or max(ious) < MIN_OBJECT_IOU:
            continue
        obj = tuple(d.objects[ious.index(max(ious))].box)
        for h in d.hands:
            out.setdefault(f"clearance_px/{h.side.name.lower()}", {})[f] = round(box_gap_px(tuple(h.box), obj), 3)
        out.setdefault("hand_cover", {})[f] = round(max((_cover(obj, tuple(h.box)) for h in d.hands), default=0.0), 4)
    return out


def _number(v: Any) -> float | None:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        return None
    return float(v)


def _frame_key(k: Any) -> int | None:
    s = str(k)
    return int(s) if s.lstrip("-").isdigit() else None


def frame_records(data: Mapping[str, Any]) -> Series:
    """Every numeric per-frame value in a stage's data, as ``<key>/<field>`` (or ``<key>``) series."""
    out: Series = {}
    for key, v in data.items():
        if isinstance(v, list) and v and all(isinstance(r, dict) and isinstance(r.get("frame"), int) for r in v):
            rows = [(r["frame"], r) for r in v]
        elif isinstance(v, dict) and v and all(_frame_key(k) is not None for k in v):
            rows = [(_frame_key(k), r if isinstance(r, dict) else {"": r}) for k, r in v.items()]
        else:
            continue
        for f, row in rows:
            for field, x in row.items():
                if field in _NOT_VALUES or str(field).endswith("_frame") or (x := _number(x)) is None:
                    continue
                out.setdefault(f"{key}/{field}" if field else str(key), {})[f] = x
    return out
