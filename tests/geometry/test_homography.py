import json

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from egomine.geometry.homography import (
    HomographyEstimate,
    HomographyLimits,
    box_corners,
    chain_homography,
    check_homography,
    compose,
    estimate_between,
    estimate_homography,
    homography_error_px,
    project_points,
)
from tests.geometry.synthetic import random_homography, texture, warp

BOX = (150.0, 70.0, 300.0, 190.0)


@pytest.fixture(scope="module")
def pairs():
    out = []
    for seed in range(3):
        rng = np.random.default_rng(seed)
        a = texture(seed=seed)
        H = random_homography(256, 456, rng)
        b = np.clip(warp(a, H).astype(np.float32) + rng.normal(0, 3, a.shape), 0, 255).astype(np.uint8)
        out.append((a, b, H))
    return out


@pytest.mark.parametrize("estimator", ["ransac", "magsac", "pycolmap"])
def test_warped_pair_round_trip(pairs, estimator):
    for a, b, H in pairs:
        est, src, dst = estimate_between(a, b, estimator=estimator)
        assert est.H is not None and len(src) == len(dst) == est.n_matches
        assert homography_error_px(est.H, H, BOX) < 1.0
        assert check_homography(est, BOX, HomographyLimits())[0] is None


@pytest.mark.parametrize("estimator", ["ransac", "magsac", "pycolmap"])
def test_outliers_and_determinism(estimator):
    rng = np.random.default_rng(7)
    H = random_homography(256, 456, rng)
    src = rng.uniform([0, 0], [456, 256], (150, 2))
    dst = project_points(H, src) + rng.normal(0, 0.5, (150, 2))
    out_src, out_dst = rng.uniform([0, 0], [456, 256], (2, 150, 2))
    src, dst = np.r_[src, out_src], np.r_[dst, out_dst]
    e1 = estimate_homography(src, dst, estimator, seed=3)
    e2 = estimate_homography(src, dst, estimator, seed=3)
    assert np.array_equal(e1.H, e2.H) and np.array_equal(e1.inliers, e2.inliers)
    assert homography_error_px(e1.H, H, BOX) < 1.0
    assert 0.4 < e1.inlier_ratio < 0.6 and e1.inliers[:150].mean() > 0.95


def test_pycolmap_pixel_centre_conversion():
    # A scale about a point is not translation-invariant: a missing +0.5 conversion would show.
    H = np.array([[1.3, 0.1, -20.0], [-0.05, 1.2, 15.0], [0.0, 0.0, 1.0]])
    src = np.random.default_rng(0).uniform(0, 400, (60, 2))
    est = estimate_homography(src, project_points(H, src), "pycolmap", threshold_px=1.0)
    assert np.allclose(est.H, H, atol=1e-6)


def test_too_few_points_and_bad_input():
    est = estimate_homography(np.zeros((3, 2)), np.zeros((3, 2)))
    assert est.H is None and est.n_inliers == 0 and est.n_matches == 3
    assert check_homography(est, BOX, HomographyLimits())[0] == "too_few_matches"
    with pytest.raises(ValueError, match="points"):
        estimate_homography(np.zeros((5, 2)), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="estimator"):
        estimate_homography(np.zeros((5, 2)), np.zeros((5, 2)), estimator="lmeds")


def _est(H, n=100, n_inl=90, err=0.5):
    return HomographyEstimate(H, np.arange(n) < n_inl, n, n_inl, n_inl / n, err, "magsac")


def _reason(H, **kw):
    reason, nums = check_homography(_est(H, **kw), BOX, HomographyLimits())
    json.dumps(nums, allow_nan=False)  # the numbers go into skipped records
    return reason, nums


def test_check_homography_reasons():
    good = np.array([[1.05, 0.02, 4.0], [-0.01, 0.97, -3.0], [1e-5, -2e-5, 1.0]])
    assert _reason(good)[0] is None
    assert _reason(np.diag([1.0, 1.0, 0.0]))[0] == "degenerate"  # every point sent to infinity
    assert _reason(np.array([[1.0, 2.0, 0], [0.5, 1.0, 0], [0, 0, 1.0]]))[0] == "degenerate"  # rank 2
    mirror = np.array([[-1.0, 0, 456], [0, 1.0, 0], [0, 0, 1.0]])
    reason, nums = _reason(mirror)
    assert reason == "degenerate" and nums["min_turn"] < 0
    # The line sent to infinity crosses the box: two corners land "behind" the camera.
    across = np.array([[1.0, 0, 0], [0, 1.0, 0], [-1.0 / 200, 0, 1.0]])
    assert _reason(across)[0] == "degenerate"
    reason, nums = _reason(np.diag([2.0, 2.0, 1.0]))
    assert reason == "extreme_scale" and nums["area_ratio"] == pytest.approx(4.0)
    assert _reason(good, n=10, n_inl=10)[0] == "too_few_matches"
    assert _reason(good, n_inl=10)[0] == "too_few_inliers"
    assert _reason(good, n=400, n_inl=40)[0] == "low_inlier_ratio"
    assert _reason(good, err=5.0)[0] == "high_reprojection_error"
    assert _reason(None)[0] == "too_few_inliers"


@st.composite
def homographies(draw):
    a = draw(st.floats(-0.3, 0.3))
    s = draw(st.floats(0.6, 1.6))
    sh = draw(st.floats(-0.2, 0.2))
    t = draw(st.tuples(st.floats(-50, 50), st.floats(-50, 50)))
    p = draw(st.tuples(st.floats(-5e-4, 5e-4), st.floats(-5e-4, 5e-4)))
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]) @ np.array([[s, sh], [0, 1.0 / s]])
    return np.array([[*R[0], t[0]], [*R[1], t[1]], [p[0], p[1], 1.0]])


@settings(max_examples=50, deadline=None)
@given(homographies(), homographies())
def test_project_inverse_and_compose(H, G):
    pts = np.random.default_rng(0).uniform(0, 456, (20, 2))
    back = project_points(np.linalg.inv(H), project_points(H, pts))
    assert np.allclose(back, pts, atol=1e-6)
    assert np.allclose(
        project_points(compose(H, G), pts), project_points(G, project_points(H, pts)), atol=1e-6
    )


def test_box_corners_and_error_metric():
    c = box_corners((1, 2, 5, 7))
    assert c.tolist() == [[1, 2], [5, 2], [5, 7], [1, 7]]
    T = np.array([[1, 0, 3.0], [0, 1, 4.0], [0, 0, 1]])
    assert homography_error_px(T, np.eye(3), BOX) == pytest.approx(5.0)
    assert homography_error_px(None, np.eye(3), BOX) == float("inf")


def test_masked_features_and_chain(pairs):
    a, _, _ = pairs[0]
    rng = np.random.default_rng(1)
    H01, H12 = random_homography(256, 456, rng, 0.03), random_homography(256, 456, rng, 0.03)
    b = warp(a, H01)
    c = warp(b, H12)
    mask = np.zeros(a.shape[:2], bool)
    mask[:, :228] = True
    est, src, _ = estimate_between(a, b, mask_a=mask)
    assert est.H is not None and (src[:, 0] < 229).all()
    H, ests = chain_homography([a, b, c], [None, None, None])
    assert len(ests) == 2 and homography_error_px(H, H12 @ H01, BOX) < 1.0
    flat = np.zeros_like(a)
    H, ests = chain_homography([a, flat, c])
    assert H is None and ests[0].H is None
    with pytest.raises(ValueError):
        chain_homography([a])


def test_cv2_estimators_are_seeded():
    # Re-seeding inside makes results independent of whatever used OpenCV's RNG before.
    rng = np.random.default_rng(2)
    src = rng.uniform(0, 300, (40, 2))
    dst = src + rng.normal(0, 1.0, src.shape) + [5, 5]
    dst[:15] = rng.uniform(0, 300, (15, 2))
    e1 = estimate_homography(src, dst, "ransac", seed=1)
    cv2.randu(np.zeros((10, 10), np.uint8), 0, 255)
    e2 = estimate_homography(src, dst, "ransac", seed=1)
    assert np.array_equal(e1.H, e2.H)


@pytest.mark.parametrize("estimator", ["ransac", "magsac", "pycolmap"])
def test_competing_motion(estimator):
    # An independently moving textured region (an arm) over the right third: structured outliers.
    errs = []
    for seed in range(3):
        rng = np.random.default_rng(seed)
        a, other = texture(seed=seed), texture(seed=1000 + seed)
        H = random_homography(256, 456, rng)
        b = warp(a, H)
        a[:, 296:], b[:, 296:] = other[:, 296:], np.roll(other, 7, axis=0)[:, 296:]
        est, _, _ = estimate_between(a, b, estimator=estimator)
        errs.append(homography_error_px(est.H, H, BOX))
    assert np.median(errs) < 0.5
