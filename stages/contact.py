"""contact: the contact frame of a take, the active hand, its mask and the contact points.

The contact frame is the first frame from the narration start (minus a tolerance) where the
active hand is in portable/stationary contact and overlaps its object's box, a contact state the
next frames do not keep passed over as flicker, and so an object the hand's offset does not point
into or the next frames' offsets do not keep pointing at (egomine.mining.contactframe). The object
box is the median of its detections over the frames just before (egomine.mining.dets.fused_box).
The active hand is the one with the most contact votes in the window (portable counts more than
stationary). An annotated contact frame (Ego4D FHO, egomine.mining.critical) is taken instead where
its hand meets its object; ``contact_source`` says which path was taken.
"""

from __future__ import annotations

from egomine.backends.base import predict_coarse
from egomine.engine.outcome import Outcome, ok, skip
from egomine.geometry.masks import mask_to_png
from egomine.mining import dets
from egomine.mining.contact import contact_points
from egomine.mining.contactframe import first_contact, overlap_box
from egomine.mining.critical import annotated_contact
from egomine.types import box_intersection

NAME = "contact"
VERSION = 7
INPUTS = ("detect",)
BACKENDS = ("segment",)
PARAMS = {
    "tolerance_s": 0.5,  # contact may start this many seconds before the narration's start
    "portable_weight": 2.0,
    "stationary_weight": 1.0,
    "overlap_margin_px": 4.0,  # the hand∩object box grows by this before contour points are kept
    "n_sample": 20,  # farthest-point samples on the contour (seed)
    "n_keep": 5,  # of which the nearest to the overlap centre are kept (seed)
    "min_contour_points": 3,
    # The object box: the median of its detection here and those matching it this long before (the
    # object lies still until taken; each detection jitters on its own)
    "box_fuse_s": 0.1,
    "persist_s": 0.1,  # the contact state must hold in most detected frames this long after the contact frame
    # The offset's end must lie in the contact object's box grown by this share of its longer side
    # (where the tool's detection is missing, the offset rule's nearest centre is another object's)
    "offset_tolerance": 0.5,
}


def run(ctx) -> Outcome:
    p = ctx.params
    det = ctx.inputs["detect"].data
    frames = dets.load_window(det, "take")
    start = ctx.item.data["take"]["start_frame"]
    first = start - round(p.tolerance_s * det["frame_rate"])
    search = [frames[f] for f in sorted(frames) if f >= first]
    annotated = annotated_contact(frames, ctx.item.data["take"].get("critical_frames"), p.overlap_margin_px)
    if annotated is not None:  # human-checked: the one frame searched
        search, side, votes = [annotated[0]], annotated[1], {}
    else:
        side, votes = dets.vote_active_side(search, p.portable_weight, p.stationary_weight)
    if side is None:
        return skip("no_contact_state", frames_searched=len(search), **votes)
    # A contact state that the following frames do not keep is detector flicker, not the take; an
    # annotated contact frame is human-checked and taken as it is.
    found, flickers = first_contact(search, side, persist=max(1, round(p.persist_s * det["frame_rate"])),
                                    margin_px=p.overlap_margin_px, check_flicker=annotated is None,
                                    offset_tolerance=None if annotated is not None else p.offset_tolerance)
    if found is None:
        return skip("no_contact_frame", frames_searched=len(search), side=int(side), **votes)
    d, hand, obj = found.frame, found.hand, found.object
    obj_box, boxes_fused = dets.fused_box(frames, d.frame, d.frame, obj.box, round(p.box_fuse_s * det["frame_rate"]))
    image = ctx.dataset.frames(ctx.item.data["video_id"]).read(d.frame)
    seg = ctx.backend("segment")
    seg.set_image(image)
    hand_seg = predict_coarse(seg, box=hand.box, multimask=True)  # a hand: no 3-5 px parts to keep
    if box_intersection(dets.expand_box(hand.box, p.overlap_margin_px), obj_box) is None:
        obj_box = obj.box  # the hand met the box detected here: that box is where it touches
    overlap = overlap_box(hand.box, obj_box, p.overlap_margin_px, det["size"])
    points, path, numbers = contact_points(hand_seg.mask, overlap, n_sample=p.n_sample, n_keep=p.n_keep,
                                           min_points=p.min_contour_points)
    data = {
        "contact_frame": d.frame, "side": int(side), "hand_box": hand.box, "hand_state": int(hand.state),
        "object_box": obj_box, "object_score": obj.score, "overlap_box": overlap,
        "contact_points": points, "points_path": path, "hand_mask_score": hand_seg.score,
        "contact_source": "fho" if annotated is not None else "detections",
    }
    return ok(data, {"hand_mask": mask_to_png(hand_seg.mask)}, frame_offset=d.frame - start,
              hand_mask_area=int(hand_seg.mask.sum()), points=len(points), annotated_contact=int(annotated is not None),
              flickers_skipped=flickers, boxes_fused=boxes_fused,
              **numbers, **votes)
