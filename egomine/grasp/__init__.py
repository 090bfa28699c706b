"""Affordance-constrained parallel-jaw grasp proposals and their evaluation in MuJoCo.

``proposals`` turns a depth image, intrinsics and part masks into ranked antipodal grasps (a 3D
surface search for metric depth; ``outline``, a top-down search on the mask outline for video
pseudo-depth); ``pose`` poses the gripper boxes for drawing; ``video_eval`` scores the
``grasp_eval`` stage against synthetic ground truth;
``sim`` builds procedural two-part tools in MuJoCo and executes a grasp and a task primitive;
``evaluate`` runs seeded trials and reports the three success rates per mode.
"""

from egomine.grasp.pointcloud import backproject, estimate_normals
from egomine.grasp.proposals import propose_grasps
from egomine.grasp.types import Grasp, Gripper, Intrinsics

__all__ = ["Grasp", "Gripper", "Intrinsics", "backproject", "estimate_normals", "propose_grasps"]
