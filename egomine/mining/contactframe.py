"""The contact frame of a take: the first frame where the active hand holds its object.

The detector's contact state flickers: a frame in contact that the next frames do not keep is not
the take. The contact points are then taken inside the hand∩object overlap (``overlap_box``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from egomine.mining import dets
from egomine.types import Box, FrameDetections, HandDetection, HandSide, ObjectDetection, box_intersection


@dataclass
class Contact:
    """The contact frame's detections, its active hand and the object that hand holds."""

    frame: FrameDetections
    hand: HandDetection
    object: ObjectDetection


def first_contact(search: Sequence[FrameDetections], side: HandSide | int, *, persist: int, margin_px: float,
                  check_flicker: bool = True) -> tuple[Contact | None, int]:
    """The first frame of ``search`` where the ``side`` hand is in contact with its object
    (``dets.contact_object`` with ``margin_px``). With ``check_flicker``, a contact state that most
    of the ``persist`` following frames with that hand detected do not keep is passed over.
    Returns (contact or None, contact states passed over as flicker)."""
    flickers = 0
    for i, d in enumerate(search):
        hand = dets.hand_of(d, side)
        if not dets.in_contact(hand):
            continue
        later = [dets.hand_of(e, side) for e in search[i + 1:i + 1 + persist]]
        later = [h for h in later if h is not None]
        if check_flicker and later and sum(map(dets.in_contact, later)) < 0.5 * len(later):
            flickers += 1
            continue
        obj = dets.contact_object(hand, d.objects, margin_px)
        if obj is not None:
            return Contact(d, hand, obj), flickers
    return None, flickers


def overlap_box(hand_box: Box, object_box: Box, margin_px: float, size: tuple[int, int]) -> Box:
    """The hand∩object box, the hand box grown by ``margin_px`` before the intersection (a hand
    touching the object's edge still overlaps it) and the result grown by it again, inside the frame."""
    return dets.expand_box(box_intersection(dets.expand_box(hand_box, margin_px), object_box), margin_px, size)
