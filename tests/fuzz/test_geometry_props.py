"""Property tests of the geometry users rely on: homography round trips, points sampled inside
masks, and box / normalised-coordinate conversions."""

from __future__ import annotations

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from egomine.geometry.homography import (
    box_corners,
    check_homography,
    compose,
    estimate_homography,
    homography_error_px,
    project_points,
)
from egomine.geometry.sampling import farthest_mask_point, negative_points_rule, snap_into_mask
from egomine.io.hoa import decode_frame, encode_frame
from egomine.types import (
    FrameDetections,
    HandDetection,
    HandSide,
    HandState,
    ObjectDetection,
    box_area,
    box_centre,
    box_intersection,
    box_iou,
)

W, H = 456, 256
BOX = (120.0, 70.0, 330.0, 190.0)
coord = st.floats(-500, 2500, allow_nan=False, allow_infinity=False)


@st.composite
def boxes(draw, lo=-200.0, hi=2000.0):
    x1, y1 = draw(st.floats(lo, hi)), draw(st.floats(lo, hi))
    return (x1, y1, x1 + draw(st.floats(0.5, 800)), y1 + draw(st.floats(0.5, 800)))


@st.composite
def camera_motions(draw):
    """A homography a hand-held camera produces between nearby frames: small rotation, scale,
    shear, translation and perspective, about the image centre."""
    a, s = draw(st.floats(-0.3, 0.3)), draw(st.floats(0.7, 1.4))
    sh, tx, ty = draw(st.floats(-0.15, 0.15)), draw(st.floats(-60, 60)), draw(st.floats(-40, 40))
    px, py = draw(st.floats(-4e-4, 4e-4)), draw(st.floats(-4e-4, 4e-4))
    c, sn = np.cos(a), np.sin(a)
    A = np.array([[s * c, -s * sn + sh, 0], [s * sn, s * c, 0], [0, 0, 1]])
    T = np.array([[1, 0, W / 2 + tx], [0, 1, H / 2 + ty], [0, 0, 1]]) @ A @ np.array(
        [[1, 0, -W / 2], [0, 1, -H / 2], [0, 0, 1]])
    return np.array([[1, 0, 0], [0, 1, 0], [px, py, 1]]) @ T


@settings(max_examples=40, deadline=None)
@given(camera_motions(), st.integers(0, 2**31 - 1))
def test_exact_correspondences_recover_the_homography(Htrue, seed):
    rng = np.random.default_rng(seed)
    src = np.column_stack([rng.uniform(BOX[0], BOX[2], 60), rng.uniform(BOX[1], BOX[3], 60)])
    dst = project_points(Htrue, src)
    est = estimate_homography(src, dst, estimator="ransac", threshold_px=1.0, seed=seed)
    assert est.H is not None
    assert homography_error_px(est.H, Htrue, BOX) < 0.05
    # ...and mapping back with the inverse lands on the starting pixels.
    back = project_points(np.linalg.inv(est.H), project_points(est.H, src))
    assert np.abs(back - src).max() < 1e-6


@settings(max_examples=60, deadline=None)
@given(camera_motions(), camera_motions())
def test_compose_is_application_order_and_inverse_cancels(Hab, Hbc):
    pts = box_corners(BOX)
    np.testing.assert_allclose(project_points(compose(Hab, Hbc), pts),
                               project_points(Hbc, project_points(Hab, pts)), atol=1e-6)
    np.testing.assert_allclose(project_points(compose(Hab, np.linalg.inv(Hab)), pts), pts, atol=1e-6)


@settings(max_examples=60, deadline=None)
@given(camera_motions())
def test_a_mirrored_box_is_rejected_and_a_camera_motion_is_not_degenerate(Hm):
    ok = estimate_homography(box_corners(BOX), project_points(Hm, box_corners(BOX)), estimator="ransac")
    reason, numbers = check_homography(ok, BOX)
    assert reason is None or reason not in ("degenerate", "not_convex"), (reason, numbers)
    flip = np.diag([-1.0, 1.0, 1.0]) @ Hm  # mirror image: the box's orientation reverses
    bad = estimate_homography(box_corners(BOX), project_points(flip, box_corners(BOX)), estimator="ransac")
    assert check_homography(bad, BOX)[0] is not None


@st.composite
def masks(draw):
    h, w = draw(st.integers(5, 60)), draw(st.integers(5, 60))
    m = np.zeros((h, w), bool)
    for _ in range(draw(st.integers(1, 4))):
        y, x = draw(st.integers(0, h - 1)), draw(st.integers(0, w - 1))
        m[y:y + draw(st.integers(1, h)), x:x + draw(st.integers(1, w))] = True
    return m


def _inside(mask: np.ndarray, pts: np.ndarray) -> bool:
    r = np.rint(pts).astype(int)
    h, w = mask.shape
    return bool(((r[:, 0] >= 0) & (r[:, 0] < w) & (r[:, 1] >= 0) & (r[:, 1] < h)).all()
                and mask[r[:, 1], r[:, 0]].all())


@settings(max_examples=80, deadline=None)
@given(masks(), st.lists(st.tuples(coord, coord), min_size=1, max_size=6), st.integers(0, 4))
def test_sampled_points_lie_inside_the_mask(mask, pts, erode_px):
    pts = np.array(pts)
    snapped, moved = snap_into_mask(pts, mask, erode_px)
    assert _inside(mask, snapped)
    assert np.array_equal(snapped[~moved], pts[~moved])  # points already inside stay put
    far = np.array([farthest_mask_point(mask, pts)])
    assert _inside(mask, far)
    inside_pts = snapped
    neg = negative_points_rule(mask, inside_pts)
    assert neg.shape == (2, 2) and _inside(mask, neg)


@settings(max_examples=200, deadline=None)
@given(boxes(), boxes())
def test_box_iou_and_intersection(a, b):
    iou = box_iou(a, b)
    assert 0.0 <= iou <= 1.0 + 1e-12 and abs(iou - box_iou(b, a)) < 1e-12
    assert abs(box_iou(a, a) - 1.0) < 1e-9
    inter = box_intersection(a, b)
    if inter is None:
        assert iou == 0.0
    else:
        assert box_area(inter) <= min(box_area(a), box_area(b)) + 1e-6
        for box in (a, b):
            assert box[0] <= inter[0] <= inter[2] <= box[2] and box[1] <= inter[1] <= inter[3] <= box[3]
    cx, cy = box_centre(a)
    assert a[0] <= cx <= a[2] and a[1] <= cy <= a[3]


@settings(max_examples=100, deadline=None)
@given(st.integers(16, 4000), st.integers(16, 3000), st.data())
def test_normalised_detections_round_trip_to_pixels(width, height, data):
    def box() -> tuple:
        x1, y1 = data.draw(st.floats(0, width - 2)), data.draw(st.floats(0, height - 2))
        return (x1, y1, data.draw(st.floats(x1 + 1, width)), data.draw(st.floats(y1 + 1, height)))

    hand = HandDetection(box(), 0.9, HandState.PORTABLE_OBJECT, HandSide.RIGHT,
                         (data.draw(st.floats(-width, width)), data.draw(st.floats(-height, height))))
    obj = ObjectDetection(box(), 0.8)
    got = decode_frame(encode_frame("P01_101", 7, FrameDetections(7, (hand,), (obj,)), width, height),
                       width, height)
    assume(got.hands and got.objects)
    tol = 1e-6 * max(width, height) + 1e-4  # the message stores float32 fractions of the frame
    np.testing.assert_allclose(got.hands[0].box, hand.box, atol=tol)
    np.testing.assert_allclose(got.hands[0].offset, hand.offset, atol=tol)
    np.testing.assert_allclose(got.objects[0].box, obj.box, atol=tol)
    assert got.frame == 7 and got.hands[0].state == hand.state and got.hands[0].side == hand.side
