"""Affordance-constrained parallel-jaw grasp proposals and their evaluation in MuJoCo.

``proposals.propose_grasps`` turns a depth image, intrinsics and part masks into ranked antipodal
grasps, from the search's parts: ``types`` (intrinsics, gripper, grasp), ``pointcloud``
(back-projection, normals, support planes), ``occupancy`` (the 2.5D solid of a single view),
``candidates`` (the 3D surface search's contact pairs, for metric depth), ``outline`` (a
top-down search on the mask outline, for video pseudo-depth), ``gripper`` (the gripper's boxes)
and ``select`` (collision-checked approaches, scores, ranking). ``pose`` poses the gripper boxes
for drawing (egomine.bench.grasp_video scores the ``grasp_eval`` stage against synthetic ground truth);
``sim`` builds procedural two-part tools in MuJoCo and executes a grasp and a task primitive;
``evaluate`` runs seeded trials and reports the three success rates per mode.
"""

from egomine.grasp.pointcloud import backproject, estimate_normals
from egomine.grasp.proposals import propose_grasps
from egomine.grasp.types import Grasp, Gripper, Intrinsics

__all__ = ["Grasp", "Gripper", "Intrinsics", "backproject", "estimate_normals", "propose_grasps"]
