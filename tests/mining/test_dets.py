"""Detections as the ``detect`` stage stores them and the contact evidence read from them
(egomine.mining.dets), on crafted boxes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from egomine.mining import dets
from egomine.types import FrameDetections, HandDetection, HandSide, HandState, ObjectDetection

TOOL = (100.0, 100.0, 140.0, 120.0)


def _hand(box, state=HandState.NO_CONTACT, side=HandSide.RIGHT, score=0.9, offset=(0.0, 0.0)) -> HandDetection:
    return HandDetection(tuple(box), score, state, side, offset)


def test_a_window_is_clipped_to_the_video_and_starts_at_frame_one():
    assert dets.window(10, 3, 2, 100) == [7, 8, 9, 10, 11, 12]
    assert dets.window(2, 5, 1, 100) == [1, 2, 3]
    assert dets.window(99, 1, 5, 100) == [98, 99, 100]
    assert dets.window(150, 5, 5, 100) == []  # a centre past the end has no frames


def test_stored_detections_read_back_as_the_same_detections():
    d = FrameDetections(7, (_hand((1.5, 2.0, 30.0, 40.0), HandState.PORTABLE_OBJECT, HandSide.LEFT, 0.8, (3.0, -4.0)),),
                        (ObjectDetection(TOOL, 0.7),))
    back = dets.from_json(7, json.loads(json.dumps(dets.to_json(d))))
    assert back == d
    assert isinstance(back.hands[0].state, HandState) and isinstance(back.hands[0].side, HandSide)
    data = {"take": {"7": dets.to_json(d), "3": dets.to_json(FrameDetections(3))}}
    win = dets.load_window(json.loads(json.dumps(data)), "take")
    assert win == {7: d, 3: FrameDetections(3)}
    assert dets.load_window(data, "use") == {}  # an item without a use window


def test_the_hand_of_a_side_is_its_best_scoring_one_and_contact_means_an_object_state():
    weak, strong = _hand((0, 0, 5, 5), score=0.6), _hand((10, 10, 15, 15), score=0.95)
    left = _hand((20, 20, 25, 25), side=HandSide.LEFT)
    d = FrameDetections(1, (weak, left, strong))
    assert dets.hand_of(d, HandSide.RIGHT) is strong
    assert dets.hand_of(d, int(HandSide.LEFT)) is left
    assert dets.hand_of(FrameDetections(1, (left,)), HandSide.RIGHT) is None
    assert dets.in_contact(_hand(TOOL, HandState.PORTABLE_OBJECT))
    assert dets.in_contact(_hand(TOOL, HandState.STATIONARY_OBJECT))
    assert not dets.in_contact(_hand(TOOL, HandState.SELF_CONTACT))
    assert not dets.in_contact(None)


def test_overlap_fraction_is_over_the_smaller_box():
    big = (0.0, 0.0, 100.0, 100.0)
    assert dets.overlap_fraction(big, (10.0, 10.0, 20.0, 20.0)) == 1.0  # the small box lies inside
    assert np.isclose(dets.overlap_fraction((0.0, 0.0, 10.0, 10.0), (5.0, 0.0, 25.0, 10.0)), 0.5)
    assert dets.overlap_fraction((0.0, 0.0, 10.0, 10.0), (20.0, 20.0, 30.0, 30.0)) == 0.0


def test_the_contact_object_is_the_offset_rule_object_never_a_merely_overlapping_neighbour():
    neighbour = ObjectDetection((60.0, 100.0, 95.0, 120.0), 0.9)  # overlaps the hand box
    tool = ObjectDetection(TOOL, 0.9)
    hand = _hand((70.0, 95.0, 99.0, 125.0), HandState.PORTABLE_OBJECT, offset=(35.0, 0.0))  # points at the tool
    # The tool's box is 1 px from the hand box: a margin of a few pixels keeps the contact.
    assert dets.contact_object(hand, [neighbour, tool], margin_px=2.0) is tool
    assert dets.contact_object(hand, [neighbour, tool], margin_px=0.0) is None  # never the neighbour
    far = _hand((0.0, 0.0, 20.0, 20.0), HandState.PORTABLE_OBJECT, offset=(100.0, 100.0))
    assert dets.contact_object(far, [tool], margin_px=4.0) is None  # the offset's object does not meet the hand
    assert dets.contact_object(_hand((70.0, 95.0, 99.0, 125.0)), [tool], 10.0) is None  # no contact state
    # The tool's detection missing: the neighbour is nearest the offset's end, which lies 24 px
    # beyond its box (35 px wide): kept without a tolerance, refused at half its longer side.
    assert dets.contact_object(hand, [neighbour], margin_px=2.0) is neighbour
    assert dets.contact_object(hand, [neighbour], margin_px=2.0, offset_tolerance=0.5) is None
    assert dets.contact_object(hand, [neighbour, tool], margin_px=2.0, offset_tolerance=0.5) is tool


def test_the_active_side_is_voted_portable_over_stationary_and_ties_go_right():
    def frame(f, *hands):
        return FrameDetections(f, hands)

    L, R = HandSide.LEFT, HandSide.RIGHT
    P, S = HandState.PORTABLE_OBJECT, HandState.STATIONARY_OBJECT
    frames = [frame(1, _hand(TOOL, P, L), _hand(TOOL, S, R)), frame(2, _hand(TOOL, S, R))]
    side, votes = dets.vote_active_side(frames, portable_weight=2.0, stationary_weight=1.0)
    assert (side, votes) == (R, {"votes_left": 2.0, "votes_right": 2.0})  # a tie: right
    side, _ = dets.vote_active_side(frames, portable_weight=3.0, stationary_weight=1.0)
    assert side == L  # one portable contact outweighs two stationary ones
    assert dets.vote_active_side([frame(1, _hand(TOOL, HandState.SELF_CONTACT, L))], 2.0, 1.0)[0] is None
    assert dets.vote_active_side([], 2.0, 1.0) == (None, {"votes_left": 0.0, "votes_right": 0.0})


def test_boxes_grow_and_scale_about_their_centre_inside_the_frame():
    assert dets.expand_box((10.0, 10.0, 20.0, 30.0), 2.0) == (8.0, 8.0, 22.0, 32.0)
    assert dets.expand_box((1.0, 2.0, 95.0, 48.0), 5.0, (100, 50)) == (0.0, 0.0, 99.0, 49.0)
    assert dets.scale_box((40.0, 20.0, 60.0, 30.0), 2.0, (200, 100)) == (30.0, 15.0, 70.0, 35.0)
    x1, y1, x2, y2 = dets.scale_box((0.0, 0.0, 20.0, 10.0), 3.0, (200, 100))
    # About the centre (10, 5): 60 x 30, so (-20, -10, 40, 20), clipped at the frame's corner.
    assert (x1, y1, x2, y2) == (0.0, 0.0, 40.0, 20.0)


def test_the_feature_mask_is_the_region_less_the_hands_grown_by_the_margin():
    mask = dets.feature_mask((50, 100), [(40.0, 10.0, 50.0, 20.0)], margin_px=2.0, region=(20.0, 5.0, 80.0, 30.0))
    assert mask[5, 20] and mask[30, 80] and not mask[4, 20] and not mask[5, 81]  # the region, both ends kept
    assert not mask[8:23, 38:53].any()  # the hand and its margin
    assert mask[15, 37] and mask[15, 53]
    everywhere = dets.feature_mask((50, 100), [], 2.0)
    assert everywhere.all()
    # A hand partly outside the frame is cut where it lies, not wrapped around.
    edge = dets.feature_mask((50, 100), [(-10.0, -10.0, 5.0, 5.0)], 0.0)
    assert not edge[:6, :6].any() and edge[49, 99] and edge[:, 6:].all()


def test_a_stored_window_drops_low_scores_and_reads_back_per_frame():
    class Source:
        def get(self, f: int) -> FrameDetections:
            return FrameDetections(f, (_hand(TOOL, score=0.4), _hand(TOOL, score=0.6, side=HandSide.LEFT)),
                                   (ObjectDetection(TOOL, 0.5), ObjectDetection((0.0, 0.0, 5.0, 5.0), 0.3)))

    got = dets.stored_window(Source(), [3, 4, 5], hand_min_score=0.5, object_min_score=0.5)
    assert list(got) == [3, 4, 5]
    stored = json.loads(json.dumps(dets.pack_window(got)))
    back = dets.load_window({"take": stored}, "take")
    assert list(back) == [3, 4, 5] and back[4].frame == 4
    assert [h.score for h in back[3].hands] == [0.6] and [o.box for o in back[4].objects] == [TOOL]
    assert back[5] == got[5]  # every field, side, state and offset included
    # The per-frame JSON of records written before detect v3 reads back the same.
    old = {str(f): dets.to_json(d) for f, d in got.items()}
    assert dets.load_window({"take": json.loads(json.dumps(old))}, "take") == back


def test_a_packed_window_keeps_empty_frames_and_rejects_cut_rows():
    empty = {7: FrameDetections(7), 8: FrameDetections(8, (_hand(TOOL),), ())}
    back = dets.load_window({"use": dets.pack_window(empty)}, "use")
    assert list(back) == [7, 8] and back[7].hands == () and back[8].hands[0].box == TOOL
    cut = dict(dets.pack_window(empty), hand_rows=dets.pack_window(empty)["hand_rows"][:8])
    with pytest.raises(ValueError, match="rows"):
        dets.load_window({"use": cut}, "use")


def test_a_packed_hand_of_an_unknown_state_is_refused():
    import base64

    w = dets.pack_window({3: FrameDetections(3, (_hand(TOOL),), ())})
    rows = np.frombuffer(base64.b64decode(w["hand_rows"]), "<f8").reshape(-1, len(dets.HAND_COLUMNS)).copy()
    rows[0, dets.HAND_COLUMNS.index("state")] = 9
    bad = dict(w, hand_rows=base64.b64encode(rows.tobytes()).decode())
    with pytest.raises(ValueError, match="state 9"):
        dets.load_window({"take": bad}, "take")
