"""What a grasp search takes and gives: intrinsics, the gripper, a grasp, and the search modes.

All geometry is in the camera frame (OpenCV: x right, y down, z forward, metres); pixel (u, v)
has its centre at integer coordinates. Grasp frame: x = closing axis (contact 0 to contact 1),
z = approach direction (palm towards object), y = z x x; ``position`` is the contacts' midpoint.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

Mode = Literal["task", "handover", "baseline"]
Search = Literal["surface", "outline", "both"]
# The part a mode samples its contacts in: ``Grasp.part``.
PART_OF_MODE = {"task": "graspable", "handover": "functional", "baseline": "object"}


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels of the depth image, and its size."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        if self.fx <= 0 or self.fy <= 0 or self.width <= 0 or self.height <= 0:
            raise ValueError(f"Intrinsics need positive focal lengths and size, got {self}")


@dataclass(frozen=True)
class Gripper:
    """Parallel-jaw gripper as boxes (Robotiq 2F-85 defaults, metres)."""

    max_opening_m: float = 0.085
    finger_depth_m: float = 0.04
    finger_width_m: float = 0.02
    finger_thickness_m: float = 0.01
    palm_thickness_m: float = 0.02
    # How far the fingertips reach past the contacts along the approach.
    tip_margin_m: float = 0.005
    # Extra opening on each side while approaching.
    open_margin_m: float = 0.01


@dataclass
class Grasp:
    """One grasp in the camera frame; ``part`` names the region its contacts were sampled in."""

    position: np.ndarray  # (3,)
    rotation: np.ndarray  # (3, 3), columns: closing axis, y, approach
    width: float
    score: float
    contacts: np.ndarray  # (2, 3)
    part: str
    scores: dict[str, float] = field(default_factory=dict)
    pixels: np.ndarray | None = None  # (2, 2) contact pixels (u, v) as seen (outline: the edge pixels)
