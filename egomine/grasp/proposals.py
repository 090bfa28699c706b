"""Antipodal parallel-jaw grasp proposals restricted to an affordance region of a depth image.

A single view sees one side of a tool, so the object is completed as a 2.5D solid: everything
behind the visible surface, inside the object mask and above the support plane (fitted to the
non-object pixels) is occupied, and the mask's outline is extruded down to the plane as side
walls. Frames and types: ``egomine.grasp.types``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from egomine.grasp.outline import OutlineContacts, outline_contacts
from egomine.grasp.types import PART_OF_MODE, Grasp, Gripper, Intrinsics, Mode, Search


def _check_image(name: str, a: np.ndarray, K: Intrinsics) -> None:
    if a.shape[:2] != (K.height, K.width):
        raise ValueError(f"{name} has shape {a.shape[:2]}, intrinsics say {(K.height, K.width)}")


def _backproject_px(
    depth: np.ndarray, K: Intrinsics, mask: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """Points (N, 3) and their pixels (N, 2) as (u, v), for finite positive depths inside mask."""
    _check_image("depth", depth, K)
    valid = np.isfinite(depth) & (depth > 0)
    if mask is not None:
        _check_image("mask", mask, K)
        valid &= mask.astype(bool)
    v, u = np.nonzero(valid)
    z = depth[v, u].astype(np.float64)
    pts = np.stack([(u - K.cx) * z / K.fx, (v - K.cy) * z / K.fy, z], axis=1)
    return pts, np.stack([u, v], axis=1)


def backproject(depth: np.ndarray, K: Intrinsics, mask: np.ndarray | None = None) -> np.ndarray:
    """Camera-frame points (N, 3) of the valid depth pixels (inside ``mask`` when given), row-major."""
    return _backproject_px(depth, K, mask)[0]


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


def _fit_plane(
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


def _voxel_keep(pts: np.ndarray, voxel: float) -> np.ndarray:
    """Indices of one point per voxel (the first in input order): deterministic downsampling."""
    keys = np.floor(pts / voxel).astype(np.int64)
    _, idx = np.unique(keys, axis=0, return_index=True)
    return np.sort(idx)


class _Scene:
    """The 2.5D occupancy model of one object in one depth image."""

    def __init__(self, depth: np.ndarray, K: Intrinsics, obj: np.ndarray, plane: np.ndarray | None):
        self.depth, self.K, self.obj, self.plane = depth, K, obj, plane

    def height(self, q: np.ndarray) -> np.ndarray:
        return q @ self.plane[:3] + self.plane[3] if self.plane is not None else np.full(len(q), np.inf)

    def inside(self, q: np.ndarray, tol: float = 0.001) -> np.ndarray:
        """True where q (..., 3) lies behind the object's visible surface, in its mask, above the plane."""
        shape = q.shape[:-1]
        q = q.reshape(-1, 3)
        K = self.K
        z = np.maximum(q[:, 2], 1e-9)
        u = np.rint(q[:, 0] * K.fx / z + K.cx).astype(np.int64)
        v = np.rint(q[:, 1] * K.fy / z + K.cy).astype(np.int64)
        ok = (q[:, 2] > 0) & (u >= 0) & (u < K.width) & (v >= 0) & (v < K.height)
        res = np.zeros(len(q), dtype=bool)
        uo, vo = u[ok], v[ok]
        res[ok] = self.obj[vo, uo] & (q[ok, 2] >= self.depth[vo, uo] - tol) & (self.height(q[ok]) > tol)
        return res.reshape(shape)


class _Heightmap:
    """The object as a solid column over its footprint on the support plane (2.5D extrusion)."""

    def __init__(self, plane: np.ndarray, pts: np.ndarray, flags: np.ndarray, cell: float):
        n = plane[:3]
        e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        self.basis = np.stack([e1, np.cross(n, e1), n], axis=1)  # plane coords (a, b, height)
        self.origin = -plane[3] * n
        self.cell = cell
        abh = (pts - self.origin) @ self.basis
        self.lo = abh[:, :2].min(0) - 2 * cell
        ij = np.floor((abh[:, :2] - self.lo) / cell).astype(np.int64)
        shape = tuple(ij.max(0) + 3)
        top = np.zeros(shape, np.float32)
        np.maximum.at(top, (ij[:, 0], ij[:, 1]), abh[:, 2].astype(np.float32))
        fl = np.zeros(shape + (2,), np.uint8)
        np.maximum.at(fl, (ij[:, 0], ij[:, 1]), flags.astype(np.uint8))
        # Close the gaps between projected pixels (a pixel can cover more than one cell).
        k = np.ones((3, 3), np.uint8)
        occ = cv2.morphologyEx((top > 0).astype(np.uint8), cv2.MORPH_CLOSE, k).astype(bool)
        self.top = np.where(occ, np.where(top > 0, top, cv2.dilate(top, k)), 0.0)
        fl_fill = np.stack([cv2.dilate(fl[..., c], k) for c in (0, 1)], -1)
        self.flags = np.where((fl.sum(-1, keepdims=True) > 0), fl, fl_fill).astype(bool) & occ[..., None]
        self.occ = occ & (self.top > 0)

    def height(self, q: np.ndarray) -> np.ndarray:
        return (q - self.origin) @ self.basis[:, 2]

    def inside(self, q: np.ndarray, tol: float = 0.001) -> np.ndarray:
        """True where q (..., 3) is above the plane and below the column top of its footprint cell."""
        abh = (q - self.origin) @ self.basis
        ij = np.floor((abh[..., :2] - self.lo) / self.cell).astype(np.int64)
        ok = (ij >= 0).all(-1) & (ij[..., 0] < self.top.shape[0]) & (ij[..., 1] < self.top.shape[1])
        i, j = np.where(ok, ij[..., 0], 0), np.where(ok, ij[..., 1], 0)
        return ok & self.occ[i, j] & (abh[..., 2] > tol) & (abh[..., 2] <= self.top[i, j] + tol)

    def walls(self) -> tuple[np.ndarray, np.ndarray]:
        """Points on the footprint's outline from the plane up to the column top, and their flags."""
        edge = self.occ & ~cv2.erode(self.occ.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        i, j = np.nonzero(edge)
        h = self.top[i, j]
        n_steps = np.clip(np.floor(h / self.cell).astype(np.int64), 0, 500)
        src = np.repeat(np.arange(len(i)), n_steps)
        z = (np.arange(len(src)) - np.repeat(np.cumsum(n_steps) - n_steps, n_steps) + 0.5) * self.cell
        ab = (np.stack([i[src], j[src]], 1) + 0.5) * self.cell + self.lo
        pts = self.origin + np.column_stack([ab, z]) @ self.basis.T
        return pts, self.flags[i[src], j[src]]


def _box_dist(local: np.ndarray, boxes: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """Euclidean distance from points (N, 3) to the nearest of axis-aligned boxes; 0 inside."""
    lo = np.stack([b[0] for b in boxes])[:, None, :]
    hi = np.stack([b[1] for b in boxes])[:, None, :]
    gap = np.maximum(np.maximum(lo - local[None], local[None] - hi), 0.0)
    return np.sqrt((gap * gap).sum(-1)).min(0)


def _gripper_boxes(g: Gripper, width: float, sweep: float = 0.06) -> list[tuple[np.ndarray, np.ndarray]]:
    """Finger and palm boxes in the grasp frame, swept ``sweep`` back along the approach."""
    half_open = min(width / 2 + g.open_margin_m, g.max_opening_m / 2)
    tip = g.tip_margin_m
    base = tip - g.finger_depth_m
    fw, ft = g.finger_width_m / 2, g.finger_thickness_m
    outer = g.max_opening_m / 2 + ft
    return [
        (np.array([half_open, -fw, base - sweep]), np.array([half_open + ft, fw, tip])),
        (np.array([-half_open - ft, -fw, base - sweep]), np.array([-half_open, fw, tip])),
        (np.array([-outer, -fw * 2, base - g.palm_thickness_m - sweep]), np.array([outer, fw * 2, base])),
    ]


def _nearest(pts: np.ndarray, q: np.ndarray, chunk: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """Index of and distance to the nearest of ``pts`` for each query point."""
    idx, dist = np.zeros(len(q), np.int64), np.zeros(len(q))
    for s in range(0, len(q), chunk):
        d2 = ((q[s : s + chunk, None, :] - pts[None, :, :]) ** 2).sum(-1)
        idx[s : s + chunk] = d2.argmin(1)
        dist[s : s + chunk] = np.sqrt(d2[np.arange(len(d2)), idx[s : s + chunk]])
    return idx, dist


def _rotate(v: np.ndarray, axis: np.ndarray, ang: float) -> np.ndarray:
    """Rodrigues rotation of v about a unit axis."""
    return v * np.cos(ang) + np.cross(axis, v) * np.sin(ang) + axis * (axis @ v) * (1 - np.cos(ang))


def _object_cloud(
    depth: np.ndarray,
    K: Intrinsics,
    obj: np.ndarray,
    valid: np.ndarray,
    region: np.ndarray,
    avoid: np.ndarray,
    plane: np.ndarray | None,
    voxel_m: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, _Scene | _Heightmap]:
    """Object points with walls, flags (in region, in avoid), outward normals, and its solid model."""
    pts, px = _backproject_px(depth, K, obj)
    flags = np.stack([region[px[:, 1], px[:, 0]], avoid[px[:, 1], px[:, 0]]], axis=1)
    n_wall = 0
    scene: _Scene | _Heightmap = _Scene(np.where(valid, depth, 0.0), K, obj, plane)
    if plane is not None:
        scene = _Heightmap(plane, pts, flags, voxel_m)
        wall, wall_flags = scene.walls()
        pts = np.concatenate([pts, wall])
        flags = np.concatenate([flags, wall_flags])
        n_wall = len(wall)
    # Surface and wall normals are estimated apart so the crease between them (where side
    # contacts are) does not blur into a diagonal normal.
    is_wall = np.arange(len(pts)) >= len(pts) - n_wall
    keep = _voxel_keep(pts, voxel_m)
    pts, flags, is_wall = pts[keep], flags[keep], is_wall[keep]
    normals = np.zeros_like(pts)
    for part in (~is_wall, is_wall):
        if part.sum() >= 3:
            normals[part] = estimate_normals(pts[part], k=12)
    # Orient normals out of the solid: a step along +n should leave it, along -n enter it.
    eps = np.maximum(0.003, 2.0 * pts[:, 2] / K.fx)[:, None]
    out_p = ~scene.inside(pts + eps * normals)
    out_m = ~scene.inside(pts - eps * normals)
    flip = (~out_p & out_m) | ((out_p == out_m) & (np.einsum("ij,ij->i", normals, pts) > 0))
    normals[flip] *= -1
    return pts, flags, normals, scene


def _cast_through(
    scene: _Scene | _Heightmap, p1: np.ndarray, n1: np.ndarray, reach: float, step: float, fx: float
) -> tuple[np.ndarray, np.ndarray]:
    """March from each contact along -normal through the solid: exit points, and whether there is one."""
    ts = np.arange(1, int(np.ceil(reach / step)) + 1) * step
    inside = scene.inside(p1[:, None, :] - ts[None, :, None] * n1[:, None, :])
    # The ray must enter the solid within a pixel footprint of its start (else the normal is wrong).
    near = max(2, int(np.ceil(max(0.003, 2.0 * float(p1[:, 2].max()) / fx) / step)) + 1)
    entered = inside[:, :near].any(1)
    first_in = inside.argmax(1)
    gone = ~inside & (np.arange(len(ts))[None, :] > first_in[:, None])
    t_exit = ts[gone.argmax(1)] - step / 2
    return p1 - t_exit[:, None] * n1, gone.any(1) & entered


def propose_grasps(
    depth: np.ndarray,
    K: Intrinsics,
    object_mask: np.ndarray,
    region_mask: np.ndarray | None,
    gripper: Gripper = Gripper(),
    mode: Mode = "task",
    n_samples: int = 300,
    seed: int = 0,
    avoid_mask: np.ndarray | None = None,
    friction_deg: float = 20.0,
    voxel_m: float = 0.002,
    max_grasps: int = 20,
    stats: dict[str, int] | None = None,
    support_plane: np.ndarray | None = None,
    search: Search = "surface",
) -> list[Grasp]:
    """Ranked collision-free antipodal grasps with both contacts in the region, best first.

    ``mode``: "task" samples in the graspable ``region_mask``; "handover" in the functional one
    (pass the graspable mask as ``avoid_mask`` to keep the gripper off it); "baseline" ignores
    ``region_mask`` and samples on the whole object. Gripper boxes (and ``avoid_mask`` points,
    inflated by 1 cm) are checked against the full back-projected scene plus the object's walls.
    Score = 0.4 antipodality + 0.3 centredness in the region + 0.2 clearance + 0.1 approach
    alignment with the preferred direction (towards the support plane, else the view ray).
    ``support_plane`` (a, b, c, d) with a x + b y + c z + d = 0 in the camera frame, unit normal
    towards the camera, is fitted by RANSAC to the non-object pixels when not given; without
    one there is no hidden side to grasp and single-view antipodal pairs are rarely found.
    ``search``: "surface" casts from sampled surface points through the 2.5D solid (metric depth:
    RGB-D, simulation); "outline" pairs points of the mask's outline, top-down (a flat tool seen
    from above, pseudo-depth of video: see ``egomine.grasp.outline``; a support plane fitted
    around the object stands in for a missing global one); "both" ranks the union.
    ``stats``, when given, is filled with how many sampled contacts each check rejected
    (outline checks are prefixed ``outline_``).
    """
    if mode not in PART_OF_MODE:
        raise ValueError(f"mode must be one of {sorted(PART_OF_MODE)}, got {mode!r}")
    if search not in ("surface", "outline", "both"):
        raise ValueError(f"search must be surface, outline or both, got {search!r}")
    depth = np.asarray(depth, dtype=np.float64)
    _check_image("depth", depth, K)
    obj = np.asarray(object_mask, dtype=bool)
    _check_image("object_mask", obj, K)
    if mode == "baseline":
        region = obj
    elif region_mask is None:
        raise ValueError(f"mode {mode!r} needs a region_mask")
    else:
        _check_image("region_mask", region_mask, K)
        region = np.asarray(region_mask, dtype=bool) & obj
    avoid = np.zeros_like(obj) if avoid_mask is None else np.asarray(avoid_mask, dtype=bool)
    _check_image("avoid_mask", avoid, K)
    rng = np.random.default_rng(seed)

    valid = np.isfinite(depth) & (depth > 0)
    obj = obj & valid
    if region.sum() < 3:
        return []
    scene_pts, _ = _backproject_px(depth, K, valid & ~obj)
    sub = scene_pts[rng.choice(len(scene_pts), size=min(len(scene_pts), 3000), replace=False)]
    plane = _fit_plane(sub, rng) if support_plane is None else np.asarray(support_plane, dtype=np.float64)
    if plane is not None and (
        plane.shape != (4,) or abs(np.linalg.norm(plane[:3]) - 1) > 1e-6 or plane[3] <= 0
    ):
        raise ValueError(
            f"support_plane must be (a, b, c, d) with a unit normal facing the camera, got {plane}"
        )
    count = stats if stats is not None else {}
    cos_fc = np.cos(np.radians(friction_deg))
    prefer = -plane[:3] if plane is not None else np.array([0.0, 0.0, 1.0])
    if search == "outline":
        pts, px = _backproject_px(depth, K, obj)
        flags = np.stack([region[px[:, 1], px[:, 0]], avoid[px[:, 1], px[:, 0]]], axis=1)
        cands = _Candidates.empty()
    else:
        pts, flags, normals, scene = _object_cloud(depth, K, obj, valid, region, avoid, plane, voxel_m)
        cands = _surface_candidates(
            pts, flags, normals, scene, K, region, mode, gripper, n_samples, rng, cos_fc, voxel_m, prefer, count
        )
        if cands is None:
            return []
    if search != "surface":
        local = plane if plane is not None else _local_plane(depth, K, obj, valid, rng)
        if local is not None:
            oc = outline_contacts(
                depth, K, obj, valid, region, avoid, local, mode != "baseline", n_samples, rng, cos_fc, gripper,
                count,
            )
            cands = cands.concat(_Candidates.from_outline(oc))
    # Collision cloud: the background near the object coarsely, the object (with walls) finely.
    lo, hi = pts.min(0) - 0.2, pts.max(0) + 0.2
    bg = scene_pts[((scene_pts >= lo) & (scene_pts <= hi)).all(1)]
    if plane is not None:  # the plane itself is checked exactly; its noisy inliers would only add false hits
        bg = bg[bg @ plane[:3] + plane[3] > 0.004]
    scene_cloud = np.concatenate([bg[_voxel_keep(bg, 0.005)], pts[_voxel_keep(pts, 1.5 * voxel_m)]])
    return _select(cands, K, gripper, scene_cloud, pts[flags[:, 1]], plane, mode, max_grasps, count)


@dataclass
class _Candidates:
    """Contact pairs that passed the pair checks, from either search, before the collision check."""

    c0: np.ndarray  # (M, 3)
    c1: np.ndarray
    axis: np.ndarray  # (M, 3) unit closing axis, c0 to c1
    width: np.ndarray  # (M,) metres
    antipodal: np.ndarray  # (M,) in [0, 1]
    centred: np.ndarray
    prefer: np.ndarray  # (M, 3) preferred approach direction
    pixels: np.ndarray  # (M, 2, 2) contact pixels (u, v); NaN: project the 3D contacts
    outline: np.ndarray  # (M,) bool: from the outline search (for the stats)

    @staticmethod
    def empty() -> _Candidates:
        z, z3 = np.zeros(0), np.zeros((0, 3))
        return _Candidates(z3, z3, z3, z, z, z, z3, np.zeros((0, 2, 2)), np.zeros(0, bool))

    @staticmethod
    def from_outline(oc: OutlineContacts) -> _Candidates:
        axis = oc.contacts[:, 1] - oc.contacts[:, 0]
        width = np.linalg.norm(axis, axis=1)
        axis /= np.maximum(width, 1e-12)[:, None]
        return _Candidates(oc.contacts[:, 0], oc.contacts[:, 1], axis, width, oc.antipodal, oc.centred,
                           oc.approach, oc.pixels, np.ones(len(width), bool))

    def concat(self, o: _Candidates) -> _Candidates:
        return _Candidates(*(np.concatenate([a, b]) for a, b in zip(self.__dict__.values(), o.__dict__.values(),
                                                                    strict=True)))


def _local_plane(
    depth: np.ndarray, K: Intrinsics, obj: np.ndarray, valid: np.ndarray, rng: np.random.Generator
) -> np.ndarray | None:
    """Support plane fitted to a ring of non-object pixels around the object (least squares if RANSAC fails).

    Pseudo-depth of video is not planar over the whole frame, but is nearly so around one object.
    """
    k = np.ones((3, 3), np.uint8)
    ring = cv2.dilate(obj.astype(np.uint8), k, iterations=15).astype(bool)
    ring &= ~cv2.dilate(obj.astype(np.uint8), k, iterations=2).astype(bool) & valid
    pts, _ = _backproject_px(depth, K, ring)
    if len(pts) < 20:
        return None
    sub = pts[rng.choice(len(pts), size=min(len(pts), 2000), replace=False)]
    plane = _fit_plane(sub, rng)
    if plane is not None:
        return plane
    centre = pts.mean(0)
    nrm = np.linalg.svd(pts - centre, full_matrices=False)[2][-1]
    if nrm @ centre > 0:
        nrm = -nrm
    return np.append(nrm, -nrm @ centre)


def _surface_candidates(
    pts: np.ndarray,
    flags: np.ndarray,
    normals: np.ndarray,
    scene: _Scene | _Heightmap,
    K: Intrinsics,
    region: np.ndarray,
    mode: Mode,
    gripper: Gripper,
    n_samples: int,
    rng: np.random.Generator,
    cos_fc: float,
    voxel_m: float,
    prefer: np.ndarray,
    count: dict[str, int],
) -> _Candidates | None:
    """Pairs from sampled surface contacts cast through the solid; None when no contact can be sampled."""
    usable = flags[:, 0] & (np.linalg.norm(normals, axis=1) > 0.5)
    if mode != "baseline":
        usable &= ~flags[:, 1]
    cand = np.nonzero(usable)[0]
    if len(cand) == 0:
        return None
    sel = rng.choice(cand, size=min(n_samples, len(cand)), replace=False)
    p1, n1 = pts[sel], normals[sel]
    guess, has_exit = _cast_through(scene, p1, n1, gripper.max_opening_m + 0.01, voxel_m, K.fx)
    dt = cv2.distanceTransform(region.astype(np.uint8), cv2.DIST_L2, 5)
    dt_max = max(float(dt.max()), 1e-6)

    # Vectorised pair checks: opposite contact, region, width, friction cone.
    count.update(sampled=len(sel), no_exit=int((~has_exit).sum()))
    i_ok = np.nonzero(has_exit)[0]
    j_of, d_of = _nearest(pts, guess[i_ok])
    steps = [("no_opposite", d_of <= 2.5 * voxel_m)]
    steps.append(("outside_region", flags[j_of, 0] & ((mode == "baseline") | ~flags[j_of, 1])))
    axis = pts[j_of] - p1[i_ok]
    width = np.linalg.norm(axis, axis=1)
    steps.append(("width", (width >= 0.003) & (width <= gripper.max_opening_m - 0.005)))
    axis /= np.maximum(width, 1e-12)[:, None]
    anti = np.minimum(-(n1[i_ok] * axis).sum(1), (normals[j_of] * axis).sum(1))
    steps.append(("friction", anti >= cos_fc))
    alive = np.ones(len(i_ok), bool)
    for name, ok in steps:
        count[name] = int((alive & ~ok).sum())
        alive &= ok
    centre = (p1[i_ok] + pts[j_of]) / 2
    ui = np.clip(np.rint(K.fx * centre[:, 0] / centre[:, 2] + K.cx), 0, K.width - 1).astype(np.int64)
    vi = np.clip(np.rint(K.fy * centre[:, 1] / centre[:, 2] + K.cy), 0, K.height - 1).astype(np.int64)
    anti_s = (anti - cos_fc) / (1 - cos_fc)
    centred = dt[vi, ui] / dt_max
    a = np.nonzero(alive)[0]
    n = len(a)
    return _Candidates(p1[i_ok[a]], pts[j_of[a]], axis[a], width[a], anti_s[a], centred[a], np.tile(prefer, (n, 1)),
                       np.full((n, 2, 2), np.nan), np.zeros(n, bool))


def _project(K: Intrinsics, p: np.ndarray) -> np.ndarray:
    return np.column_stack([K.fx * p[:, 0] / p[:, 2] + K.cx, K.fy * p[:, 1] / p[:, 2] + K.cy])


def _select(
    cands: _Candidates,
    K: Intrinsics,
    gripper: Gripper,
    scene_cloud: np.ndarray,
    avoid_cloud: np.ndarray,
    plane: np.ndarray | None,
    mode: Mode,
    max_grasps: int,
    count: dict[str, int],
) -> list[Grasp]:
    """Collision checks best-first; the ``max_grasps`` best collision-free grasps."""
    # Clearance and approach add at most 0.3, so stop once no remaining pair can beat the
    # current max_grasps-th score.
    partial = 0.4 * cands.antipodal + 0.3 * cands.centred
    grasps: list[Grasp] = []
    if "sampled" in count:  # each search counts its own checks
        count.update(collision=0, accepted=0)
    if "outline_sampled" in count:
        count.update(outline_collision=0, outline_accepted=0)
    for c in sorted(range(len(partial)), key=lambda c: (-partial[c], c)):
        if len(grasps) >= max_grasps and partial[c] + 0.3 < sorted(g.score for g in grasps)[-max_grasps]:
            break
        c0, c1, width = cands.c0[c], cands.c1[c], float(cands.width[c])
        g = _best_approach(c0, c1, cands.axis[c], width, cands.prefer[c], gripper, scene_cloud, avoid_cloud, plane)
        tag = "outline_" if cands.outline[c] else ""
        if g is None:
            count[tag + "collision"] += 1
            continue
        count[tag + "accepted"] += 1
        pos, R, clearance, align = g
        parts = {
            "antipodal": float(cands.antipodal[c]),
            "centred": float(cands.centred[c]),
            "clearance": clearance,
            "approach": align,
        }
        score = float(partial[c]) + 0.2 * clearance + 0.1 * align
        contacts = np.stack([c0, c1])
        px = cands.pixels[c] if np.isfinite(cands.pixels[c]).all() else _project(K, contacts)
        grasps.append(Grasp(pos, R, width, score, contacts, PART_OF_MODE[mode], parts, px))
    grasps.sort(key=lambda g: -g.score)  # stable: ties keep best-first order
    return grasps[:max_grasps]


def _best_approach(
    c0: np.ndarray,
    c1: np.ndarray,
    axis: np.ndarray,
    width: float,
    prefer: np.ndarray,
    g: Gripper,
    cloud: np.ndarray,
    avoid_cloud: np.ndarray,
    plane: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray, float, float] | None:
    """The collision-free approach about ``axis`` closest to ``prefer``: (centre, R, clearance, alignment)."""
    z0 = prefer - (prefer @ axis) * axis
    if np.linalg.norm(z0) < 0.2:  # closing axis nearly along the preferred direction
        z0 = np.cross(axis, np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0]))
    z0 /= np.linalg.norm(z0)
    centre = (c0 + c1) / 2
    near = cloud[np.linalg.norm(cloud - centre, axis=1) < 0.2]
    near_avoid = (
        avoid_cloud[np.linalg.norm(avoid_cloud - centre, axis=1) < 0.2] if len(avoid_cloud) else avoid_cloud
    )
    boxes = _gripper_boxes(g, width)
    for ang in np.radians([0, 20, -20, 40, -40, 60, -60, 90, -90]):
        z = _rotate(z0, axis, float(ang))
        R = np.stack([axis, np.cross(z, axis), z], axis=1)
        local = (near - centre) @ R
        # Only a slab around the fingers' plane can reach the boxes; test just that.
        local = local[np.abs(local[:, 1]) < 2 * g.finger_width_m + 0.01]
        dist = _box_dist(local, boxes) if len(local) else np.array([1.0])
        if (dist < 1e-3).any():
            continue
        if plane is not None:
            corners = np.array(
                [
                    [lo[0] if b & 1 else hi[0], lo[1] if b & 2 else hi[1], lo[2] if b & 4 else hi[2]]
                    for lo, hi in boxes
                    for b in range(8)
                ]
            )
            if ((centre + corners @ R.T) @ plane[:3] + plane[3] < 1e-3).any():
                continue
        if len(near_avoid):
            la = (near_avoid - centre) @ R
            la = la[np.abs(la[:, 1]) < 2 * g.finger_width_m + 0.02]
            if (_box_dist(la, boxes) < 0.01).any():
                continue
        return centre, R, float(min(1.0, dist.min() / 0.01)), float(max(0.0, z @ prefer))
    return None
