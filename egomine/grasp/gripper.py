"""The parallel-jaw gripper as boxes in the grasp frame, and distances to them."""

from __future__ import annotations

import numpy as np

from egomine.grasp.types import Gripper


def box_dist(local: np.ndarray, boxes: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """Euclidean distance from points (N, 3) to the nearest of axis-aligned boxes; 0 inside."""
    lo = np.stack([b[0] for b in boxes])[:, None, :]
    hi = np.stack([b[1] for b in boxes])[:, None, :]
    gap = np.maximum(np.maximum(lo - local[None], local[None] - hi), 0.0)
    return np.sqrt((gap * gap).sum(-1)).min(0)


def gripper_boxes(g: Gripper, width: float, sweep: float = 0.06) -> list[tuple[np.ndarray, np.ndarray]]:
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
