"""functional: the functional point — from the tool-use clip when there is one, else the far end of
the object from the grasp points (the seed's farthest sampling). Records which path.

The far-end point is the middle of the object's far end (egomine.geometry.sampling.far_end_point,
on the object's own colours, precontact's ``object_solid``), not its extreme
pixel: the extreme sits on the outline, and for a fork between tines (bench, easy: 65 % of far-end
points inside the functional part at the extreme, 87 % at the middle).
"""

from __future__ import annotations

from egomine.engine.outcome import Outcome, ok
from egomine.mining.functional import FAR_FRAC, far_end_of

NAME = "functional"
VERSION = 4
INPUTS = ("tooluse", "precontact")
OPTIONAL_INPUTS = ("tooluse",)
PARAMS = {
    "far_frac": FAR_FRAC,  # the far end: object pixels beyond this share of the farthest distance from the grasp
}


def run(ctx) -> Outcome:
    use, pre = ctx.inputs["tooluse"], ctx.inputs["precontact"]
    if use.ok:
        # The point itself is taken in the use view by ``correspond``, once it knows it can carry it.
        return ok({"path": "tooluse", "frame": use.data["precontact_frame"], "window": "use",
                   "box": use.data["tool_box"], "target_box": use.data["target_box"]})
    point = far_end_of(pre, ctx.params.far_frac)
    return ok({"path": "farthest", "frame": pre.data["precontact_frame"], "window": "take", "point": point,
               "box": pre.data["object_box"], "tooluse_reason": use.record.reason},
              tooluse_reason=use.record.reason)
