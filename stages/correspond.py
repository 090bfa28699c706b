"""correspond: the functional point carried from the tool-use pre-contact frame into the take
pre-contact frame, by correspondence inside the two object boxes (the correspond backend)."""

from __future__ import annotations

import numpy as np

from egomine.engine.outcome import Outcome, ok
from egomine.geometry.masks import png_to_mask
from egomine.geometry.sampling import snap_into_mask

NAME = "correspond"
VERSION = 1
INPUTS = ("functional", "precontact")
BACKENDS = ("correspond",)
PARAMS = {"snap_erode_px": 2}


def run(ctx) -> Outcome:
    fun, pre = ctx.inputs["functional"].data, ctx.inputs["precontact"]
    mask = png_to_mask(pre.blob("object_mask"))
    if fun["window"] == "take":
        point, method, score = fun["point"], "same_frame", 1.0
    else:
        frames = ctx.dataset.frames(ctx.item.data["video_id"])
        res = ctx.backend("correspond").match_point(frames.read(fun["frame"]), tuple(fun["box"]), tuple(fun["point"]),
                                                    frames.read(pre.data["precontact_frame"]),
                                                    tuple(pre.data["object_box"]))
        point, method, score = res.point, res.method, res.score
    snapped, moved = snap_into_mask(np.asarray([point], np.float64), mask, ctx.params.snap_erode_px)
    grasp = np.asarray(pre.data["grasp_points"], np.float64)
    dist = float(np.min(np.hypot(*(grasp - snapped[0]).T))) if len(grasp) else float("nan")
    return ok({"point": snapped[0], "raw_point": point, "method": method, "score": score, "path": fun["path"]},
              method=method, score=score, snapped=bool(moved[0]), dist_to_grasp_px=dist)
