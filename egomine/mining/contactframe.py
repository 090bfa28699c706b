"""The contact frame of a take: the first frame where the active hand holds its object.

The detector's contact state flickers: a frame in contact that the next frames do not keep is not
the take. The contact points are then taken inside the hand∩object overlap (``overlap_box``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from egomine.mining import dets
from egomine.types import (
    Box,
    FrameDetections,
    HandDetection,
    HandSide,
    ObjectDetection,
    box_intersection,
    box_iou,
)

# A following frame's object with at least this IoU is the same object (boxes jitter frame to frame).
KEPT_IOU = 0.3


@dataclass
class Contact:
    """The contact frame's detections, its active hand and the object that hand holds."""

    frame: FrameDetections
    hand: HandDetection
    object: ObjectDetection


def first_contact(search: Sequence[FrameDetections], side: HandSide | int, *, persist: int, margin_px: float,
                  check_flicker: bool = True, offset_tolerance: float | None = None) -> tuple[Contact | None, int]:
    """The first frame of ``search`` where the ``side`` hand is in contact with its object
    (``dets.contact_object`` with ``margin_px`` and ``offset_tolerance``). With ``check_flicker``, a
    contact state that most of the ``persist`` following frames with that hand detected do not keep
    is passed over, and so is an object that the following frames' offsets do not keep pointing at
    (the tool's detection missing in this frame, the offset rule's nearest object is another one).
    Returns (contact or None, contact states and objects passed over as flicker)."""
    flickers = 0
    for i, d in enumerate(search):
        hand = dets.hand_of(d, side)
        if not dets.in_contact(hand):
            continue
        following = [e for e in search[i + 1:i + 1 + persist] if dets.hand_of(e, side) is not None]
        later = [dets.hand_of(e, side) for e in following]
        if check_flicker and later and sum(map(dets.in_contact, later)) < 0.5 * len(later):
            flickers += 1
            continue
        obj = dets.contact_object(hand, d.objects, margin_px, offset_tolerance)
        if obj is None:
            continue
        if check_flicker:
            held = [dets.contact_object(h, e.objects, margin_px, offset_tolerance)
                    for h, e in zip(later, following, strict=True)]
            held = [o for o in held if o is not None]
            kept = sum(box_iou(o.box, obj.box) >= KEPT_IOU for o in held)
            if kept < len(held) - kept:
                flickers += 1
                continue
        return Contact(d, hand, obj), flickers
    return None, flickers


def overlap_box(hand_box: Box, object_box: Box, margin_px: float, size: tuple[int, int]) -> Box:
    """The hand∩object box, the hand box grown by ``margin_px`` before the intersection (a hand
    touching the object's edge still overlaps it) and the result grown by it again, inside the frame."""
    return dets.expand_box(box_intersection(dets.expand_box(hand_box, margin_px), object_box), margin_px, size)
