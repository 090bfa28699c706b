"""Point clouds of a depth image: back-projection, neighbours, normals, downsampling, support planes."""

from __future__ import annotations

import cv2
import numpy as np

from egomine.grasp.types import Intrinsics


def check_image(name: str, a: np.ndarray, K: Intrinsics) -> None:
    """Raise ValueError unless image ``a`` (named ``name`` in the message) has the intrinsics' size."""
    if a.shape[:2] != (K.height, K.width):
        raise ValueError(f"{name} has shape {a.shape[:2]}, intrinsics say {(K.height, K.width)}")


def backproject_px(
    depth: np.ndarray, K: Intrinsics, mask: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """Points (N, 3) and their pixels (N, 2) as (u, v), for finite positive depths inside mask."""
    check_image("depth", depth, K)
    valid = np.isfinite(depth) & (depth > 0)
    if mask is not None:
        check_image("mask", mask, K)
        valid &= mask.astype(bool)
    v, u = np.nonzero(valid)
    z = depth[v, u].astype(np.float64)
    pts = np.stack([(u - K.cx) * z / K.fx, (v - K.cy) * z / K.fy, z], axis=1)
    return pts, np.stack([u, v], axis=1)


def backproject(depth: np.ndarray, K: Intrinsics, mask: np.ndarray | None = None) -> np.ndarray:
    """Camera-frame points (N, 3) of the valid depth pixels (inside ``mask`` when given), row-major."""
    return backproject_px(depth, K, mask)[0]


def _knn_grid(points: np.ndarray, k: int, chunk: int = 4096) -> np.ndarray:
    """Approximate k nearest neighbours (N, k) via a uniform grid; -1 where fewer were found.

    Cells are sized so that the 27-cell neighbourhood of a surface holds a few times k points;
    scipy is not a dependency, and this stays linear in N.
    """
    n = len(points)
    rng = np.random.default_rng(0)
    sub = points[rng.choice(n, size=min(n, 256), replace=False)]
    d2 = ((sub[:, None, :] - points[None, :, :]) ** 2).sum(-1)
    d2[d2 <= 1e-18] = np.inf
    spacing = float(np.sqrt(np.median(d2.min(axis=1)))) if n > 1 else 1.0
    h = max(spacing * np.sqrt(k / 3.0) * 1.2, 1e-6)
    keys = np.floor((points - points.min(0)) / h).astype(np.int64) + 1
    dims = keys.max(0) + 2
    codes = (keys[:, 0] * dims[1] + keys[:, 1]) * dims[2] + keys[:, 2]
    order = np.argsort(codes, kind="stable")
    uniq, start, counts = np.unique(codes[order], return_index=True, return_counts=True)
    # Cap members per cell (a few dense cells would otherwise blow up every candidate list).
    m = int(max(1, min(np.ceil(np.percentile(counts, 95)), 2 * k)))
    members = np.full((len(uniq), m), -1, dtype=np.int64)
    cell_of = np.repeat(np.arange(len(uniq)), counts)
    rank = np.arange(n) - start[cell_of]
    keep = rank < m
    members[cell_of[keep], rank[keep]] = order[keep]
    offs = np.array(
        [(a * dims[1] + b) * dims[2] + c for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)]
    )
    out = np.full((n, k), -1, dtype=np.int64)
    for s in range(0, n, chunk):
        nb = codes[s : s + chunk, None] + offs[None, :]
        pos = np.clip(np.searchsorted(uniq, nb), 0, len(uniq) - 1)
        cand = np.where((uniq[pos] == nb)[..., None], members[pos], -1).reshape(len(nb), -1)
        d = ((points[cand] - points[s : s + chunk, None, :]) ** 2).sum(-1)
        d[cand < 0] = np.inf
        kk = min(k, d.shape[1])
        idx = np.argpartition(d, kk - 1, axis=1)[:, :kk]
        sel = np.take_along_axis(cand, idx, 1)
        sel[np.isinf(np.take_along_axis(d, idx, 1))] = -1
        out[s : s + chunk, :kk] = sel
    return out


def estimate_normals(points: np.ndarray, k: int = 16) -> np.ndarray:
    """Unit normals (N, 3) by PCA over each point's k nearest neighbours; zeros where under 3 neighbours.

    The sign is arbitrary: callers orient normals (``propose_grasps`` points them out of the object).
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must be (N, 3), got {points.shape}")
    if len(points) == 0:
        return np.zeros((0, 3))
    nb = _knn_grid(points, k)
    valid = nb >= 0
    nbp = points[np.where(valid, nb, 0)]
    w = valid[..., None].astype(np.float64)
    cnt = w.sum(1)
    mean = (nbp * w).sum(1) / np.maximum(cnt, 1)
    c = (nbp - mean[:, None]) * w
    cov = np.einsum("nki,nkj->nij", c, c)
    _, vecs = np.linalg.eigh(cov)
    normals = vecs[:, :, 0]
    normals[cnt[:, 0] < 3] = 0.0
    return normals


def fit_plane(
    pts: np.ndarray, rng: np.random.Generator, tol: float = 0.003, iters: int = 100
) -> np.ndarray | None:
    """RANSAC plane (a, b, c, d) with unit normal facing the camera (origin), or None."""
    if len(pts) < 50:
        return None
    best, best_n = None, 0
    for _ in range(iters):
        p = pts[rng.choice(len(pts), 3, replace=False)]
        nrm = np.cross(p[1] - p[0], p[2] - p[0])
        ln = np.linalg.norm(nrm)
        if ln < 1e-12:
            continue
        nrm /= ln
        inl = np.abs((pts - p[0]) @ nrm) < tol
        if inl.sum() > best_n:
            best, best_n = inl, int(inl.sum())
    if best is None or best_n < 0.3 * len(pts):
        return None
    q = pts[best]
    centre = q.mean(0)
    nrm = np.linalg.svd(q - centre, full_matrices=False)[2][-1]
    if nrm @ centre > 0:  # face the camera
        nrm = -nrm
    return np.append(nrm, -nrm @ centre)


def voxel_keep(pts: np.ndarray, voxel: float) -> np.ndarray:
    """Indices of one point per voxel (the first in input order): deterministic downsampling."""
    keys = np.floor(pts / voxel).astype(np.int64)
    _, idx = np.unique(keys, axis=0, return_index=True)
    return np.sort(idx)


def nearest(pts: np.ndarray, q: np.ndarray, chunk: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """Index of and distance to the nearest of ``pts`` for each query point."""
    idx, dist = np.zeros(len(q), np.int64), np.zeros(len(q))
    for s in range(0, len(q), chunk):
        d2 = ((q[s : s + chunk, None, :] - pts[None, :, :]) ** 2).sum(-1)
        idx[s : s + chunk] = d2.argmin(1)
        dist[s : s + chunk] = np.sqrt(d2[np.arange(len(d2)), idx[s : s + chunk]])
    return idx, dist


def local_plane(
    depth: np.ndarray, K: Intrinsics, obj: np.ndarray, valid: np.ndarray, rng: np.random.Generator
) -> np.ndarray | None:
    """Support plane fitted to a ring of non-object pixels around the object (least squares if RANSAC fails).

    Pseudo-depth of video is not planar over the whole frame, but is nearly so around one object.
    """
    k = np.ones((3, 3), np.uint8)
    ring = cv2.dilate(obj.astype(np.uint8), k, iterations=15).astype(bool)
    ring &= ~cv2.dilate(obj.astype(np.uint8), k, iterations=2).astype(bool) & valid
    pts, _ = backproject_px(depth, K, ring)
    if len(pts) < 20:
        return None
    sub = pts[rng.choice(len(pts), size=min(len(pts), 2000), replace=False)]
    plane = fit_plane(sub, rng)
    if plane is not None:
        return plane
    centre = pts.mean(0)
    nrm = np.linalg.svd(pts - centre, full_matrices=False)[2][-1]
    if nrm @ centre > 0:
        nrm = -nrm
    return np.append(nrm, -nrm @ centre)
