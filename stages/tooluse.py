"""tooluse: in the paired tool-use clip, the held tool, its target, and the tool-use pre-contact frame.

Walks back from the tool/target contact until their box IoU drops below the threshold (seed C.2:
0.3). Items without a use narration skip here, and the ``functional`` stage falls back to farthest
sampling. The tool and target are segmented there, and the tool's point nearest the target taken, by
the ``correspond`` stage and only when the correspondence to the take view can carry that point
(egomine.mining.tooluse.use_point): the classical corresponder finds a model for 1-3 of about 30
tool-use takes a preset, and two segmentations for each of the others were 15 % of an item's CPU
(bench, wild).
"""

from __future__ import annotations

from egomine.engine.outcome import Outcome, ok, skip
from egomine.mining import dets
from egomine.mining.tooluse import find_use_contact, walk_back

NAME = "tooluse"
VERSION = 3
INPUTS = ("detect",)
PARAMS = {
    "tolerance_s": 0.5,  # the tool may meet its target this long before the narration's start
    "iou_below": 0.3,  # tool/target box IoU of the tool-use pre-contact frame (seed)
    "max_back_s": 2.0,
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
    return ok({"contact_frame": contact.frame, "precontact_frame": pre.frame, "tool_box": pre.tool_box,
               "target_box": pre.target_box, "hand_box": pre.hand_box}, frames_back=contact.frame - pre.frame)
