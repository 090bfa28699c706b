"""Annotated critical frames as contact and pre-contact evidence (egomine.mining.critical)."""

from __future__ import annotations

from egomine.mining.critical import annotated_contact, annotated_first, annotated_precontact, window_frames
from egomine.types import FrameDetections, HandDetection, HandSide, HandState, ObjectDetection

TOOL = (100.0, 100.0, 140.0, 120.0)
P, N = HandState.PORTABLE_OBJECT, HandState.NO_CONTACT


def _hand(side, state, box=(90.0, 95.0, 110.0, 125.0)) -> HandDetection:
    # The offset points from the hand box centre (100, 110) to the tool's centre (120, 110).
    return HandDetection(box, 0.9, state, side, (20.0, 0.0))


def test_annotated_frames_inside_the_video_join_the_window():
    crit = {"pre_frame": 5, "contact_frame": 40, "post_frame": 500}
    assert window_frames([10, 11, 12], crit, num_frames=100) == [5, 10, 11, 12, 40]
    assert window_frames([10, 11], None, 100) == [10, 11]
    assert window_frames([10, 11], {"pre_45": 0, "pre_frame": 11}, 100) == [10, 11]  # frame 0 is no frame


def test_the_annotated_contact_is_taken_only_where_a_hand_meets_its_object():
    objects = (ObjectDetection(TOOL, 0.9),)
    frames = {40: FrameDetections(40, (_hand(HandSide.LEFT, P),), objects),
              41: FrameDetections(41, (_hand(HandSide.LEFT, N),), objects)}
    d, side = annotated_contact(frames, {"contact_frame": 40}, margin_px=2.0)
    assert d is frames[40] and side == HandSide.LEFT
    assert annotated_contact(frames, {"contact_frame": 41}, 2.0) is None  # the hand there is not in contact
    assert annotated_contact(frames, {"contact_frame": 99}, 2.0) is None  # not among the detections
    assert annotated_contact(frames, {"pre_frame": 40}, 2.0) is None  # no contact frame annotated
    assert annotated_contact(frames, None, 2.0) is None


def test_of_two_hands_in_contact_the_one_overlapping_its_object_most_is_active_and_ties_go_right():
    objects = (ObjectDetection(TOOL, 0.9),)
    deep = _hand(HandSide.LEFT, P, (105.0, 95.0, 125.0, 125.0))  # 20 of its 20 px width over the tool
    deep = HandDetection(deep.box, 0.9, P, HandSide.LEFT, (5.0, 0.0))
    shallow = _hand(HandSide.RIGHT, P)  # 10 of 20 px over the tool
    frames = {40: FrameDetections(40, (deep, shallow), objects)}
    assert annotated_contact(frames, {"contact_frame": 40}, 2.0)[1] == HandSide.LEFT
    twin = HandDetection(shallow.box, 0.9, P, HandSide.LEFT, shallow.offset)
    frames = {40: FrameDetections(40, (twin, shallow), objects)}
    assert annotated_contact(frames, {"contact_frame": 40}, 2.0)[1] == HandSide.RIGHT


def test_annotated_pre_contact_frames_come_nearest_first_and_before_contact_only():
    crit = {"pre_45": 10, "pre_30": 20, "pre_15": 30, "pre_frame": 40, "contact_frame": 45}
    assert annotated_precontact(crit, 45) == [40, 30, 20, 10]
    assert annotated_precontact(crit, 30) == [20, 10]
    assert annotated_precontact({"pre_frame": 40, "pre_15": 40}, 45) == [40]  # one frame once
    assert annotated_precontact(None, 45) == []


def test_annotated_candidates_come_first_and_the_rest_stay_within_reach():
    box = (0.0, 0.0, 1.0, 1.0)
    cands = [(99, box), (98, box), (90, box), (70, box), (40, box)]
    got = annotated_first(cands, annotated=[40, 90, 50], contact_frame=100, max_back=30)
    assert [f for f, _ in got] == [40, 90, 99, 98, 70]  # annotated in their order (50 is no candidate)
    assert annotated_first(cands, [], 100, 5) == cands[:2]
