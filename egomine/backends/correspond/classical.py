"""Classical point correspondence between two views of a tool: local features inside the boxes,
a robust affine or homography from the source box to the destination box, the point mapped by it.

The homography is used only when it has clearly more support than an affine needs (at least
``max(15, 2 * min_inliers)`` inliers), passes :func:`check_homography` and keeps the projected box's
area within 3x of the destination box; otherwise a RANSAC affine (6 dof, better conditioned for few
inliers) if it has ``min_inliers`` inliers and no flip; otherwise the point's normalised position in
the box (``method == "normalised_position"``, score 0.1).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from egomine.backends.base import BOX_POSITION, CorrespondResult
from egomine.backends.registry import register
from egomine.geometry.features import default_method, detect_and_describe, match_features
from egomine.geometry.homography import (
    HomographyLimits,
    box_corners,
    check_homography,
    estimate_homography,
    project_points,
)
from egomine.geometry.masks import box_mask, dilate
from egomine.types import Box, Point, box_area

_FALLBACK_SCORE = 0.1


def _check_box(box: Box, shape: tuple[int, ...], name: str) -> Box:
    b = tuple(float(v) for v in box)
    if len(b) != 4 or not b[2] > b[0] or not b[3] > b[1]:
        raise ValueError(f"{name} {box} is not a box x1 < x2, y1 < y2")
    h, w = shape[:2]
    if b[2] < 0 or b[3] < 0 or b[0] > w - 1 or b[1] > h - 1:
        raise ValueError(f"{name} {box} lies outside the {w}x{h} image")
    return b  # type: ignore[return-value]


def normalised_position(src_box: Box, src_point: Point, dst_box: Box) -> tuple[Point, bool]:
    """The point at the same relative position in ``dst_box``; when one box is clearly landscape and
    the other portrait (aspect > 1.5 both), the tool has likely turned by ~90 degrees, so the relative
    coordinates are transposed to keep the position along the long axis. Returns (point, transposed)."""
    sw, sh = src_box[2] - src_box[0], src_box[3] - src_box[1]
    dw, dh = dst_box[2] - dst_box[0], dst_box[3] - dst_box[1]
    u, v = (src_point[0] - src_box[0]) / sw, (src_point[1] - src_box[1]) / sh
    transposed = (sw > 1.5 * sh and dh > 1.5 * dw) or (sh > 1.5 * sw and dw > 1.5 * dh)
    if transposed:
        u, v = v, u
    u, v = min(max(u, 0.0), 1.0), min(max(v, 0.0), 1.0)
    return (dst_box[0] + u * dw, dst_box[1] + v * dh), transposed


class ClassicalCorresponder:
    capability = "correspond"

    def __init__(self, ratio: float = 0.75, min_inliers: int = 8, threshold_px: float = 3.0, seed: int = 0):
        self.ratio = float(ratio)
        self.min_inliers = int(min_inliers)
        self.threshold_px = float(threshold_px)
        self.seed = int(seed)
        self.method = default_method()

    def _features(self, image: np.ndarray, box: Box):
        pad = max(8, round(0.1 * max(box[2] - box[0], box[3] - box[1])))
        return detect_and_describe(image, dilate(box_mask(image.shape, box), pad), method=self.method)

    def _affine(self, src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray | None, int]:
        cv2.setRNGSeed(self.seed)
        A, inl = cv2.estimateAffine2D(
            src,
            dst,
            method=cv2.RANSAC,
            ransacReprojThreshold=self.threshold_px,
            maxIters=2000,
            confidence=0.999,
        )
        if A is None or np.linalg.det(A[:, :2]) <= 1e-6:
            return None, 0  # nothing found, or a mirror / collapse
        return np.vstack([A, [0, 0, 1]]), int(inl.sum())

    def correspondence(self, src_image: np.ndarray, src_box: Box, dst_image: np.ndarray, dst_box: Box) -> FittedCorrespondence:
        """The model (homography, else affine) fitted to the feature matches between the boxes; without
        one, ``evidence`` is False and every point maps to its box position."""
        src_box = _check_box(src_box, src_image.shape, "src_box")
        dst_box = _check_box(dst_box, dst_image.shape, "dst_box")
        fa, fb = self._features(src_image, src_box), self._features(dst_image, dst_box)
        pairs = match_features(fa, fb, ratio=self.ratio, mutual=True)
        src = fa.points[pairs[:, 0]].astype(np.float64)
        dst = fb.points[pairs[:, 1]].astype(np.float64)
        extra: dict[str, Any] = {"n_matches": len(pairs), "feature_method": self.method}
        model, method, n_inl = None, "", 0
        if len(pairs) >= self.min_inliers:
            est = estimate_homography(src, dst, "magsac", self.threshold_px, seed=self.seed)
            need = max(15, 2 * self.min_inliers)
            reason, _ = check_homography(
                est, src_box, HomographyLimits(min_inliers=need, max_scale_change=1e9)
            )
            if reason is None:
                proj_area = abs(
                    cv2.contourArea(project_points(est.H, box_corners(src_box)).astype(np.float32))
                )
                if 1 / 3 <= proj_area / box_area(dst_box) <= 3:
                    model, method, n_inl = est.H, "homography", est.n_inliers
            if model is None:
                A, n_a = self._affine(src, dst)
                if A is not None and n_a >= self.min_inliers:
                    model, method, n_inl = A, "affine", n_a
        score = _FALLBACK_SCORE if model is None else (n_inl / len(pairs)) * min(1.0, n_inl / (3.0 * self.min_inliers))
        return FittedCorrespondence(src_box, dst_box, model, method, n_inl, score, extra)

    def match_point(
        self, src_image: np.ndarray, src_box: Box, src_point: Point, dst_image: np.ndarray, dst_box: Box
    ) -> CorrespondResult:
        return self.correspondence(src_image, src_box, dst_image, dst_box).map(src_point)


@dataclass
class FittedCorrespondence:
    """A classical correspondence: the fitted model (None: no image evidence) and its support."""

    src_box: Box
    dst_box: Box
    model: np.ndarray | None
    method: str  # "homography", "affine", or "" without a model
    n_inliers: int
    score: float  # inlier support; without a model the box position's score
    extra: dict[str, Any]

    @property
    def evidence(self) -> bool:
        return self.model is not None

    def map(self, src_point: Point) -> CorrespondResult:
        extra = dict(self.extra)
        mapped = None if self.model is None else project_points(self.model, np.array([src_point], np.float64))[0]
        if mapped is None or not np.all(np.isfinite(mapped)):
            point, transposed = normalised_position(self.src_box, src_point, self.dst_box)
            extra["transposed"] = transposed
            return CorrespondResult(point=point, score=_FALLBACK_SCORE, method=BOX_POSITION, extra=extra)
        x, y = float(mapped[0]), float(mapped[1])
        b = self.dst_box
        snapped = (min(max(x, b[0]), b[2]), min(max(y, b[1]), b[3]))
        extra.update(n_inliers=self.n_inliers, model=self.model.tolist(), snapped=bool(snapped != (x, y)))
        return CorrespondResult(point=(float(snapped[0]), float(snapped[1])), score=float(self.score),
                                method=self.method, extra=extra)


@register(
    "correspond", "classical", description="SIFT/SURF matches in the boxes, robust homography or affine"
)
def make_classical_corresponder(weights: str | None, **config: Any) -> ClassicalCorresponder:
    return ClassicalCorresponder(**config)
