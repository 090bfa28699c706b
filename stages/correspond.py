"""correspond: the functional point carried from the tool-use pre-contact frame into the take
pre-contact frame, by correspondence inside the two object boxes (the correspond backend), checked
and moved onto the part by egomine.mining.functional.

The point in the use view (the tool's point nearest its target, on both segmented, seed C.2) is taken
only when the correspondence has image evidence to carry it (egomine.mining.tooluse.use_point); its
masks are stored here for the QA recording.

A match without image evidence (the backend's box position, ``BOX_POSITION``) is replaced by the far
end, as the functional stage's fallback: on a thin or blurred tool the classical backend finds a model
for 1-3 of about 30 takes a preset, and the box position then lands off the tool where it has turned
(bench, functional point in the part on the tool-use path: far end 16/17, 22/25, 17/19 against box
position 14/17, 19/25, 14/19 on easy, hard, wild). The bench reports these takes apart from the matched ones."""

from __future__ import annotations

import numpy as np

from egomine.backends.base import BOX_POSITION, correspondence_of
from egomine.engine.outcome import Outcome, ok, skip
from egomine.geometry.masks import mask_to_png, png_to_mask
from egomine.geometry.sampling import snap_into_mask
from egomine.mining.functional import (
    FAR_FRAC,
    far_end_method,
    far_end_of,
    inset_toward,
    is_far_end,
    too_near_grasp,
)
from egomine.mining.tooluse import use_point

NAME = "correspond"
VERSION = 9
INPUTS = ("functional", "precontact")
BACKENDS = ("correspond", "segment")
PARAMS = {
    "snap_erode_px": 2,
    "inset_frac": 0.1,  # a matched point moves this fraction of the way toward the mean grasp point
    "min_separation_frac": 0.5,  # a match nearer the grasp points than this share of the farthest
    # object point's distance is replaced by the far-end point
    "far_frac": FAR_FRAC,  # the far end, as in the functional stage
    "box_position": False,  # keep a match without image evidence (the box position) instead of the far end
    "erode_px": 3,  # the use view's point stays this far inside the tool mask
}


def run(ctx) -> Outcome:
    fun, pre = ctx.inputs["functional"].data, ctx.inputs["precontact"]
    mask = png_to_mask(pre.blob("object_mask"))
    grasp = np.asarray(pre.data["grasp_points"], np.float64)
    blobs, extra = {}, {}
    if fun["window"] == "take":
        point, method, score = fun["point"], "same_frame", 1.0
    else:
        point, method, score, blobs, extra = _carried_use_point(ctx, fun, pre.data, need=not len(grasp))
    if point is None and not len(grasp):
        return skip("no_use_point", method=method)
    if point is None or (len(grasp) and method == BOX_POSITION and not ctx.params.box_position):
        point, method, score = far_end_of(pre, ctx.params.far_frac), far_end_method("unmatched", method), score
    elif method != "same_frame" and len(grasp) and too_near_grasp(point, grasp, mask, ctx.params.min_separation_frac):
        # A cross-clip match near the grasp points contradicts the tool's layout: the same far-end
        # point as the functional stage's fallback (the middle of the far end) instead.
        point, method, score = far_end_of(pre, ctx.params.far_frac), far_end_method("guard", method), min(score, 0.5)
    # A matched point sits on the functional part's outline: moved in toward the grasp points. A
    # far-end point (take frame, or the guard's) is already inside.
    inset = np.asarray(point, np.float64)
    if len(grasp) and method != "same_frame" and not is_far_end(method):
        inset = inset_toward(inset, grasp, ctx.params.inset_frac)
    snapped, moved = snap_into_mask(inset[None], mask, ctx.params.snap_erode_px)
    dist = float(np.min(np.hypot(*(grasp - snapped[0]).T))) if len(grasp) else float("nan")
    return ok({"point": snapped[0], "raw_point": point, "method": method, "score": score, "path": fun["path"],
               **extra}, blobs, method=method, score=score, snapped=bool(moved[0]), dist_to_grasp_px=dist)


def _carried_use_point(ctx, fun: dict, pre: dict, need: bool):
    """The use view's point carried into the take view: (point or None, method, score, blobs, data).
    The tool and target are segmented in the use view only when the correspondence has image
    evidence, or when its box position is wanted (``box_position``, or ``need``: no far end to fall
    back on); None: nothing to carry (the far end stands in)."""
    frames = ctx.dataset.frames(ctx.item.data["video_id"])
    use_image = frames.read(fun["frame"])
    corr = correspondence_of(ctx.backend("correspond"), use_image, tuple(fun["box"]), frames.read(pre["precontact_frame"]),
                             tuple(pre["object_box"]))
    if not (corr.evidence or ctx.params.box_position or need):
        return None, BOX_POSITION, corr.score, {}, {}
    found = use_point(ctx.backend("segment"), use_image, tuple(fun["box"]), tuple(fun["target_box"]), ctx.params.erode_px)
    blobs = {"tool_mask": mask_to_png(found.tool_mask), "target_mask": mask_to_png(found.target_mask)}
    data = {"use_point": found.point, "point_to_target_px": found.point_to_target_px,
            "tool_mask_score": found.tool_score, "target_mask_score": found.target_score}
    if found.point is None:
        return None, "no_use_mask", corr.score, blobs, data
    res = corr.map(found.point)
    return res.point, res.method, res.score, blobs, data

