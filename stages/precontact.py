"""precontact: the last clean view of the object before contact, the homography contact→pre-contact,
and the contact points projected into it and snapped into the object.

Walks back from the contact frame to frames where the active hand is not in contact and an
object box of similar area is free of hands; the homography from features outside hands, near
the object, must pass the limits, carry the contact box onto the candidate box, and agree with
the chain of consecutive-frame estimates. Every rejection is counted in the numbers. Annotated
pre-contact frames (Ego4D FHO ``pre_frame``, ``pre_15``...; egomine.mining.critical) are tried
first, wherever they lie; ``precontact_source`` says whether the frame taken is one of them.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from egomine.engine.outcome import Outcome, ok, skip
from egomine.geometry.features import default_method
from egomine.geometry.homography import check_homography, project_points
from egomine.geometry.masks import mask_box, mask_to_png
from egomine.geometry.sampling import snap_into_mask
from egomine.geometry.segmentation import object_coloured
from egomine.mining import dets
from egomine.mining.critical import annotated_first, annotated_precontact
from egomine.mining.plate import change_mask, plate_frames
from egomine.mining.precontact import (
    HomographyConfig,
    RegionFeatures,
    box_match_iou,
    candidate_frames,
    chain_disagreement_px,
    chain_frames,
    homography_config,
)
from egomine.types import box_iou

NAME = "precontact"
VERSION = 12
INPUTS = ("detect", "contact")
BACKENDS = ("segment",)
PARAMS = {
    "max_back_s": 2.0,  # how far before contact to look, seconds
    "max_area_ratio": 1.6,  # candidate box area within [1/r, r] of the contact box
    "hand_clearance_px": 3.0,  # no hand box may come this close to the candidate object box
    "max_candidates": 6,  # candidates tried, nearest first
    "features": default_method(),  # surf when the installed OpenCV has it, else sift; or orb
    "ratio": 0.75,
    "estimator": "magsac",  # ransac | magsac | pycolmap
    "threshold_px": 3.0,
    "region_scale": 8.0,  # features come from the object box scaled by this, minus hands (bench: 3 starves blurred frames)
    "hand_margin_px": 6.0,
    "min_inliers": 15,
    "min_inlier_ratio": 0.25,
    "max_reproj_px": 3.0,
    "max_scale_change": 2.0,
    "min_box_iou": 0.5,  # contact box carried by H must meet the candidate box
    "chain_max_frames": 60,  # cross-check against a chain of estimates up to this gap
    "chain_links": 2,  # the chain has at most this many links, evenly spaced (bench: 4 is no better)
    "max_chain_disagreement_px": 4.0,
    "snap_erode_px": 2,
    "plate": True,  # object mask from the scene the object leaves behind (egomine.mining.plate)
    "plate_min_gap_frames": 10,  # the plate frame is at least this long after contact
    "plate_max_tries": 2,
    "plate_region_scale": 6.0,  # features for the plate homography come from the box scaled by this
    "plate_min_diff": 18.0,  # Lab distance below which a change is noise
    "plate_min_area_ratio": 0.08,  # a footprint smaller than this share of the box is not the object
    "plate_min_box_iou": 0.7,  # the footprint's box must match the object's box
    "plate_union": True,  # the footprint-seeded mask united with the box-seeded one (bench, easy: a
    # footprint missing a cup's body cost 6 points of functional-point accuracy)
}


def _object_mask(ctx, feats: RegionFeatures, frames, cf: int, f: int, box_p, img_p):
    """The object in the pre-contact frame: its footprint against a later frame where it has gone
    (see egomine.mining.plate), else the segmenter prompted with the box. Returns
    (mask, score, source, numbers)."""
    p = ctx.params
    numbers: dict = {}
    mask = None
    if p.plate:
        # The footprint's homography wants many table features: a wider region than the take's.
        cfg = HomographyConfig(**{**feats.cfg.__dict__, "region_scale": p.plate_region_scale})
        feats = RegionFeatures(feats.source, frames, box_p, cfg)
        for g in plate_frames(frames, cf, box_p, min_gap=p.plate_min_gap_frames,
                              clearance_px=p.hand_clearance_px, max_object_iou=0.3)[: p.plate_max_tries]:
            est, _, _ = feats.homography(f, g, ctx.seed)
            reason, hnums = check_homography(est, box_p, feats.cfg.limits)
            if reason is not None:
                numbers[f"plate_rejected_{reason}"] = numbers.get(f"plate_rejected_{reason}", 0) + 1
                continue
            mask, numbers_g = change_mask(img_p, feats.image(g), est.H, box_p, margin_px=p.hand_margin_px,
                                          min_diff=p.plate_min_diff)
            numbers.update(numbers_g, plate_frame=g)
            # A tool's box is tight: its footprint fills it. An arm crossing the box does not.
            footprint = mask_box(mask)
            numbers["plate_box_iou"] = box_iou(footprint, box_p) if footprint else 0.0
            if (p.plate_min_area_ratio <= numbers_g["plate_area_ratio"] <= 1.0
                    and numbers["plate_box_iou"] >= p.plate_min_box_iou):
                break
            numbers["plate_rejected_area"] = numbers.get("plate_rejected_area", 0) + 1
        else:
            mask = None
    seg = ctx.backend("segment")
    seg.set_image(img_p)
    obj = seg.predict(box=box_p, multimask=True, mask_prior=mask)
    if mask is not None and p.plate_union:
        plain = seg.predict(box=box_p, multimask=True)
        return obj.mask | plain.mask, max(obj.score, plain.score), "plate+segmenter", numbers
    return obj.mask, obj.score, "plate" if mask is not None else "segmenter", numbers


def run(ctx) -> Outcome:
    p = ctx.params
    det, con = ctx.inputs["detect"].data, ctx.inputs["contact"].data
    frames = dets.load_window(det, "take")
    cf, box_c = con["contact_frame"], tuple(con["object_box"])
    max_back = round(p.max_back_s * det["frame_rate"])
    annotated = annotated_precontact(ctx.item.data["take"].get("critical_frames"), cf)
    cands = candidate_frames(frames, cf, con["side"], box_c, max_back=max([max_back] + [cf - f for f in annotated]),
                             max_area_ratio=p.max_area_ratio, hand_clearance_px=p.hand_clearance_px)
    cands = annotated_first(cands, annotated, cf, max_back)
    if not cands:
        return skip("object_never_visible", contact_frame=cf, frames_searched=round(p.max_back_s * det["frame_rate"]))
    feats = RegionFeatures(ctx.dataset.frames(ctx.item.data["video_id"]), frames, box_c, homography_config(p))
    rejected: Counter = Counter()
    last: dict = {}
    for f, box_p in cands[: p.max_candidates]:
        est, pa, pb = feats.homography(cf, f, ctx.seed)
        reason, numbers = check_homography(est, box_c, feats.cfg.limits)
        last = {"candidate_frame": f, **numbers}
        if reason is None:
            iou = box_match_iou(est.H, box_c, box_p)
            last["box_match_iou"] = iou
            if iou < p.min_box_iou:
                reason = "object_moved"
        if reason is None and cf - f <= p.chain_max_frames:
            H_chain = feats.chain(chain_frames(cf, f, p.chain_links), ctx.seed)
            last["chain_disagreement_px"] = chain_disagreement_px(est.H, H_chain, box_c)
            if last["chain_disagreement_px"] > p.max_chain_disagreement_px:
                reason = "chain_disagreement"
        if reason is None:
            break
        rejected[reason] += 1
    else:
        # The reason of the nearest candidate is the one a reviewer wants to see first.
        return skip("homography_rejected", candidates=len(cands), tried=sum(rejected.values()),
                    **{f"rejected_{k}": v for k, v in rejected.items()}, **last)
    img_p = feats.image(f)
    grasp = project_points(est.H, np.asarray(con["contact_points"], np.float64))
    obj_mask, obj_score, source, plate_numbers = _object_mask(ctx, feats, frames, cf, f, box_p, img_p)
    if not obj_mask.any():
        return skip("empty_object_mask", precontact_frame=f, **plate_numbers)
    # Into the object's own colours: not onto table seen through a ring handle the mask filled. Kept
    # as a blob: the far-end functional point (functional, correspond) is chosen on it too.
    solid = object_coloured(img_p, obj_mask)
    snapped, moved = snap_into_mask(grasp, solid, p.snap_erode_px)
    data = {
        "precontact_frame": f, "contact_frame": cf, "H_contact_to_pre": est.H, "object_box": box_p,
        "grasp_points_projected": grasp, "grasp_points": snapped, "points_snapped": moved,
        "matches_contact": pa[est.inliers] if len(pa) else [], "matches_pre": pb[est.inliers] if len(pb) else [],
        "object_mask_score": obj_score, "object_mask_source": source,
        "precontact_source": "fho" if f in annotated else "detections",
    }
    numbers = {k: v for k, v in last.items() if k != "candidate_frame"}
    numbers.update(frames_back=cf - f, candidates=len(cands), n_matches=est.n_matches, n_inliers=est.n_inliers,
                   inlier_ratio=est.inlier_ratio, reproj_error_px=est.reproj_error_px,
                   points_snapped=int(np.sum(moved)), object_mask_area=int(obj_mask.sum()), **plate_numbers,
                   annotated_candidates=sum(c[0] in annotated for c in cands), annotated_precontact=int(f in annotated),
                   **{f"rejected_{k}": v for k, v in rejected.items()})
    return ok(data, {"object_mask": mask_to_png(obj_mask), "object_solid": mask_to_png(solid)}, **numbers)
