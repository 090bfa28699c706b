"""Point sampling on point sets and masks (contact points, functional-point fallbacks, negatives).

Everything is deterministic: ties go to the lowest index (or the first pixel in raster order).
"""

from __future__ import annotations

import cv2
import numpy as np

from egomine.geometry.masks import as_mask, erode_or_keep
from egomine.types import Point


def _points(points: np.ndarray, name: str = "points") -> np.ndarray:
    p = np.asarray(points, np.float64)
    if p.size == 0:
        return p.reshape(0, 2)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"{name} must have shape (N, 2), got {p.shape}")
    return p


def farthest_point_sampling(points: np.ndarray, k: int, start: int = 0) -> np.ndarray:
    """Indices of ``min(k, N)`` distinct points, greedily farthest from those already chosen.

    The first index is ``start`` (default 0: callers that want a centre-first rule pass
    ``nearest_to(points, points.mean(0), 1)[0]``); each next one maximises the distance to the
    chosen set, ties to the lowest index.
    """
    p = _points(points)
    n = len(p)
    if k <= 0 or n == 0:
        return np.zeros(0, np.int64)
    if not 0 <= start < n:
        raise ValueError(f"start index {start} out of range for {n} points")
    chosen = [start]
    d = np.linalg.norm(p - p[start], axis=1)
    d[start] = -1.0  # never pick a chosen index again, even among duplicate points
    for _ in range(min(k, n) - 1):
        i = int(np.argmax(d))
        chosen.append(i)
        d = np.minimum(d, np.linalg.norm(p - p[i], axis=1))
        d[chosen] = -1.0
    return np.array(chosen, np.int64)


def nearest_to(points: np.ndarray, centre: Point | np.ndarray, k: int) -> np.ndarray:
    """Indices of the ``k`` points nearest to ``centre``, nearest first (stable for ties)."""
    p = _points(points)
    d = np.linalg.norm(p - np.asarray(centre, np.float64).reshape(1, 2), axis=1)
    return np.argsort(d, kind="stable")[: max(k, 0)].astype(np.int64)


def _mask_pixels(mask: np.ndarray) -> np.ndarray:
    ys, xs = np.nonzero(mask)
    return np.stack([xs, ys], 1).astype(np.float64)


def snap_into_mask(points: np.ndarray, mask: np.ndarray, erode_px: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Move points outside the mask's interior to its nearest interior pixel; returns the points and
    which moved.

    The interior is the mask eroded by ``erode_px`` where the mask is thick enough, and the ridge of
    the mask where it is thinner (a pixel counts if its distance to the background reaches the
    smaller of ``erode_px + 1`` and the largest distance around it). A plain erosion would delete a
    thin handle and send a point beside it to the far, thick blade. Raises ``ValueError`` for an
    empty mask: there is nothing to snap to.
    """
    p = _points(points)
    m = as_mask(mask)
    if not m.any():
        raise ValueError("snap_into_mask: the mask is empty")
    target = interior(m, erode_px)
    h, w = target.shape
    r = np.rint(p).astype(np.int64)
    inb = (r[:, 0] >= 0) & (r[:, 0] < w) & (r[:, 1] >= 0) & (r[:, 1] < h)
    inside = np.zeros(len(p), bool)
    inside[inb] = target[r[inb, 1], r[inb, 0]]
    out = p.copy()
    if (~inside).any():
        pix = _mask_pixels(target)
        for i in np.flatnonzero(~inside):
            out[i] = pix[int(np.argmin(np.sum((pix - p[i]) ** 2, axis=1)))]
    return out, ~inside


def depth(mask: np.ndarray) -> np.ndarray:
    """Each mask pixel's distance to the background (float32, 0 outside). The frame edge is not
    background: an object running out of view is not thinned at the border."""
    padded = np.pad(as_mask(mask), 1, constant_values=True).astype(np.uint8)
    padded[[0, -1], :] = padded[[1, -2], :]
    padded[:, [0, -1]] = padded[:, [1, -2]]
    return cv2.distanceTransform(padded, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]


def centre_on_part(points: np.ndarray, mask: np.ndarray, radius_px: int, anchor: Point | None = None) -> np.ndarray:
    """Each point moved to the deepest mask pixel (farthest from the background; the nearest of
    equals) within ``radius_px``: onto the middle of a thin handle rather than its blurred edge, and
    away from the outline of a wide part. With ``anchor`` (the points' own centre), no farther from
    it than the point is (plus 1 px): a point at the end of a handle moves across it, not into the
    wide head beyond. Points never share a pixel: where another point took a point's target, it
    takes the best one left (contour points snapped onto one pixel end up side by side on the
    part). A point with no free mask pixel that near stays where it is."""
    p = _points(points)
    if radius_px <= 0 or len(p) == 0 or not as_mask(mask).any():
        return p.copy()
    dist = depth(mask)
    h, w = dist.shape
    out, taken = p.copy(), np.zeros((h, w), bool)  # pixels a point already holds
    for i, (x, y) in enumerate(np.rint(p).astype(int)):
        x0, x1, y0, y1 = max(0, x - radius_px), min(w, x + radius_px + 1), max(0, y - radius_px), min(h, y + radius_px + 1)
        if x0 >= x1 or y0 >= y1:
            continue
        yy, xx = np.mgrid[y0:y1, x0:x1]
        near = (xx - x) ** 2 + (yy - y) ** 2
        allowed = near <= radius_px ** 2
        if anchor is not None:
            ax, ay = anchor
            allowed &= np.hypot(xx - ax, yy - ay) <= np.hypot(p[i, 0] - ax, p[i, 1] - ay) + 1.0
        depth_here = dist[y0:y1, x0:x1]
        score = np.where(allowed & ~taken[y0:y1, x0:x1] & (depth_here > 0), depth_here, -np.inf) - 1e-3 * near
        j = np.unravel_index(int(np.argmax(score)), score.shape)
        if np.isfinite(score[j]):
            out[i] = (int(xx[j]), int(yy[j]))
            taken[yy[j], xx[j]] = True
        elif 0 <= y < h and 0 <= x < w:  # it stays, and holds its own pixel
            taken[y, x] = True
    return out


def interior(mask: np.ndarray, erode_px: int) -> np.ndarray:
    """Pixels at least ``erode_px + 1`` from the background, or on the local ridge where the mask is
    thinner than that (see ``snap_into_mask``); never empty for a non-empty mask."""
    m = as_mask(mask)
    if erode_px <= 0 or not m.any():
        return m.copy()
    dist = depth(m)
    k = 2 * erode_px + 3
    local_max = cv2.dilate(dist, np.ones((k, k), np.uint8))
    return m & (dist >= np.minimum(float(erode_px + 1), local_max) - 1e-6)


def _mask_and_centre(mask: np.ndarray, from_points: np.ndarray, caller: str) -> tuple[np.ndarray, np.ndarray]:
    """The checked bool mask and the mean of ``from_points``; ``ValueError`` naming ``caller`` if either is empty."""
    m = as_mask(mask)
    p = _points(from_points, "from_points")
    if not m.any():
        raise ValueError(f"{caller}: the mask is empty")
    if len(p) == 0:
        raise ValueError(f"{caller}: no from_points given")
    return m, p.mean(axis=0)


def farthest_mask_point(mask: np.ndarray, from_points: np.ndarray) -> Point:
    """The mask pixel farthest from the mean of ``from_points`` (the seed's functional-point fallback)."""
    m, centre = _mask_and_centre(mask, from_points, "farthest_mask_point")
    pix = _mask_pixels(m)
    i = int(np.argmax(np.sum((pix - centre) ** 2, axis=1)))
    return (float(pix[i, 0]), float(pix[i, 1]))


def far_end_point(mask: np.ndarray, from_points: np.ndarray, far_frac: float = 0.3) -> Point:
    """The most interior pixel (largest distance to the background) of the part of ``mask`` lying
    in the far ``far_frac`` of its distance range from the mean of ``from_points``: the middle of the
    far end (a spoon's bowl, a fork's head) rather than its extreme pixel, which sits on the outline
    and often in a gap."""
    m, centre = _mask_and_centre(mask, from_points, "far_end_point")
    pix = _mask_pixels(m)
    d = np.hypot(*(pix - centre).T)
    dist = cv2.distanceTransform(np.pad(m, 1).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
    inner = dist[pix[:, 1].astype(int), pix[:, 0].astype(int)]
    score = np.where(d >= (1.0 - far_frac) * d.max(), inner + 1e-3 * d, -1.0)  # ties: the farther
    i = int(np.argmax(score))
    return (float(pix[i, 0]), float(pix[i, 1]))


def negative_points_rule(mask: np.ndarray, positives: np.ndarray, offset_frac: float = 0.15) -> np.ndarray:
    """Two negative prompts ``(2, 2)``: the pixel of the (slightly eroded) mask farthest from the mean
    positive, and one ``offset_frac`` of the way back from it toward that mean, snapped into the mask."""
    m = as_mask(mask)
    p = _points(positives, "positives")
    inner = erode_or_keep(m, 2) if m.any() else m
    far = np.array(farthest_mask_point(inner, p))
    back = far + offset_frac * (p.mean(axis=0) - far)
    back, _ = snap_into_mask(back[None], m, erode_px=2)
    return np.stack([far, back[0]]).astype(np.float64)
