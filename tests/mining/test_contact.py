"""Grasp points from where the hand lies on the object (egomine.mining.contact), on crafted masks."""

from __future__ import annotations

import cv2
import numpy as np

from egomine.mining.contact import (
    contact_points,
    covered_region,
    fingers_mask,
    grasp_from_cover,
    grasp_points_in,
    grip_region,
    wrappable,
)

SHAPE = (256, 456)


def _cup() -> tuple[np.ndarray, np.ndarray]:
    """A cup seen from above: a round body and a ring handle on its right; (object, handle) masks."""
    body = np.zeros(SHAPE, np.uint8)
    cv2.circle(body, (200, 120), 30, 1, -1)
    handle = np.zeros(SHAPE, np.uint8)
    cv2.ellipse(handle, (238, 120), (12, 9), 0, 0, 360, 1, 4)  # a 4 px loop
    handle[body.astype(bool)] = 0
    return (body | handle).astype(bool), handle.astype(bool)


def _hand_on_handle() -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """A right hand from the bottom edge: palm against the cup's body, fingers across the handle."""
    hand = np.zeros(SHAPE, np.uint8)
    cv2.ellipse(hand, (228, 150), (18, 14), 0, 0, 360, 1, -1)  # palm, partly over the body
    for dx in (-6, 0, 6, 12):
        cv2.line(hand, (232 + dx, 140), (236 + dx, 108), 1, 4)  # fingers reaching over the handle
    ys, xs = np.nonzero(hand)
    return hand.astype(bool), (float(xs.min()), float(ys.min()), float(xs.max()), float(ys.max()))


def test_a_cup_taken_by_its_handle_gets_its_grasp_points_on_the_handle():
    obj, handle = _cup()
    hand, box = _hand_on_handle()
    assert (covered_region(obj, hand, np.eye(3)) & ~handle).sum() > 0  # the palm covers body pixels too
    projected = np.array([[226.0, 135.0]] * 5)  # the hand contour points would sit on the palm
    pts, source, _ = grasp_from_cover(obj, hand, box, np.eye(3), projected, erode_px=2, min_frac=0.01)
    assert source == "finger_cover_thin" and len(pts) == 5
    r = np.rint(pts).astype(int)
    assert handle[r[:, 1], r[:, 0]].all(), pts
    assert len({tuple(p) for p in r}) == 5  # distinct points


def test_points_on_a_thin_handle_are_distinct_inside_and_spread_along_it():
    handle = np.zeros(SHAPE, bool)
    handle[100:104, 150:230] = True  # 4 px wide, 80 px long
    pts = grasp_points_in(handle, np.array([[190.0, 102.0]]), 5, erode_px=2)
    r = np.rint(pts).astype(int)
    assert handle[r[:, 1], r[:, 0]].all()
    assert len({tuple(p) for p in r}) == 5
    assert np.ptp(pts[:, 0]) > 40  # spread along the handle, not piled on one pixel


def test_the_fingers_are_the_half_of_the_hand_away_from_the_wrist():
    hand, box = _hand_on_handle()
    f = fingers_mask(hand, box)
    assert 0.4 < f.sum() / hand.sum() < 0.6
    ys = np.nonzero(f)[0]
    assert ys.mean() < np.nonzero(hand)[0].mean()  # the arm comes from the bottom: fingers are above


def test_a_hand_that_covers_nothing_gives_no_points_and_the_contour_path_still_works():
    obj, _ = _cup()
    far = np.zeros(SHAPE, bool)
    far[10:20, 10:20] = True
    assert grasp_from_cover(obj, far, (10, 10, 20, 20), np.eye(3), np.zeros((5, 2)), erode_px=2,
                            min_frac=0.01)[0] is None
    hand, box = _hand_on_handle()
    pts, path, _ = contact_points(hand, (220, 100, 250, 130), n_sample=20, n_keep=5, min_points=3)
    assert path == "contour" and len(pts) == 5


def test_only_the_thin_parts_of_a_mask_can_be_wrapped():
    obj, handle = _cup()
    thin = wrappable(obj, width_px=10.0)
    ys, xs = np.nonzero(handle)
    away = np.hypot(xs - 200, ys - 120) > 40  # the loop beyond its joints with the body
    assert thin[ys[away], xs[away]].all()
    body = np.zeros(SHAPE, np.uint8)
    cv2.circle(body, (200, 120), 30, 1, -1)
    assert not thin[body.astype(bool)].any()  # the body, rim included: its interior is near
    assert not (thin & ~obj).any()
    assert not wrappable(obj, width_px=3.0).any()  # the loop is 4 px wide: nothing is thinner than 3 px


def test_grasp_points_may_not_lie_in_a_handle_hole_but_may_on_a_handle_coloured_like_the_table():
    rng = np.random.default_rng(0)
    table = (110, 140, 120)
    img = np.clip(np.full((100, 160, 3), table) + rng.normal(0, 4, (100, 160, 3)), 0, 255).astype(np.uint8)
    cv2.rectangle(img, (40, 30), (90, 70), (40, 40, 60), -1)  # a dark body
    cv2.circle(img, (105, 50), 9, (200, 220, 230), 3)  # a light loop, table seen through it
    mask = np.zeros((100, 160), np.uint8)
    cv2.rectangle(mask, (40, 30), (90, 70), 1, -1)
    cv2.circle(mask, (105, 50), 11, 1, -1)  # GrabCut fills the hole
    cv2.rectangle(mask, (10, 46), (40, 54), 1, -1)  # a stick coloured like the table at the other end
    mask = mask.astype(bool)
    hole, stick = np.zeros_like(mask), np.zeros_like(mask)
    cv2.circle(hole.view(np.uint8), (105, 50), 6, 1, -1)
    stick[46:55, 10:38] = True
    grip = grip_region(img, mask, mask, clear_tau=10.0)
    assert grip[hole].mean() < 0.05  # (a noisy pixel or two of it look like the loop)
    assert grip[stick].all() and grip[30:71, 40:91].all()  # not enclosed: kept, as the body
    assert (grip_region(img, mask, mask, clear_tau=0.0) == mask).all()  # off: the given region


def test_grasp_on_object_keeps_the_points_on_the_grip_and_returns_the_see_through_object():
    from egomine.geometry.segmentation import object_coloured
    from egomine.mining.contact import grasp_on_object

    rng = np.random.default_rng(1)
    img = np.clip(np.full((100, 160, 3), (110, 140, 120)) + rng.normal(0, 4, (100, 160, 3)), 0, 255).astype(np.uint8)
    cv2.rectangle(img, (40, 45), (120, 55), (40, 40, 200), -1)  # a red handle
    mask = np.zeros((100, 160), bool)
    mask[43:58, 38:123] = True  # a little table around it, as GrabCut leaves it
    hand = np.zeros_like(mask)
    hand[40:60, 100:130] = True  # the hand over the handle's right end at contact
    projected = np.array([[105.0, 50.0], [110.0, 48.0], [115.0, 52.0]])
    g = grasp_on_object(img, mask, hand, (100.0, 40.0, 130.0, 60.0), np.eye(3), projected, clear_tau=10.0,
                        erode_px=1, min_frac=0.03, centre_px=2)
    assert (g.solid == object_coloured(img, mask)).all() and (g.grip == grip_region(img, mask, g.solid, 10.0)).all()
    assert g.source != "snapped_contour" and g.covered_px > 0 and len(g.points) == 3
    assert all(g.grip[int(round(y)), int(round(x))] for x, y in g.points)
