"""Annotated critical frames (Ego4D FHO) as contact and pre-contact evidence.

A clip narration may carry ``critical_frames`` (``pre_45`` ... ``contact_frame``, ``pnr_frame``,
``post_frame``; egomine frame numbers, see ``Dataset.critical_frames``). They are human-checked,
so the stages try them before searching the detections, and record which path they took.
"""

from __future__ import annotations

from egomine.io.ego4d import PRE_FRAMES
from egomine.mining import dets
from egomine.types import Box, FrameDetections, HandSide


def window_frames(window: list[int], critical: dict[str, int] | None, num_frames: int) -> list[int]:
    """A detection window plus the clip's annotated critical frames that lie in the video."""
    extra = {f for f in (critical or {}).values() if 1 <= f <= num_frames}
    return sorted(set(window) | extra)


def annotated_contact(frames: dict[int, FrameDetections], critical: dict[str, int] | None,
                      margin_px: float) -> tuple[FrameDetections, HandSide] | None:
    """(detections, active side) at the annotated contact frame, if a hand there is in contact with
    an object by the offset rule (``dets.contact_object``); of two such hands, the one whose box
    overlaps its object most. None without an annotation or such a hand."""
    d = frames.get((critical or {}).get("contact_frame", -1))
    if d is None:
        return None
    best: tuple[float, HandSide] | None = None
    for side in (HandSide.RIGHT, HandSide.LEFT):  # right first: it wins ties, as in vote_active_side
        hand = dets.hand_of(d, side)
        obj = dets.contact_object(hand, d.objects, margin_px) if dets.in_contact(hand) else None
        if obj is not None and (best is None or dets.overlap_fraction(hand.box, obj.box) > best[0]):
            best = (dets.overlap_fraction(hand.box, obj.box), side)
    return (d, best[1]) if best else None


def annotated_precontact(critical: dict[str, int] | None, contact_frame: int) -> list[int]:
    """The annotated pre-contact frames before ``contact_frame``, nearest first (pre_frame, pre_15, ...)."""
    got = [(critical or {}).get(k) for k in PRE_FRAMES]
    return list(dict.fromkeys(f for f in got if f is not None and f < contact_frame))


def annotated_first(cands: list[tuple[int, Box]], annotated: list[int], contact_frame: int,
                    max_back: int) -> list[tuple[int, Box]]:
    """Candidates at annotated frames first (in ``annotated`` order), then the others within
    ``max_back`` frames of contact, in their own order."""
    by_frame = dict(cands)
    first = [(f, by_frame[f]) for f in annotated if f in by_frame]
    rest = [(f, b) for f, b in cands if f not in annotated and contact_frame - f <= max_back]
    return first + rest
