"""Affordance-constrained parallel-jaw grasp proposals and their evaluation in MuJoCo.

``proposals`` turns a depth image, intrinsics and part masks into ranked antipodal grasps;
``sim`` builds procedural two-part tools in MuJoCo and executes a grasp and a task primitive;
``evaluate`` runs seeded trials and reports the three success rates per mode.
"""

from egomine.grasp.proposals import Grasp, Gripper, Intrinsics, backproject, estimate_normals, propose_grasps

__all__ = ["Grasp", "Gripper", "Intrinsics", "backproject", "estimate_normals", "propose_grasps"]
