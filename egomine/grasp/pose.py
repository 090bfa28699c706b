"""A grasp's gripper as posed boxes, for drawing (the QA recording) rather than for collision checks."""

from __future__ import annotations

import numpy as np

from egomine.grasp.gripper import gripper_boxes
from egomine.grasp.types import Gripper


def quat_xyzw(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a rotation matrix (Shepperd's method: stable for every angle)."""
    R = np.asarray(R, np.float64)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, s / 4]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0, 0.0, 0.0, (R[k, j] - R[j, k]) / s]
        q[i], q[j], q[k] = s / 4, (R[j, i] + R[i, j]) / s, (R[k, i] + R[i, k]) / s
    q = np.asarray(q)
    return q / np.linalg.norm(q)


def gripper_boxes_3d(
    position: np.ndarray, rotation: np.ndarray, width: float, gripper: Gripper = Gripper()
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centres (3, 3), half sizes (3, 3) and quaternions xyzw (3, 4) of both fingers and the palm, opened
    for ``width``, in the frame ``position`` and ``rotation`` are given in."""
    boxes = gripper_boxes(gripper, width, sweep=0.0)
    R, p = np.asarray(rotation, np.float64), np.asarray(position, np.float64)
    centres = np.stack([p + R @ ((lo + hi) / 2) for lo, hi in boxes])
    half = np.stack([(hi - lo) / 2 for lo, hi in boxes])
    return centres, half, np.tile(quat_xyzw(R), (len(boxes), 1))
