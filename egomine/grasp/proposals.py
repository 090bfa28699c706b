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

from egomine.grasp.occupancy import Heightmap, Scene, cast_through, object_cloud
from egomine.grasp.outline import OutlineContacts, outline_contacts
from egomine.grasp.pointcloud import backproject_px, check_image, fit_plane, local_plane, nearest, voxel_keep
from egomine.grasp.types import PART_OF_MODE, Grasp, Gripper, Intrinsics, Mode, Search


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


def _rotate(v: np.ndarray, axis: np.ndarray, ang: float) -> np.ndarray:
    """Rodrigues rotation of v about a unit axis."""
    return v * np.cos(ang) + np.cross(axis, v) * np.sin(ang) + axis * (axis @ v) * (1 - np.cos(ang))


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
    check_image("depth", depth, K)
    obj = np.asarray(object_mask, dtype=bool)
    check_image("object_mask", obj, K)
    if mode == "baseline":
        region = obj
    elif region_mask is None:
        raise ValueError(f"mode {mode!r} needs a region_mask")
    else:
        check_image("region_mask", region_mask, K)
        region = np.asarray(region_mask, dtype=bool) & obj
    avoid = np.zeros_like(obj) if avoid_mask is None else np.asarray(avoid_mask, dtype=bool)
    check_image("avoid_mask", avoid, K)
    rng = np.random.default_rng(seed)

    valid = np.isfinite(depth) & (depth > 0)
    obj = obj & valid
    if region.sum() < 3:
        return []
    scene_pts, _ = backproject_px(depth, K, valid & ~obj)
    sub = scene_pts[rng.choice(len(scene_pts), size=min(len(scene_pts), 3000), replace=False)]
    plane = fit_plane(sub, rng) if support_plane is None else np.asarray(support_plane, dtype=np.float64)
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
        pts, px = backproject_px(depth, K, obj)
        flags = np.stack([region[px[:, 1], px[:, 0]], avoid[px[:, 1], px[:, 0]]], axis=1)
        cands = _Candidates.empty()
    else:
        pts, flags, normals, scene = object_cloud(depth, K, obj, valid, region, avoid, plane, voxel_m)
        cands = _surface_candidates(
            pts, flags, normals, scene, K, region, mode, gripper, n_samples, rng, cos_fc, voxel_m, prefer, count
        )
        if cands is None:
            return []
    if search != "surface":
        local = plane if plane is not None else local_plane(depth, K, obj, valid, rng)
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
    scene_cloud = np.concatenate([bg[voxel_keep(bg, 0.005)], pts[voxel_keep(pts, 1.5 * voxel_m)]])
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


def _surface_candidates(
    pts: np.ndarray,
    flags: np.ndarray,
    normals: np.ndarray,
    scene: Scene | Heightmap,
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
    guess, has_exit = cast_through(scene, p1, n1, gripper.max_opening_m + 0.01, voxel_m, K.fx)
    dt = cv2.distanceTransform(region.astype(np.uint8), cv2.DIST_L2, 5)
    dt_max = max(float(dt.max()), 1e-6)

    # Vectorised pair checks: opposite contact, region, width, friction cone.
    count.update(sampled=len(sel), no_exit=int((~has_exit).sum()))
    i_ok = np.nonzero(has_exit)[0]
    j_of, d_of = nearest(pts, guess[i_ok])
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
