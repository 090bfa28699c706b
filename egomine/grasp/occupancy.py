"""The object as a 2.5D solid, for a single view that sees one side of it.

Everything behind the visible surface, inside the object mask and above the support plane is
occupied; with a support plane the object is a column over its footprint and the footprint's
outline is extruded down to the plane as side walls (where side contacts are).
"""

from __future__ import annotations

import cv2
import numpy as np

from egomine.grasp.pointcloud import backproject_px, estimate_normals, voxel_keep
from egomine.grasp.types import Intrinsics


class Scene:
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


class Heightmap:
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


def object_cloud(
    depth: np.ndarray,
    K: Intrinsics,
    obj: np.ndarray,
    valid: np.ndarray,
    region: np.ndarray,
    avoid: np.ndarray,
    plane: np.ndarray | None,
    voxel_m: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, Scene | Heightmap]:
    """Object points with walls, flags (in region, in avoid), outward normals, and its solid model."""
    pts, px = backproject_px(depth, K, obj)
    flags = np.stack([region[px[:, 1], px[:, 0]], avoid[px[:, 1], px[:, 0]]], axis=1)
    n_wall = 0
    scene: Scene | Heightmap = Scene(np.where(valid, depth, 0.0), K, obj, plane)
    if plane is not None:
        scene = Heightmap(plane, pts, flags, voxel_m)
        wall, wall_flags = scene.walls()
        pts = np.concatenate([pts, wall])
        flags = np.concatenate([flags, wall_flags])
        n_wall = len(wall)
    # Surface and wall normals are estimated apart so the crease between them (where side
    # contacts are) does not blur into a diagonal normal.
    is_wall = np.arange(len(pts)) >= len(pts) - n_wall
    keep = voxel_keep(pts, voxel_m)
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


def cast_through(
    scene: Scene | Heightmap, p1: np.ndarray, n1: np.ndarray, reach: float, step: float, fx: float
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
