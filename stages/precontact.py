"""precontact: the clearest clean view of the object before contact, the homography contact→pre-contact,
and the contact points projected into it and snapped into the object.

Candidates are frames before contact where the active hand is not in contact and neither its track
(carried through missed detections, dilated in time) nor any arm comes near the object
(egomine.mining.cleanview). Views spread in time get a homography from features near the object and away
from hands and arms, checked against the limits and the box detected there; then pixels decide: the
sharpest view whose object region agrees with a view at another moment, if a chain of estimates agrees
(egomine.mining.views). Annotated pre-contact frames (Ego4D FHO) come first where they register. The
object box is the median of the carried contact box and the boxes detected around the view
(egomine.mining.dets.fused_box); the object mask is its footprint against later views, else the
segmenter's (egomine.mining.plate), with the handle it missed toward the grasp joined where a bar
runs there (egomine.mining.reach; tools along an axis); the grasp points are where the fingers cover
it, never in a hole the object's colours enclose (egomine.mining.contact). Every candidate's numbers
are in the record (``candidates``)."""

from __future__ import annotations

import numpy as np

from egomine.engine.outcome import Outcome, ok, skip
from egomine.geometry.features import default_method
from egomine.geometry.homography import project_points
from egomine.geometry.masks import mask_to_png, png_to_mask
from egomine.mining import dets
from egomine.mining.contact import grasp_on_object
from egomine.mining.plate import object_mask, plate_config
from egomine.mining.prerecord import no_view_numbers, precontact_record
from egomine.mining.reach import reach_handle
from egomine.mining.views import no_view_reason, search_precontact

NAME = "precontact"
VERSION = 22  # 21: the missed handle's bar joined (egomine.mining.reach); 22: its sizes scale with the frame
INPUTS = ("detect", "contact")
BACKENDS = ("segment",)
PARAMS = {
    "max_back_s": 2.0,  # how far before contact to look, seconds
    "max_area_ratio": 1.6,  # candidate box area within [1/r, r] of the contact box
    "hand_clearance_px": 3.0,  # no hand box (or its arm) may come this close to the object box
    "track_gap_s": 0.25,  # a missed hand detection is filled from detections this near in time
    "track_dilate_s": 0.02,  # a frame this near in time to one with a hand near the object is not clean
    "max_candidates": 6,  # views nearest to contact scored, spread in time, whatever the hand boxes say
    "near_margin_s": 0.1,  # views with a hand box near the object are taken at least this long before contact
    # Where no view clear of hands registers, take one near them (false: skip the take). Bench, seed 1
    # and 7, 50 a preset: 12 of the 20 samples taken so were not clean views (hand on the tool), 7 of
    # those 12 right by IoU. Off: wild yield 94 -> 84 and 90 -> 84 %, clean views 87 -> 93 and 91 -> 95 %;
    # hard yield 98 -> 90 and 96 -> 80 %, clean views 94 -> 100 and 92 -> 100 %; easy unchanged.
    "hand_near_views": True,
    "chain_step_s": 0.1,  # where too few features span the gap, H is chained through frames this far apart
    "candidate_spacing_s": 0.05,  # at least this far apart
    "views_scored": 2,  # registering stops once this many views passed (each is compared with the other)
    "agreement_separation_s": 0.05,  # a view is compared with views at least this far away in time
    "min_agreement": 0.8,  # NCC of the object region with its best partner view
    "sharpness_tolerance": 0.5,  # views at least half as sharp as the sharpest count as sharp; the nearest wins
    # ... or the farthest from contact (the reaching hand farther from the tool). Bench, seed 1 and 7,
    # 50 a preset, on: clean views wild 87 -> 92 and 91 -> 95 %, hard 94 -> 94 and 92 -> 94 %; grasp
    # points in the part wild 79 -> 77 and 74 -> 82 %; quality AUC wild 0.933 -> 0.894 and 0.842 ->
    # 0.867, hard 0.875 -> 0.832 and 0.986 -> 0.918.
    "earliest_view": False,
    "features": default_method(),  # surf when the installed OpenCV has it, else sift; or orb
    "ratio": 0.75,
    "estimator": "magsac",  # ransac | magsac | pycolmap
    "threshold_px": 3.0,
    "local_scale": 3.0,  # H re-fitted on the matches within the box scaled by this, if enough (0: off)
    "region_scale": 8.0,  # features come from the object box scaled by this, minus hands (bench: 3 starves blurred frames)
    "hand_margin_px": 6.0,
    "min_inliers": 15,
    "min_inlier_ratio": 0.25,
    "max_reproj_px": 3.0,
    "max_scale_change": 2.0,
    "min_box_iou": 0.5,  # contact box carried by H must meet the candidate box
    "chain_max_s": 1.0,  # cross-check against a chain of estimates up to this gap (seconds)
    "chain_links": 2,  # the chain has at most this many links, evenly spaced (bench: 4 is no better)
    "max_chain_disagreement_px": 4.0,
    # A view's object box: the median of the carried contact box and the boxes detected this near in time
    "box_fuse_s": 0.1,
    "snap_erode_px": 2,
    # Grasp points moved to the deepest object pixel this near: the middle of a 3-5 px handle, not its
    # blurred edge (bench, grasp points in the graspable part: hard 86.8 -> 89.6, wild 71.9 -> 74.1 %)
    "grasp_centre_px": 2,
    # ... and not in holes the object's own colours enclose (egomine.mining.contact.grip_region; its
    # colours from pixels this far (Lab) from the surroundings' main colours; 0: off): a cup handle's
    # hole (bench, grasp points in the graspable part: wild 72.6 -> 73.5 %, easy 98.8 -> 99.2, hard
    # unchanged; all its holes' pixels, not only enclosed ones: wild 74.8, but a knife whose handle
    # is coloured like the table lost its points)
    "grip_clear_tau": 10.0,
    "min_cover_frac": 0.03,  # grasp points from the hand's cover of the object if it covers this share
    # Lab distance a bar's centre keeps from the table on both sides of it, followed from the object
    # mask toward the box corner the hand took (egomine.mining.reach; 0: off).
    "reach_bar_tau": 7.0,
    # Object mask seeded by the footprint the object leaves (egomine.mining.plate); off: 0.21 of 0.47 CPU-s
    "plate": False,  # per interaction on wild, no sample median moved on easy or wild (hard: 1 of 50 worse)
    # Later views start this long after contact (seconds): the tool has left its place. At 0.3 s it
    # was still lifting and the footprint held part of it. Footprint IoU with the true tool, median
    # over the takes with one, seed 1, 50 a preset, exposure drift taken out (scene_difference):
    # wild 0.23 -> 0.51, hard 0.24 -> 0.49, easy 0.25 -> 0.67.
    "plate_min_gap_s": 0.7,
    "plate_views": 2,  # later views the footprint is taken against (both must register)
    "plate_region_scale": 6.0,  # features for the plate homography come from the box scaled by this
    "plate_min_diff": 18.0,  # Lab distance below which a change is noise
    "plate_min_area_ratio": 0.08,  # a footprint smaller than this share of the box is not the object
    "plate_min_box_iou": 0.5,  # the footprint's box must match the object's box
    "plate_union": True,  # the footprint-seeded mask united with the box-seeded one (bench, easy: a
    # footprint missing a cup's body cost 6 points of functional-point accuracy)
}


def run(ctx) -> Outcome:
    p = ctx.params
    det, con = ctx.inputs["detect"].data, ctx.inputs["contact"].data
    frames, rate = dets.load_window(det, "take"), det["frame_rate"]
    cf = con["contact_frame"]
    # 1. The clearest clean view before contact, registered to the contact frame.
    sv = search_precontact(frames, ctx.dataset.frames(ctx.item.data["video_id"]), con,
                           ctx.item.data["take"].get("critical_frames"), p, rate, ctx.seed)
    if sv.found is None:
        return skip("object_never_visible", contact_frame=cf, frames_searched=sv.max_back)
    if sv.found.chosen is None:
        return skip(no_view_reason(sv.found, p.hand_near_views), **no_view_numbers(sv))
    f, box_p, H = sv.found.chosen.frame, sv.found.chosen.box, np.linalg.inv(sv.found.chosen.H_to_contact)
    img_p = sv.feats.image(f)
    # 2. The object there: its footprint against later views, else the segmenter's mask in its box.
    obj_mask, obj_score, source_name, plate_numbers = object_mask(
        ctx.backend("segment"), sv.feats, cf, f, box_p, tuple(con["object_box"]), img_p, H,
        plate_config(p, rate, sv.search.chain_step), ctx.seed)
    if not obj_mask.any():
        return skip("empty_object_mask", precontact_frame=f, **plate_numbers)
    # 3. Where the fingers lie on the object at contact, seen here: the grasp (else contour points snapped
    # in), on the mask with the handle it missed toward them joined (tools along an axis).
    grasp = project_points(H, np.asarray(con["contact_points"], np.float64))
    along = ctx.item.data.get("parts") == "along"
    reach = reach_handle(img_p, obj_mask, box_p, grasp, tau=p.reach_bar_tau if along else 0.0)
    obj_mask = reach.mask
    g = grasp_on_object(img_p, obj_mask, png_to_mask(ctx.inputs["contact"].blob("hand_mask")), con["hand_box"], H,
                        grasp, clear_tau=p.grip_clear_tau, erode_px=p.snap_erode_px, min_frac=p.min_cover_frac,
                        centre_px=p.grasp_centre_px)
    # 4. The record: the view, the object and the grasp, with every candidate's numbers.
    data, numbers = precontact_record(sv, cf, H, obj_mask, obj_score, source_name, plate_numbers, grasp, g,
                                      reach, p.min_agreement, ctx.seed)
    return ok(data, {"object_mask": mask_to_png(obj_mask), "object_solid": mask_to_png(g.solid)}, **numbers)
