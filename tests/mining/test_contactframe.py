"""The contact frame of a take on crafted detections: flicker passed over, annotated frames taken as
they are, and the overlap box (egomine.mining.contactframe)."""

from __future__ import annotations

from egomine.mining.contactframe import first_contact, overlap_box
from egomine.types import FrameDetections, HandDetection, HandSide, HandState, ObjectDetection

TOOL = (100.0, 100.0, 140.0, 120.0)
HAND = (80.0, 95.0, 101.0, 125.0)  # overlaps the tool by 1 px; the offset points at the tool
P, N = HandState.PORTABLE_OBJECT, HandState.NO_CONTACT


def _frame(f: int, state, side=HandSide.RIGHT, objects=(TOOL,)) -> FrameDetections:
    hand = HandDetection(HAND, 0.9, state, side, (29.5, 0.0))
    return FrameDetections(f, (hand,), tuple(ObjectDetection(b, 0.9) for b in objects))


def _search(states: str) -> list[FrameDetections]:
    """One frame per letter from frame 10: P in contact, N not, - no hand detected."""
    return [FrameDetections(10 + i) if s == "-" else _frame(10 + i, P if s == "P" else N)
            for i, s in enumerate(states)]


def test_the_first_contact_that_the_next_frames_keep_is_the_contact_frame():
    found, flickers = first_contact(_search("NNPPPP"), HandSide.RIGHT, persist=3, margin_px=2.0)
    assert found.frame.frame == 12 and flickers == 0
    assert found.hand.state == P and found.object.box == TOOL
    # One frame of contact state among no-contact frames is flicker; frames without the hand do not vote.
    found, flickers = first_contact(_search("PNNNP-P"), HandSide.RIGHT, persist=3, margin_px=2.0)
    assert found.frame.frame == 14 and flickers == 1
    # The last frame searched has nothing after it to disagree.
    assert first_contact(_search("NNNP"), HandSide.RIGHT, persist=3, margin_px=2.0)[0].frame.frame == 13


def test_an_annotated_contact_frame_is_not_checked_for_flicker():
    search = _search("PNNN")
    assert first_contact(search, HandSide.RIGHT, persist=3, margin_px=2.0)[0] is None
    found, flickers = first_contact(search, HandSide.RIGHT, persist=3, margin_px=2.0, check_flicker=False)
    assert found.frame.frame == 10 and flickers == 0


def test_no_contact_frame_without_the_active_hand_meeting_its_object():
    assert first_contact(_search("PPPP"), HandSide.LEFT, persist=3, margin_px=2.0) == (None, 0)
    far = [_frame(f, P, objects=((300.0, 100.0, 340.0, 120.0),)) for f in range(10, 14)]
    assert first_contact(far, HandSide.RIGHT, persist=3, margin_px=2.0) == (None, 0)


def test_the_overlap_box_grows_the_hand_before_and_the_result_after_inside_the_frame():
    # A hand that only touches the tool's edge still overlaps it through the margin.
    assert overlap_box((80.0, 95.0, 100.0, 125.0), TOOL, 4.0, (456, 256)) == (96.0, 96.0, 108.0, 124.0)
    assert overlap_box((0.0, 0.0, 20.0, 20.0), (0.0, 0.0, 10.0, 10.0), 4.0, (456, 256)) == (0.0, 0.0, 14.0, 14.0)


def test_a_frame_whose_tool_detection_is_missing_is_not_the_contact_with_the_object_beside_it():
    # Frame 10: the hand takes the tool, but only the sponge beside it is detected; the offset rule's
    # nearest centre is then the sponge, which the hand box also meets. Frame 11 detects the tool.
    sponge = (60.0, 118.0, 92.0, 140.0)
    search = [_frame(10, P, objects=(sponge,)), _frame(11, P, objects=(sponge, TOOL)), _frame(12, P)]
    old, _ = first_contact(search, HandSide.RIGHT, persist=2, margin_px=2.0, check_flicker=False)
    assert old.frame.frame == 10 and old.object.box == sponge  # the offset rule alone mines the sponge
    # The offset's end lies far outside the sponge's box ...
    found, _ = first_contact(search, HandSide.RIGHT, persist=2, margin_px=2.0, check_flicker=False,
                             offset_tolerance=0.5)
    assert found.frame.frame == 11 and found.object.box == TOOL
    # ... and the following frames' offsets point at the tool, not at the sponge.
    found, flickers = first_contact(search, HandSide.RIGHT, persist=2, margin_px=2.0)
    assert found.frame.frame == 11 and found.object.box == TOOL and flickers == 1


def test_an_object_the_following_frames_do_not_keep_pointing_at_is_passed_over_even_near_the_offset():
    # A big board whose box holds the offset's end: no tolerance refuses it, the following frames do.
    board = (60.0, 90.0, 125.0, 150.0)
    search = [_frame(10, P, objects=(board,)), _frame(11, P, objects=(board, TOOL)), _frame(12, P, objects=(board, TOOL))]
    found, flickers = first_contact(search, HandSide.RIGHT, persist=2, margin_px=2.0, offset_tolerance=0.5)
    assert found.frame.frame == 11 and found.object.box == TOOL and flickers == 1
    kept = [_frame(10, P), _frame(11, P), _frame(12, P, objects=())]  # the tool kept; a frame without objects
    assert first_contact(kept, HandSide.RIGHT, persist=2, margin_px=2.0)[0].frame.frame == 10
