"""Tool-use evidence on a crafted clip: a knife held over a board, moved onto an onion
(egomine.mining.tooluse)."""

from __future__ import annotations

import numpy as np

from egomine.mining.tooluse import find_use_contact, split_tool_target, tool_and_target, walk_back
from egomine.types import FrameDetections, HandDetection, HandSide, HandState, ObjectDetection, box_iou

ONION = (200.0, 100.0, 240.0, 140.0)
FAR = (20.0, 20.0, 50.0, 50.0)  # another object, far from the tool


def _knife(x: float) -> tuple:
    return (x, 110.0, x + 50.0, 120.0)


def _frame(f: int, x: float, state=HandState.PORTABLE_OBJECT, objects=None) -> FrameDetections:
    """The hand holds the knife at ``x`` from its left: the hand box on the handle end."""
    knife = _knife(x)
    hand_box = (x - 20.0, 105.0, x + 5.0, 130.0)
    cx, cy = (hand_box[0] + hand_box[2]) / 2, (hand_box[1] + hand_box[3]) / 2
    offset = ((knife[0] + knife[2]) / 2 - cx, (knife[1] + knife[3]) / 2 - cy)
    hand = HandDetection(hand_box, 0.9, state, HandSide.RIGHT, offset)
    boxes = objects if objects is not None else (knife, ONION, FAR)
    return FrameDetections(f, (hand,), tuple(ObjectDetection(b, 0.9) for b in boxes))


def _clip() -> dict[int, FrameDetections]:
    """The knife moves right 5 px a frame from x=100 (frame 10); it meets the onion at frame 21 (x=155; at x=150 the boxes only touch)."""
    return {f: _frame(f, 100.0 + 5 * (f - 10)) for f in range(10, 30)}


def test_the_tool_is_the_held_object_and_the_target_the_nearest_other_one():
    tt = tool_and_target(_frame(5, 100.0))
    assert tt.tool_box == _knife(100.0) and tt.target_box == ONION and tt.frame == 5
    assert tool_and_target(_frame(5, 100.0, HandState.NO_CONTACT)) is None  # nothing held
    assert tool_and_target(_frame(5, 100.0, objects=(_knife(100.0),))) is None  # nothing to work on
    # A box that is the tool's own (a duplicate detection) or lies on the hand is no target.
    dup = (101.0, 110.0, 151.0, 120.0)
    on_hand = (80.0, 106.0, 104.0, 129.0)
    tt = tool_and_target(_frame(5, 100.0, objects=(_knife(100.0), dup, on_hand, FAR)))
    assert tt.target_box == FAR


def test_the_use_contact_is_the_first_frame_from_the_start_where_tool_and_target_meet():
    clip = _clip()
    assert box_iou(_knife(150.0), ONION) == 0 < box_iou(_knife(155.0), ONION)
    contact = find_use_contact(clip, first=10)
    assert contact.frame == 21
    assert find_use_contact(clip, first=25).frame == 25  # a later start: the first frame from it
    assert find_use_contact({f: d for f, d in clip.items() if f < 21}, 10) is None


def test_walking_back_finds_the_nearest_frame_where_tool_and_target_are_apart():
    clip = _clip()
    contact = find_use_contact(clip, 10)
    pre = walk_back(clip, contact, iou_below=0.3, max_back=8)
    assert pre.frame == 20 and box_iou(pre.tool_box, pre.target_box) < 0.3
    assert walk_back(clip, contact, iou_below=0.0, max_back=8) is None  # the boxes never overlap less than 0
    # Frames where the tool is not held are passed over.
    clip[20] = _frame(20, 150.0, HandState.NO_CONTACT)
    assert walk_back(clip, contact, 0.3, 8).frame == 19
    assert walk_back(clip, contact, 0.3, max_back=1) is None  # 20 alone is searched


def test_walking_back_follows_the_contact_target_not_the_nearest_object():
    clip = _clip()
    contact = find_use_contact(clip, 10)
    # Before contact another object lies nearer the knife than the onion does, the onion still detected.
    near = (165.0, 125.0, 180.0, 135.0)
    clip[20] = _frame(20, 150.0, objects=(_knife(150.0), ONION, near))
    assert tool_and_target(clip[20]).target_box == near
    pre = walk_back(clip, contact, 0.3, 8)
    assert pre.frame == 20 and pre.target_box == ONION
    # Where the onion is not detected, the frame is no pre-contact frame.
    clip[20] = _frame(20, 150.0, objects=(_knife(150.0), near, FAR))
    assert walk_back(clip, contact, 0.3, 8).frame == 19


def test_tool_and_target_masks_are_disjoint_and_a_swallowed_tool_keeps_its_pixels():
    tool = np.zeros((20, 40), bool)
    tool[8:12, 5:30] = True
    target = np.zeros_like(tool)
    target[0:20, 20:40] = True
    t, g = split_tool_target(tool, target)
    assert not (t & g).any() and t.sum() == 4 * 15 and g.sum() == target.sum()  # the target keeps the overlap
    whole = np.zeros_like(tool)
    whole[:, :] = True  # the target's mask covers the tool held over it
    t, g = split_tool_target(tool, whole)
    assert (t == tool).all() and not (t & g).any() and (t | g).all()
    t, g = split_tool_target(np.zeros_like(tool), target)
    assert not t.any() and (g == target).all()
