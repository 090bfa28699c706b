"""Antipodal parallel-jaw grasp proposals restricted to an affordance region of a depth image.

A single view sees one side of a tool, so the object is completed as a 2.5D solid: everything
behind the visible surface, inside the object mask and above the support plane (fitted to the
non-object pixels) is occupied, and the mask's outline is extruded down to the plane as side
walls. Frames and types: ``egomine.grasp.types``.
"""

from __future__ import annotations

import numpy as np

from egomine.grasp.candidates import Candidates, surface_candidates
from egomine.grasp.occupancy import object_cloud
from egomine.grasp.outline import outline_contacts
from egomine.grasp.pointcloud import backproject_px, check_image, fit_plane, local_plane, voxel_keep
from egomine.grasp.select import select_grasps
from egomine.grasp.types import PART_OF_MODE, Grasp, Gripper, Intrinsics, Mode, Search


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
        cands = Candidates.empty()
    else:
        pts, flags, normals, scene = object_cloud(depth, K, obj, valid, region, avoid, plane, voxel_m)
        cands = surface_candidates(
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
            cands = cands.concat(Candidates.from_outline(oc))
    # Collision cloud: the background near the object coarsely, the object (with walls) finely.
    lo, hi = pts.min(0) - 0.2, pts.max(0) + 0.2
    bg = scene_pts[((scene_pts >= lo) & (scene_pts <= hi)).all(1)]
    if plane is not None:  # the plane itself is checked exactly; its noisy inliers would only add false hits
        bg = bg[bg @ plane[:3] + plane[3] > 0.004]
    scene_cloud = np.concatenate([bg[voxel_keep(bg, 0.005)], pts[voxel_keep(pts, 1.5 * voxel_m)]])
    return select_grasps(cands, K, gripper, scene_cloud, pts[flags[:, 1]], plane, mode, max_grasps, count)


