"""Collision-checked approaches for candidate pairs, scored and ranked into grasps."""

from __future__ import annotations

import numpy as np

from egomine.grasp.candidates import Candidates
from egomine.grasp.gripper import box_dist, gripper_boxes
from egomine.grasp.types import PART_OF_MODE, Grasp, Gripper, Intrinsics, Mode


def _rotate(v: np.ndarray, axis: np.ndarray, ang: float) -> np.ndarray:
    """Rodrigues rotation of v about a unit axis."""
    return v * np.cos(ang) + np.cross(axis, v) * np.sin(ang) + axis * (axis @ v) * (1 - np.cos(ang))


def _project(K: Intrinsics, p: np.ndarray) -> np.ndarray:
    return np.column_stack([K.fx * p[:, 0] / p[:, 2] + K.cx, K.fy * p[:, 1] / p[:, 2] + K.cy])


def select_grasps(
    cands: Candidates,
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
    boxes = gripper_boxes(g, width)
    for ang in np.radians([0, 20, -20, 40, -40, 60, -60, 90, -90]):
        z = _rotate(z0, axis, float(ang))
        R = np.stack([axis, np.cross(z, axis), z], axis=1)
        local = (near - centre) @ R
        # Only a slab around the fingers' plane can reach the boxes; test just that.
        local = local[np.abs(local[:, 1]) < 2 * g.finger_width_m + 0.01]
        dist = box_dist(local, boxes) if len(local) else np.array([1.0])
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
            if (box_dist(la, boxes) < 0.01).any():
                continue
        return centre, R, float(min(1.0, dist.min() / 0.01)), float(max(0.0, z @ prefer))
    return None
