"""The missed handle (egomine.mining.reach): a bar continuing the object toward the grasp joins the
mask; plain table there, a grasp on the mask, or a mask off the box's diagonal join nothing."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from egomine.mining.reach import bar_run, reach_handle

TABLE, HEAD, HANDLE = (120, 120, 120), (220, 220, 220), (60, 90, 140)


def _knife(handle_colour=HANDLE):
    """A diagonal knife: head from (20, 20) to (60, 45), handle on to (100, 70), 5 px wide, on a grey
    table; its box, and the object mask a segmenter found: the head only."""
    img = np.full((100, 456, 3), TABLE, np.uint8)  # EPIC's frame width: the sizes are at it
    cv2.line(img, (60, 45), (100, 70), handle_colour, 5)
    cv2.line(img, (20, 20), (60, 45), HEAD, 7)
    truth_handle = np.zeros((100, 456), np.uint8)
    cv2.line(truth_handle, (60, 45), (100, 70), 1, 5)
    head = np.zeros((100, 456), np.uint8)
    cv2.line(head, (20, 20), (60, 45), 1, 7)
    return img, head.astype(bool), truth_handle.astype(bool), (17.0, 17.0, 103.0, 73.0)


def test_the_handle_the_mask_missed_joins_it_toward_the_grasp():
    img, head, handle, box = _knife()
    grasp = np.array([[101.0, 72.0], [103.0, 70.0]])  # carried from contact, a little off the tool's end
    r = reach_handle(img, head, box, grasp, tau=10.0)
    assert r.why == "bar" and r.bar_px > 30
    added = r.mask & ~head
    assert (added & handle).sum() >= 0.8 * handle.sum()  # most of the handle is joined
    assert (added & ~cv2.dilate(handle.astype(np.uint8), np.ones((3, 3))).astype(bool)).sum() <= 0.1 * added.sum()
    assert not (added & ~_box_mask(box, head.shape)).any()  # never beyond the object's box


def test_at_four_times_the_resolution_the_same_handle_joins():
    # Sizes are at 456 px wide frames: at 1824 px the handle is 20 px wide, and a bar test at 456 px
    # sizes would sample its sides inside it and find no bar.
    img, head, handle, box = _knife()
    big = cv2.resize(img, None, fx=4, fy=4, interpolation=cv2.INTER_LINEAR)
    head4, handle4 = (cv2.resize(m.astype(np.uint8), None, fx=4, fy=4, interpolation=cv2.INTER_NEAREST) > 0
                      for m in (head, handle))
    r = reach_handle(big, head4, tuple(4 * v for v in box), np.array([[404.0, 288.0]]), tau=10.0)
    assert r.why == "bar" and r.bar_px > 120
    assert ((r.mask & ~head4) & handle4).sum() >= 0.4 * handle4.sum()  # the box's diagonal runs 1 px off the tool's


def test_plain_table_toward_the_corner_joins_nothing():
    img, head, _, box = _knife(handle_colour=TABLE)  # no handle there: the table runs on
    r = reach_handle(img, head, box, np.array([[101.0, 71.0]]), tau=10.0)
    assert r.why == "no_bar" and (r.mask == head).all()


@pytest.mark.parametrize("grasp, why", [
    (np.array([[40.0, 32.0]]), "grasp_on_mask"),  # the fingers lie on the mask already
    (np.array([[60.0, 70.0]]), "grasp_not_at_a_corner"),  # beside the tool, far from any corner
])
def test_a_grasp_the_mask_explains_joins_nothing(grasp, why):
    img, head, _, box = _knife()
    r = reach_handle(img, head, box, grasp, tau=10.0)
    assert r.why == why and (r.mask == head).all()


def test_a_mask_off_the_diagonal_joins_nothing():
    img, head, _, box = _knife()
    blob = np.zeros_like(head)
    blob[20:40, 70:100] = True  # a board in the box's other corner, not along the tool's diagonal
    r = reach_handle(img, blob, box, np.array([[101.0, 72.0]]), tau=10.0)
    assert r.why == "mask_off_the_diagonal" and (r.mask == blob).all()


def test_off_and_no_grasp_leave_the_mask():
    img, head, _, box = _knife()
    assert reach_handle(img, head, box, np.array([[101.0, 72.0]]), tau=0.0).why == "off"
    assert (reach_handle(img, head, box, np.zeros((0, 2)), tau=10.0).mask == head).all()


def test_bar_run_stops_where_the_bar_ends():
    lab = np.zeros((20, 60, 3), np.uint8)
    lab[8:13, 5:35] = 200  # a bar 5 px wide from x 5 to 34, then nothing
    run = bar_run(lab, np.array([5.0, 10.0]), np.array([55.0, 10.0]), 5.0, 10.0)
    assert 28 <= run <= 30


def _box_mask(box, shape):
    m = np.zeros(shape, bool)
    x1, y1, x2, y2 = (int(v) for v in box)
    m[y1:y2 + 1, x1:x2 + 1] = True
    return m


def test_a_few_pixels_past_the_head_are_no_handle():
    img, head, _, box = _knife(handle_colour=TABLE)
    cv2.line(img, (60, 45), (65, 48), HANDLE, 5)  # a stub of 6 px: the head's own edge, not a handle
    r = reach_handle(img, head, box, np.array([[101.0, 72.0]]), tau=10.0)
    assert r.why == "no_bar" and r.bar_px < 8 and (r.mask == head).all()
