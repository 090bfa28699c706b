"""The pieces of the QA layout: per-frame series, plot grouping, the zoomed decision region."""

from __future__ import annotations

import math

from egomine.mining import dets
from egomine.qa.draw import focus_region
from egomine.qa.layout import MAX_PLOTS, md_table, plot_groups
from egomine.qa.series import box_gap_px, frame_records, hand_clearance
from egomine.types import FrameDetections, HandDetection, HandSide, HandState, ObjectDetection


def test_box_gap_is_zero_on_contact_and_euclidean_apart():
    assert box_gap_px((0, 0, 10, 10), (5, 5, 20, 20)) == 0.0
    assert box_gap_px((0, 0, 10, 10), (13, 14, 20, 20)) == 5.0


def _frame(f: int, hand_x: float) -> dict:
    hand = HandDetection(box=(hand_x, 50, hand_x + 20, 70), score=0.9, side=HandSide.RIGHT, state=HandState(0))
    d = FrameDetections(frame=f, hands=(hand,), objects=(ObjectDetection(box=(100, 50, 140, 70), score=0.8),
                                                         ObjectDetection(box=(300, 10, 320, 30), score=0.9)))
    return dets.to_json(d)


def test_hand_clearance_follows_the_hand_to_the_contact_object():
    detect = {"take": {str(f): _frame(f, 40 + 10 * f) for f in range(5)}}
    s = hand_clearance(detect, (100, 50, 140, 70))
    # The hand's right edge is at 60 + 10 f; the object the hand takes starts at x = 100 (not the other one).
    assert s["clearance_px/right"] == {0: 40.0, 1: 30.0, 2: 20.0, 3: 10.0, 4: 0.0}
    assert s["hand_cover"][4] == 0.0 and set(s["hand_cover"]) == set(range(5))
    assert hand_clearance(detect, (400, 200, 420, 220)) == {}  # no detection is that object


def test_frame_records_reads_any_per_frame_numbers():
    data = {"candidates": [{"frame": 10, "n_inliers": 50, "ok": True, "partner": 12, "rejected": None,
                            "score": float("nan")},
                           {"frame": 12, "n_inliers": 60, "clean_view": 0.5}],
            "neighbours": {"8": "ok", "9": {"iou": 0.7}}, "per_frame": {"3": 1.5, "4": 2.5},
            "H": [[1, 0, 0]], "points": [[1.0, 2.0]], "precontact_frame": 12}
    assert frame_records(data) == {"candidates/n_inliers": {10: 50.0, 12: 60.0}, "candidates/clean_view": {12: 0.5},
                                   "neighbours/iou": {9: 0.7}, "per_frame": {3: 1.5, 4: 2.5}}


def test_plot_groups_share_sides_and_unit_scores_and_cap_the_count():
    series = {"clearance_px/left": False, "clearance_px/right": False, "precontact/candidates/n_inliers": False,
              "precontact/candidates/agreement": True, "precontact/candidates/box_match_iou": True,
              "precontact/candidates/sharpness": False}
    groups = dict(plot_groups(series))
    assert groups["clearance px"] == ["clearance_px/left", "clearance_px/right"]
    assert groups["scores (0 to 1)"] == ["precontact/candidates/agreement", "precontact/candidates/box_match_iou"]
    assert list(groups)[:2] == ["clearance px", "n inliers"]  # the known ones first
    many = {f"stage/x{i}": False for i in range(12)}
    out = plot_groups(many)
    assert len(out) == MAX_PLOTS and sum(len(n) for _, n in out) == 12


def test_focus_region_keeps_the_boxes_inside_a_pane_shaped_window():
    x0, y0, x1, y1 = focus_region([(200, 100, 240, 180), (230, 170, 260, 200)], (256, 456), aspect=0.85)
    assert x0 <= 200 and y0 <= 100 and x1 >= 260 and y1 >= 200
    assert math.isclose((x1 - x0) / (y1 - y0), 0.85, abs_tol=0.02)
    # At the frame's edge the window shifts inside the frame; larger than the frame, it is the frame.
    assert focus_region([(0, 0, 20, 20)], (256, 456))[:2] == (0, 0)
    x0, y0, x1, y1 = focus_region([(0, 0, 456, 256)], (256, 456))
    assert (y0, y1) == (0, 256) and x1 - x0 <= 456


def test_md_table_escapes_cells():
    assert md_table(["a", "b"], [["x|y", 1]]) == "| a | b |\n|---|---|\n| x\\|y | 1 |"
