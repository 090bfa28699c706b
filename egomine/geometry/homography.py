"""Robust homography estimation (OpenCV RANSAC / MAGSAC++, pycolmap LO-RANSAC), checks and chaining.

``H_ab`` maps pixels of frame a to frame b, in OpenCV pixel coordinates (origin at the centre of the
top-left pixel). Inliers, reprojection errors and the checks are computed here the same way for every
estimator (forward transfer error of the final H), so their numbers can be compared.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from egomine.geometry.features import Features, detect_and_describe, match_features
from egomine.timing import timed
from egomine.types import Box

ESTIMATORS = ("ransac", "magsac", "pycolmap")


@dataclass
class HomographyEstimate:
    H: np.ndarray | None  # 3x3 float64, H[2,2] == 1, or None when no model was found
    inliers: np.ndarray  # bool (M,)
    n_matches: int
    n_inliers: int
    inlier_ratio: float
    reproj_error_px: float  # median forward transfer error over inliers (inf if none)
    estimator: str


@dataclass
class HomographyLimits:
    min_inliers: int = 15
    min_inlier_ratio: float = 0.25
    max_reproj_px: float = 3.0
    max_scale_change: float = 2.0
    min_det: float = 1e-3
    max_perspective: float = 2e-3  # |h31|, |h32| of the normalised H, per pixel


def project_points(H: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Apply ``H`` to ``(N, 2)`` points; points sent to infinity come back as inf/nan."""
    p = np.asarray(pts, np.float64).reshape(-1, 2)
    q = p @ H[:, :2].T + H[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        return q[:, :2] / q[:, 2:3]


def box_corners(box: Box) -> np.ndarray:
    """Corners (4, 2) in the order top-left, top-right, bottom-right, bottom-left."""
    x1, y1, x2, y2 = (float(v) for v in box)
    return np.array([[x1, y1], [x2, y1], [x2, y2], [x1, y2]], np.float64)


def _normalise(H: np.ndarray) -> np.ndarray:
    H = np.asarray(H, np.float64)
    return H / H[2, 2] if abs(H[2, 2]) > 1e-12 else H


def compose(*Hs: np.ndarray) -> np.ndarray:
    """Chain in application order: ``compose(H_ab, H_bc) == H_ac`` (i.e. ``H_bc @ H_ab``)."""
    out = np.eye(3)
    for H in Hs:
        out = np.asarray(H, np.float64) @ out
    return _normalise(out)


def _box_grid(box: Box, grid: int) -> np.ndarray:
    xs = np.linspace(box[0], box[2], grid)
    ys = np.linspace(box[1], box[3], grid)
    return np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)


def homography_error_px(H_est: np.ndarray | None, H_true: np.ndarray, box: Box, grid: int = 10) -> float:
    """Mean distance between ``H_est`` and ``H_true`` applied to a ``grid x grid`` lattice over the box."""
    if H_est is None:
        return float("inf")
    pts = _box_grid(box, grid)
    d = np.linalg.norm(project_points(H_est, pts) - project_points(H_true, pts), axis=1)
    return float(np.mean(d)) if np.all(np.isfinite(d)) else float("inf")


def _transfer_errors(H: np.ndarray, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    e = np.linalg.norm(project_points(H, src) - dst, axis=1)
    return np.where(np.isfinite(e), e, np.inf)


def _opencv(src, dst, method, threshold_px, seed, max_iters, confidence):
    cv2.setRNGSeed(seed)
    H, _ = cv2.findHomography(src, dst, method, threshold_px, maxIters=max_iters, confidence=confidence)
    return H


def _pycolmap(src, dst, threshold_px, seed, max_iters, confidence):
    import pycolmap

    opts = pycolmap.RANSACOptions()
    opts.max_error = threshold_px
    opts.confidence = confidence
    opts.max_num_trials = max_iters
    opts.min_num_trials = min(100, max_iters)
    opts.random_seed = seed
    opts.num_threads = 1  # deterministic for a seed
    # COLMAP puts the top-left pixel's centre at (0.5, 0.5): shift in, and conjugate H back out.
    res = pycolmap.estimate_homography_matrix(src + 0.5, dst + 0.5, opts)
    if res is None:
        return None
    T = np.array([[1, 0, 0.5], [0, 1, 0.5], [0, 0, 1]])
    return np.linalg.inv(T) @ np.asarray(res["H"], np.float64) @ T


def _refine(H: np.ndarray, src: np.ndarray, dst: np.ndarray, threshold_px: float) -> np.ndarray:
    # DLT + Levenberg-Marquardt on the inlier set (OpenCV method 0), kept only if it lowers the error.
    inl = _transfer_errors(H, src, dst) <= threshold_px
    if inl.sum() < 5:
        return H
    H2, _ = cv2.findHomography(src[inl], dst[inl], 0)
    if H2 is None:
        return H
    H2 = _normalise(H2)
    e_old = _transfer_errors(H, src[inl], dst[inl])
    e_new = _transfer_errors(H2, src[inl], dst[inl])
    return H2 if np.mean(e_new) < np.mean(e_old) else H


@timed("estimation")
def estimate_homography(
    src: np.ndarray,
    dst: np.ndarray,
    estimator: str = "magsac",
    threshold_px: float = 3.0,
    seed: int = 0,
    max_iters: int = 5000,
    confidence: float = 0.999,
    refine: bool = True,
) -> HomographyEstimate:
    """Robust ``H`` with ``dst ~ H src`` from matched ``(M, 2)`` points; deterministic for a seed.

    ``refine`` (default on) re-fits H on the inliers by DLT + Levenberg-Marquardt, kept only if it
    lowers their mean error. Measured at 456x256: with random outliers (50-70%) it cuts the median grid
    error of ransac and pycolmap by 20-55% and costs MAGSAC++ up to 20%; with a competing motion (an
    independently moving region over 35% of the frame, as hands and arms are) it cuts MAGSAC++'s from
    0.28 to 0.03 px. Structured outliers are what egocentric video has, hence on for all.
    """
    src = np.ascontiguousarray(np.asarray(src, np.float64).reshape(-1, 2))
    dst = np.ascontiguousarray(np.asarray(dst, np.float64).reshape(-1, 2))
    if len(src) != len(dst):
        raise ValueError(f"src has {len(src)} points but dst has {len(dst)}")
    if estimator not in ESTIMATORS:
        raise ValueError(f"unknown estimator {estimator!r}; known: {', '.join(ESTIMATORS)}")
    m = len(src)
    H = None
    if m >= 4:
        if estimator == "pycolmap":
            H = _pycolmap(src, dst, threshold_px, seed, max_iters, confidence)
        else:
            method = cv2.RANSAC if estimator == "ransac" else cv2.USAC_MAGSAC
            H = _opencv(src, dst, method, threshold_px, seed, max_iters, confidence)
    if H is None or not np.all(np.isfinite(H)) or abs(H[2, 2]) < 1e-12:
        return HomographyEstimate(None, np.zeros(m, bool), m, 0, 0.0, float("inf"), estimator)
    H = _normalise(H)
    if refine:
        H = _refine(H, src, dst, threshold_px)
    err = _transfer_errors(H, src, dst)
    inl = err <= threshold_px
    n = int(inl.sum())
    return HomographyEstimate(
        H=H,
        inliers=inl,
        n_matches=m,
        n_inliers=n,
        inlier_ratio=n / m if m else 0.0,
        reproj_error_px=float(np.median(err[inl])) if n else float("inf"),
        estimator=estimator,
    )


def _turns(quad: np.ndarray) -> np.ndarray:
    """Sine of the turning angle at each vertex of a closed polygon (signed: + is clockwise on screen)."""
    e = np.roll(quad, -1, axis=0) - quad
    e_next = np.roll(e, -1, axis=0)
    cross = e[:, 0] * e_next[:, 1] - e[:, 1] * e_next[:, 0]
    lens = np.linalg.norm(e, axis=1) * np.linalg.norm(e_next, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(lens > 0, cross / lens, 0.0)


def _polygon_area(quad: np.ndarray) -> float:
    x, y = quad[:, 0], quad[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def check_homography(
    est: HomographyEstimate, box: Box, limits: HomographyLimits | None = None
) -> tuple[str | None, dict]:
    """``(None, numbers)`` when ``est`` is acceptable for ``box``, else ``(reason_code, numbers)``.

    Degenerate means: non-finite, near-singular (|det| < min_det), strong perspective, a box corner on
    or behind the line sent to infinity, or a projected box that is not a convex quadrilateral with the
    box's orientation. Convexity is tested on the turning direction at all four corners: a quadrilateral
    whose four turns share one sign is simple and convex (a self-intersecting "bow tie" alternates).
    """
    limits = limits or HomographyLimits()
    corners = box_corners(box)
    box_area = _polygon_area(corners)
    if not box_area > 0:
        raise ValueError(f"box {tuple(box)} has no area")
    nums: dict = {
        "n_matches": float(est.n_matches),
        "n_inliers": float(est.n_inliers),
        "inlier_ratio": float(est.inlier_ratio),
    }
    if np.isfinite(est.reproj_error_px):
        nums["reproj_error_px"] = float(est.reproj_error_px)
    if est.n_matches < max(4, limits.min_inliers):
        return "too_few_matches", nums
    if est.H is None or est.n_inliers < limits.min_inliers:
        return "too_few_inliers", nums
    if est.inlier_ratio < limits.min_inlier_ratio:
        return "low_inlier_ratio", nums
    if est.reproj_error_px > limits.max_reproj_px:
        return "high_reprojection_error", nums

    H = np.asarray(est.H, np.float64)
    if not np.all(np.isfinite(H)) or abs(H[2, 2]) < 1e-12:
        nums["finite"] = 0.0
        return "degenerate", nums
    H = _normalise(H)
    w = corners @ H[2, :2] + H[2, 2]
    proj = project_points(H, corners)
    turns = _turns(proj) * np.sign(_turns(corners)[0])  # > 0: same orientation as the box
    nums.update(
        det=float(np.linalg.det(H)),
        perspective=float(np.max(np.abs(H[2, :2]))),
        w_min=float(w.min()),
        min_turn=float(turns.min()) if np.all(np.isfinite(turns)) else -1.0,
    )
    if (
        abs(nums["det"]) < limits.min_det
        or nums["perspective"] > limits.max_perspective
        or nums["w_min"] <= 0
        or nums["min_turn"] <= 1e-3
    ):
        return "degenerate", nums
    nums["area_ratio"] = abs(_polygon_area(proj)) / box_area
    s = limits.max_scale_change
    if not (1.0 / s <= nums["area_ratio"] <= s):
        return "extreme_scale", nums
    return None, nums


def estimate_from_features(
    fa: Features, fb: Features, ratio: float, estimator: str, threshold_px: float, seed: int
) -> tuple[HomographyEstimate, np.ndarray, np.ndarray]:
    """``H_ab`` from already computed features (callers that reuse a frame's features)."""
    pairs = match_features(fa, fb, ratio=ratio, mutual=True)
    src = fa.points[pairs[:, 0]].astype(np.float64)
    dst = fb.points[pairs[:, 1]].astype(np.float64)
    return estimate_homography(src, dst, estimator=estimator, threshold_px=threshold_px, seed=seed), src, dst


def estimate_between(
    img_a: np.ndarray,
    img_b: np.ndarray,
    mask_a: np.ndarray | None = None,
    mask_b: np.ndarray | None = None,
    method: str = "sift",
    ratio: float = 0.75,
    estimator: str = "magsac",
    threshold_px: float = 3.0,
    seed: int = 0,
) -> tuple[HomographyEstimate, np.ndarray, np.ndarray]:
    """``H_ab`` from masked features of two images; also the matched points ``(M, 2)`` of a and b."""
    fa = detect_and_describe(img_a, mask_a, method=method)
    fb = detect_and_describe(img_b, mask_b, method=method)
    return estimate_from_features(fa, fb, ratio, estimator, threshold_px, seed)


def chain_homography(
    frames: list[np.ndarray],
    masks: list[np.ndarray | None] | None = None,
    method: str = "sift",
    ratio: float = 0.75,
    estimator: str = "magsac",
    threshold_px: float = 3.0,
    seed: int = 0,
) -> tuple[np.ndarray | None, list[HomographyEstimate]]:
    """``H`` from ``frames[0]`` to ``frames[-1]`` as the product of consecutive estimates (None if a link fails)."""
    if len(frames) < 2:
        raise ValueError("chain_homography needs at least two frames")
    masks = list(masks) if masks is not None else [None] * len(frames)
    if len(masks) != len(frames):
        raise ValueError(f"{len(frames)} frames but {len(masks)} masks")
    feats = [detect_and_describe(f, m, method=method) for f, m in zip(frames, masks, strict=True)]
    ests = [
        estimate_from_features(fa, fb, ratio, estimator, threshold_px, seed)[0]
        for fa, fb in zip(feats[:-1], feats[1:], strict=True)
    ]
    if any(e.H is None for e in ests):
        return None, ests
    return compose(*[e.H for e in ests]), ests
