"""Box arithmetic of the generator's own: the truth it writes must not come from the code it tests.

The miner decides with ``egomine.types`` and ``egomine.mining.dets``; the generator's rules
(a tool-use pre-contact frame has tool/target IoU below 0.3, an annotator's pre-contact frame has
the hand box a gap away from the tool box) are computed here, so that a change or a bug there
shows as a test failure instead of moving the ground truth along with it. Boxes are
(x1, y1, x2, y2) pixels.
"""

from __future__ import annotations

from egomine.types import Box, Point


def box_centre(b: Box) -> Point:
    return ((b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0)


def _area(b: Box) -> float:
    return max(0.0, b[2] - b[0]) * max(0.0, b[3] - b[1])


def box_iou(a: Box, b: Box) -> float:
    """Intersection over union; 0 for boxes that only touch."""
    w = min(a[2], b[2]) - max(a[0], b[0])
    h = min(a[3], b[3]) - max(a[1], b[1])
    if w <= 0 or h <= 0:
        return 0.0
    inter = w * h
    return inter / (_area(a) + _area(b) - inter)


def boxes_apart(a: Box, b: Box, gap: float) -> bool:
    """True when ``a`` grown by ``gap`` on every side does not overlap ``b`` (touching is apart)."""
    x1, y1 = max(a[0] - gap, b[0]), max(a[1] - gap, b[1])
    x2, y2 = min(a[2] + gap, b[2]), min(a[3] + gap, b[3])
    return x2 <= x1 or y2 <= y1
