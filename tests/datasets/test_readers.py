"""The pieces behind the Ego4D and generic paths: nouns, FHO matching and boxes, merging, the CSV, critical frames."""

from __future__ import annotations

import pytest

from egomine.errors import InputError
from egomine.io.detections import merge_detections
from egomine.io.ego4d import FhoAction, FhoBox, FhoDetections, action_detections, match_action, parse_nouns
from egomine.io.generic import read_generic_narrations, time_to_frame
from egomine.mining.critical import annotated_contact, annotated_first, annotated_precontact, window_frames
from egomine.types import FrameDetections, HandDetection, HandSide, HandState, Narration, ObjectDetection

UID = "v1"


def test_nouns_include_the_tool_of_a_prepositional_phrase():
    assert parse_nouns("C cuts the bread with the knife") == ("bread", "knife")
    assert parse_nouns("C picks a knife from the table") == ("knife", "table")
    assert parse_nouns("C pours water from the cup into the bowls") == ("water", "cup", "bowl")
    assert parse_nouns("C walks") == ()


def _action(index: int, text: str, start: int, end: int, sec: float | None, ft_boxes=None, crit=None) -> FhoAction:
    return FhoAction(UID, "c", index, start, end, text, "take", 30.0, 456, 256,
                     critical_frames=crit or {}, boxes=ft_boxes or {}, narration_sec=sec)


def _narration(text: str, frame: int) -> Narration:
    return Narration(f"{UID}_1_0", UID, "", frame, frame, (frame - 1) / 30, (frame - 1) / 30, text, "pick", -1,
                     "knife", -1)


def test_a_narration_matches_its_fho_action_by_text_and_time():
    same_text_far = _action(0, "#C C picks a knife", 1, 500, 10.0)
    right = _action(1, "#c C  Picks a knife.", 1, 500, 2.0)
    other_text = _action(2, "#C C picks a spoon", 1, 500, 2.0)
    n = _narration("picks a knife", 61)  # t = 2.0 s
    assert match_action(n, [same_text_far, right, other_text]) is right
    # Without narration_timestamp_sec: inside the action window, nearest window centre.
    windows = [_action(0, "#C C picks a knife", 100, 200, None), _action(1, "#C C picks a knife", 40, 80, None)]
    assert match_action(n, windows) is windows[1]
    assert match_action(_narration("picks a knife", 300), windows) is None


def test_fho_boxes_become_detections_with_annotated_contact_states():
    hand, knife, bread = (10, 10, 30, 30), (25, 5, 60, 20), (100, 100, 150, 150)
    boxes = {
        "pre_frame": (FhoBox("right_hand", None, hand), FhoBox("object_of_change", "knife", knife)),
        "contact_frame": (FhoBox("right_hand", None, hand), FhoBox("left_hand", None, (200, 200, 220, 220)),
                          FhoBox("object_of_change", "knife", knife)),
    }
    a = _action(0, "#C C picks a knife", 1, 100, None, boxes, {"pre_frame": 40, "contact_frame": 45})
    d = action_detections(a)
    assert sorted(d) == [40, 45]
    (pre_hand,) = d[40].hands
    assert pre_hand.state == HandState.NO_CONTACT  # annotated as before contact, boxes touching or not
    right, left = d[45].hands
    assert right.state == HandState.PORTABLE_OBJECT and left.state == HandState.NO_CONTACT
    assert right.offset == pytest.approx((42.5 - 20, 12.5 - 20))
    # A held tool is held before the tool meets its object too.
    use = {"pre_frame": (FhoBox("right_hand", None, hand), FhoBox("tool", "knife", knife),
                         FhoBox("object_of_change", "bread", bread))}
    (held,) = action_detections(_action(1, "x", 1, 9, None, use, {"pre_frame": 5}))[5].hands
    assert held.state == HandState.PORTABLE_OBJECT
    src = FhoDetections([a])
    assert src.frames() == [40, 45] and len(src) == 45 and src.get(41) == FrameDetections(41)
    # Boxes are in pixels of the annotated 456x256 video; a copy at twice the size gets them doubled.
    assert FhoDetections([a], size=(912, 512)).get(45).objects[0].box == tuple(2 * v for v in knife)
    # The annotated contact: the hand in contact whose object meets it.
    frame, side = annotated_contact(d, {"contact_frame": 45}, margin_px=0.0)
    assert frame.frame == 45 and side == HandSide.RIGHT
    assert annotated_contact(d, {"contact_frame": 40}, margin_px=0.0) is None
    assert annotated_contact(d, None, margin_px=0.0) is None


def test_merge_keeps_annotations_and_adds_what_only_the_detector_saw():
    fho = FrameDetections(3, (HandDetection((0, 0, 10, 10), 1.0, HandState.NO_CONTACT, HandSide.RIGHT),),
                          (ObjectDetection((20, 20, 40, 40), 1.0),))
    det = FrameDetections(3, (HandDetection((1, 1, 11, 11), 0.9, HandState.NO_CONTACT, HandSide.RIGHT),
                              HandDetection((50, 0, 60, 10), 0.9, HandState.NO_CONTACT, HandSide.LEFT)),
                          (ObjectDetection((21, 21, 41, 41), 0.8), ObjectDetection((80, 80, 90, 90), 0.7)))
    m = merge_detections(fho, det)
    assert [h.side for h in m.hands] == [HandSide.RIGHT, HandSide.LEFT] and m.hands[0].score == 1.0
    assert [o.box for o in m.objects] == [(20, 20, 40, 40), (80, 80, 90, 90)]


def test_critical_frame_helpers():
    crit = {"pre_45": 10, "pre_30": 25, "pre_15": 40, "pre_frame": 55, "contact_frame": 60, "post_frame": 80}
    assert window_frames([50, 51], crit, num_frames=70) == [10, 25, 40, 50, 51, 55, 60]
    assert annotated_precontact(crit, 60) == [55, 40, 25, 10]
    assert annotated_precontact(crit, 41) == [40, 25, 10]
    cands = [(59, (0, 0, 1, 1)), (55, (0, 0, 2, 2)), (30, (0, 0, 3, 3)), (25, (0, 0, 4, 4))]
    # Annotated first, in annotation order; the rest only within max_back (30 is 30 frames back, 25 is 35).
    assert [f for f, _ in annotated_first(cands, [55, 40, 25, 10], 60, max_back=30)] == [55, 25, 59, 30]


def test_generic_csv_rows_frames_and_problems(tmp_path):
    path = tmp_path / "n.csv"
    path.write_text("video_id,start_sec,stop_sec,verb,noun\n"
                    "cam1,1.0,2.5,pick-up,Knife\n"
                    "cam1,3.0,4.0,cut,bread;knife\n"
                    "cam1,5.0,4.0,cut,bread\n"
                    "../x,1,2,take,cup\n"
                    "cam1,1,2\n")
    table = read_generic_narrations(path, lambda vid, pid: 50.0)
    a, b = table.rows
    assert (a.narration_id, a.start_frame, a.stop_frame, a.verb, a.noun) == ("cam1_1", 51, 126, "pick-up", "knife")
    assert b.all_nouns == ("bread", "knife") and b.source == f"{path}:3"
    assert [p.line for p in table.problems] == [4, 5, 6]
    assert time_to_frame(0.0, 30) == 1 and time_to_frame(1 / 30 * 0.49, 30) == 1
    path.write_text("video,start,stop\n")
    with pytest.raises(InputError) as e:
        read_generic_narrations(path, lambda vid, pid: 50.0)
    assert e.value.line == 1
    path.write_text("video_id,start_sec,stop_sec,verb,noun,colour\n")
    with pytest.raises(InputError, match="colour"):
        read_generic_narrations(path, lambda vid, pid: 50.0)
