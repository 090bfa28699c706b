"""Clean-view evidence on crafted inputs: the hand track through missed detections, the arm, and
the pixel agreement of views (egomine.mining.cleanview, egomine.mining.precontact)."""

from __future__ import annotations

import cv2
import numpy as np

from egomine.mining.cleanview import (
    HandNearness,
    ViewCandidate,
    arm_polygon,
    choose_view,
    entry_edge,
    hand_track,
    region_agreement,
    score_views,
    sharpness,
    touches,
    wrist_point,
)
from egomine.mining.precontact import candidate_frames
from egomine.types import FrameDetections, HandDetection, HandSide, HandState, ObjectDetection

SIZE = (456, 256)
TOOL = (200.0, 100.0, 260.0, 120.0)


def _frame(f: int, hand_box=None, state=HandState.NO_CONTACT, objects=(TOOL,)) -> FrameDetections:
    hands = () if hand_box is None else (HandDetection(tuple(hand_box), 0.9, state, HandSide.RIGHT, (0.0, 0.0)),)
    return FrameDetections(f, hands, tuple(ObjectDetection(tuple(b), 0.9) for b in objects))


def _approach(contact: int = 60, n: int = 60, missing=()) -> dict[int, FrameDetections]:
    """A right hand moving up from the bottom edge onto the tool, 2 px a frame, touching it at ``contact``."""
    frames = {}
    for f in range(contact - n, contact + 5):
        top = TOOL[3] - 6 + 2 * (contact - f)  # the hand's top edge reaches the tool near contact
        box = (215.0, top, 250.0, top + 40.0)
        state = HandState.PORTABLE_OBJECT if f >= contact else HandState.NO_CONTACT
        frames[f] = _frame(f, None if f in missing else box, state)
    return frames


def test_hand_track_fills_missed_detections_by_interpolation_and_holds_near_the_ends():
    frames = _approach(missing={50, 51, 52})
    track = hand_track(frames, HandSide.RIGHT, max_gap=5)
    assert {50, 51, 52} <= set(track)
    b49, b53 = frames[49].hands[0].box, frames[53].hands[0].box
    mid = tuple((a + b) / 2 for a, b in zip(b49, b53, strict=True))
    assert np.allclose(track[51], mid)
    # Beyond the gap limit nothing is invented.
    far = {f: d for f, d in _approach(missing=set(range(20, 40))).items()}
    assert 30 not in hand_track(far, HandSide.RIGHT, max_gap=5)


def test_a_frame_with_a_missed_hand_detection_next_to_contact_is_never_a_candidate():
    contact = 60
    # The detector loses the hand in the three frames before contact (blur), so their boxes are clear.
    frames = _approach(contact, missing={57, 58, 59})
    box_only = candidate_frames(frames, contact, HandSide.RIGHT, TOOL, max_back=40)
    assert {57, 58, 59} <= {f for f, _ in box_only}  # the box test alone is fooled
    track = hand_track(frames, HandSide.RIGHT, max_gap=8)
    near = HandNearness(frames, track, SIZE, clearance_px=3.0, dilate=2)
    cands = candidate_frames(frames, contact, HandSide.RIGHT, TOOL, max_back=40, near=near)
    got = {f for f, _ in cands}
    assert not got & {57, 58, 59}
    assert got, "frames with the hand far away stay candidates"
    assert max(got) < 57


def test_the_forearm_over_the_tool_rejects_a_frame_whose_hand_box_is_clear():
    # The hand is above the tool (farther from the camera); its forearm comes from the bottom edge and
    # crosses the tool, but the hand box itself is well clear of the tool box.
    hand = (215.0, 40.0, 250.0, 80.0)
    frames = {f: _frame(f, hand) for f in range(10, 30)}
    assert not any(touches(np.array([(hand[0], hand[1]), (hand[2], hand[1]), (hand[2], hand[3]),
                                     (hand[0], hand[3])], np.float32), TOOL, 3.0) for _ in [0])
    poly = arm_polygon(hand, SIZE)
    assert touches(poly, TOOL, 3.0)
    near = HandNearness(frames, hand_track(frames, HandSide.RIGHT, 5), SIZE, 3.0, dilate=1)
    assert near.near(20, TOOL)
    assert candidate_frames(frames, 30, HandSide.RIGHT, TOOL, max_back=20, near=near) == []
    # A hand beside the tool whose arm runs to the bottom edge away from it leaves the tool clean.
    side = (330.0, 150.0, 370.0, 190.0)
    frames2 = {f: _frame(f, side) for f in range(10, 30)}
    near2 = HandNearness(frames2, hand_track(frames2, HandSide.RIGHT, 5), SIZE, 3.0, dilate=1)
    assert len(candidate_frames(frames2, 30, HandSide.RIGHT, TOOL, max_back=20, near=near2)) == 20


def test_the_arm_runs_to_the_bottom_edge_even_for_a_hand_at_the_top_and_widens_to_its_side():
    # A hand reaching for the top of the frame: its arm crosses everything below it, never to the left.
    top = (150.0, 5.0, 180.0, 35.0)
    poly = arm_polygon(top, SIZE, HandSide.RIGHT)
    assert poly[:, 1].max() == SIZE[1] - 1 and poly[:, 0].min() >= 150.0
    assert touches(poly, (170.0, 120.0, 200.0, 140.0), 3.0)  # a tool under the forearm
    assert poly[:, 0].max() > 300.0  # a right forearm runs down towards the right corner
    # A hand at a side edge in the upper half has its arm come in from that side.
    side = arm_polygon((0.0, 40.0, 30.0, 80.0), SIZE, HandSide.LEFT)
    assert side[:, 0].min() == 0.0 and side[:, 1].max() <= 80.0


def test_the_arm_enters_from_the_bottom_unless_the_hand_touches_a_side_in_the_upper_half():
    w, h = SIZE
    assert entry_edge((150.0, 5.0, 180.0, 35.0), SIZE) == "bottom"  # a hand at the top, away from the sides
    assert entry_edge((0.0, 40.0, 30.0, 80.0), SIZE) == "left"
    assert entry_edge((w - 30.0, 40.0, w - 1.0, 80.0), SIZE) == "right"
    assert entry_edge((0.0, 150.0, 30.0, 190.0), SIZE) == "bottom"  # at the side, but in the lower half
    box = (100.0, 40.0, 140.0, 80.0)
    assert wrist_point(box, SIZE) == (120.0, 80.0)  # the middle of the side facing the bottom edge
    assert wrist_point((0.0, 40.0, 30.0, 80.0), SIZE) == (0.0, 60.0)
    assert wrist_point((w - 30.0, 40.0, w - 1.0, 80.0), SIZE) == (w - 1.0, 60.0)


def _table(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = rng.integers(60, 200, (SIZE[1], SIZE[0], 3), np.uint8)
    img = cv2.GaussianBlur(img, (0, 0), 2.0)
    cv2.rectangle(img, (200, 100), (260, 120), (30, 40, 160), -1)  # the tool
    return img


def test_region_agreement_sees_a_hand_over_the_tool_and_not_camera_motion():
    a = _table()
    H = np.array([[1.0, 0.01, 3.0], [-0.01, 1.0, -2.0], [0, 0, 1]])
    b = cv2.warpPerspective(a, H, SIZE, borderMode=cv2.BORDER_REFLECT)
    assert region_agreement(a, b, H, TOOL) > 0.95
    covered = b.copy()
    cv2.ellipse(covered, (235, 110), (22, 14), 0, 0, 360, (150, 170, 220), -1)  # skin over the tool
    assert region_agreement(a, covered, H, TOOL) < 0.8


def test_choose_view_takes_an_agreeing_view_and_never_an_occluded_one():
    img = _table()
    occluded = img.copy()
    cv2.ellipse(occluded, (230, 110), (25, 16), 0, 0, 360, (150, 170, 220), -1)
    blurred = cv2.blur(img, (7, 7))  # motion blur along both axes of a turning head
    images = {10: img, 20: img.copy(), 30: occluded, 40: blurred}
    cands = [ViewCandidate(f, TOOL, np.eye(3)) for f in (40, 30, 20, 10)]
    score_views(cands, images, min_separation=5)
    by = {c.frame: c for c in cands}
    assert by[30].agreement < 0.8 and by[10].agreement > 0.95
    assert sharpness(cv2.cvtColor(blurred, cv2.COLOR_BGR2GRAY), TOOL) < sharpness(
        cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), TOOL)
    chosen, why = choose_view(cands, min_agreement=0.8, sharpness_tolerance=0.5)
    assert why == "agreeing_view" and chosen.frame == 20  # the nearest sharp agreeing view, not 30 or 40
    # With earliest: the sharp agreeing view farthest from contact (frames count toward contact).
    assert choose_view(cands, min_agreement=0.8, sharpness_tolerance=0.5, earliest=True) == (by[10], "agreeing_view")
    # Views that all disagree give no view at all rather than a guess.
    lone = [ViewCandidate(30, TOOL, np.eye(3)), ViewCandidate(10, TOOL, np.eye(3))]
    score_views(lone, {30: occluded, 10: img}, min_separation=5)
    assert choose_view(lone, 0.8, 0.5) == (None, "views_disagree")
