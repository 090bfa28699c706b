"""functional: the functional point — from the tool-use clip when there is one, else the point of
the object farthest from the grasp points (the seed's farthest sampling). Records which path."""

from __future__ import annotations

import numpy as np

from egomine.engine.outcome import Outcome, ok
from egomine.geometry.masks import png_to_mask
from egomine.geometry.sampling import farthest_mask_point

NAME = "functional"
VERSION = 1
INPUTS = ("tooluse", "precontact")
OPTIONAL_INPUTS = ("tooluse",)
PARAMS = {}


def run(ctx) -> Outcome:
    use, pre = ctx.inputs["tooluse"], ctx.inputs["precontact"]
    if use.ok:
        return ok({"path": "tooluse", "frame": use.data["precontact_frame"], "window": "use",
                   "point": use.data["functional_point"], "box": use.data["tool_box"]})
    mask = png_to_mask(pre.blob("object_mask"))
    point = farthest_mask_point(mask, np.asarray(pre.data["grasp_points"], np.float64))
    return ok({"path": "farthest", "frame": pre.data["precontact_frame"], "window": "take", "point": point,
               "box": pre.data["object_box"], "tooluse_reason": use.record.reason},
              tooluse_reason=use.record.reason)
