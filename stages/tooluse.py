"""tooluse: in the paired tool-use clip, the held tool, its target, and the tool-use pre-contact frame.

Walks back from the tool/target contact until their box IoU drops below the threshold (seed C.2:
0.3), segments both with box prompts there. Items without a use narration skip here, and the
``functional`` stage falls back to farthest sampling.
"""

from __future__ import annotations

from egomine.engine.outcome import Outcome, ok, skip
from egomine.geometry.masks import closest_point_to_mask, mask_to_png
from egomine.mining import dets
from egomine.mining.tooluse import find_use_contact, split_tool_target, walk_back

NAME = "tooluse"
VERSION = 2
INPUTS = ("detect",)
BACKENDS = ("segment",)
PARAMS = {
    "tolerance_s": 0.5,  # the tool may meet its target this long before the narration's start
    "iou_below": 0.3,  # tool/target box IoU of the tool-use pre-contact frame (seed)
    "max_back_s": 2.0,
    "erode_px": 3,  # the functional point stays this far inside the tool mask
}


def run(ctx) -> Outcome:
    use = ctx.item.data.get("use")
    if use is None:
        return skip("no_use_narration")
    p = ctx.params
    det = ctx.inputs["detect"].data
    frames = dets.load_window(det, "use")
    contact = find_use_contact(frames, use["start_frame"] - round(p.tolerance_s * det["frame_rate"]))
    if contact is None:
        return skip("no_tool_target_contact", frames_searched=len(frames))
    pre = walk_back(frames, contact, p.iou_below, round(p.max_back_s * det["frame_rate"]))
    if pre is None:
        return skip("iou_never_below_threshold", contact_frame=contact.frame, iou_below=p.iou_below)
    image = ctx.dataset.frames(ctx.item.data["video_id"]).read(pre.frame)
    seg = ctx.backend("segment")
    seg.set_image(image)
    tool = seg.predict(box=pre.tool_box)
    target = seg.predict(box=pre.target_box)
    tool_mask, target_mask = split_tool_target(tool.mask, target.mask)
    point, dist = closest_point_to_mask(tool_mask, target_mask, p.erode_px)
    if point is None:
        return skip("empty_tool_or_target_mask", tool_area=int(tool.mask.sum()), target_area=int(target.mask.sum()))
    data = {"contact_frame": contact.frame, "precontact_frame": pre.frame, "tool_box": pre.tool_box,
            "target_box": pre.target_box, "hand_box": pre.hand_box, "functional_point": point,
            "tool_mask_score": tool.score, "target_mask_score": target.score}
    return ok(data, {"tool_mask": mask_to_png(tool_mask), "target_mask": mask_to_png(target_mask)},
              frames_back=contact.frame - pre.frame, point_to_target_px=dist,
              tool_area=int(tool_mask.sum()), target_area=int(target_mask.sum()))
