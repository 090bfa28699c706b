"""precontact: the clearest clean view of the object before contact, the homography
contact→pre-contact, and the contact points projected into it and snapped into the object.

Candidates are frames before contact where the active hand is not in contact and neither its
track (carried through missed detections, dilated in time) nor any arm comes near the object
(egomine.mining.cleanview). Up to ``max_candidates`` of them, spread in time, get a homography
from features near the object and away from hands and arms; it must pass the limits and carry
the contact box onto a detected box there. Then pixels decide: each candidate's object region
must agree with a candidate at another moment, and the sharpest agreeing view is taken, if it
agrees with the chain of consecutive-frame estimates. Every candidate's numbers are in the
record (``candidates``). Annotated pre-contact frames (Ego4D FHO; egomine.mining.critical) are
taken first where their homography passes; ``precontact_source`` says which path was taken.
"""

from __future__ import annotations

import numpy as np

from egomine.engine.outcome import Outcome, ok, skip
from egomine.geometry.features import default_method
from egomine.geometry.homography import project_points
from egomine.geometry.masks import mask_box, mask_to_png, png_to_mask
from egomine.geometry.segmentation import object_coloured
from egomine.mining import dets
from egomine.mining.cleanview import HandNearness, choose_view, hand_track, score_views
from egomine.mining.contact import grasp_points
from egomine.mining.critical import annotated_first, annotated_precontact
from egomine.mining.plate import footprint_mask, footprint_views
from egomine.mining.precontact import (
    HomographyConfig,
    RegionFeatures,
    candidate_frames,
    homography_config,
    spread,
)
from egomine.mining.views import register_views, select_view
from egomine.types import box_area, box_iou

NAME = "precontact"
VERSION = 13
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
    "chain_step_s": 0.1,  # where too few features span the gap, H is chained through frames this far apart
    "candidate_spacing_s": 0.05,  # at least this far apart
    "views_scored": 2,  # registering stops once this many views passed (each is compared with the other)
    "agreement_separation_s": 0.05,  # a view is compared with views at least this far away in time
    "min_agreement": 0.8,  # NCC of the object region with its best partner view
    "sharpness_tolerance": 0.5,  # views at least half as sharp as the sharpest count as sharp; the nearest wins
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
    "snap_erode_px": 2,
    "min_cover_frac": 0.03,  # grasp points from the hand's cover of the object if it covers this share
    "plate": True,  # object mask from the scene the object leaves behind (egomine.mining.plate)
    "plate_min_gap_s": 0.3,  # later views start this long after contact (seconds): the tool is lifted
    "plate_views": 2,  # later views the footprint is taken against (both must register)
    "plate_region_scale": 6.0,  # features for the plate homography come from the box scaled by this
    "plate_min_diff": 18.0,  # Lab distance below which a change is noise
    "plate_min_area_ratio": 0.08,  # a footprint smaller than this share of the box is not the object
    "plate_min_box_iou": 0.5,  # the footprint's box must match the object's box
    "plate_union": True,  # the footprint-seeded mask united with the box-seeded one (bench, easy: a
    # footprint missing a cup's body cost 6 points of functional-point accuracy)
}


def _object_mask(ctx, feats: RegionFeatures, frames, cf: int, f: int, box_p, img_p, rate: float,
                 H_c_to_p: np.ndarray, box_c):
    """The object in the pre-contact frame: its footprint against later views where it has gone
    (egomine.mining.plate) as the segmenter's prior, else the segmenter prompted with the box
    alone. Returns (mask, score, source, numbers)."""
    p = ctx.params
    mask, numbers = None, {}
    if p.plate:
        # The footprint's homography wants many table features: a wider region than the take's.
        if p.plate_region_scale != p.region_scale:  # else the take's features serve (computed once)
            cfg = HomographyConfig(**{**feats.cfg.__dict__, "region_scale": p.plate_region_scale})
            feats = RegionFeatures(feats.source, frames, box_p, cfg)
        views, numbers = footprint_views(feats, frames, cf, f, box_p, box_c, H_c_to_p, seed=ctx.seed,
                                         min_gap=round(p.plate_min_gap_s * rate), k=p.plate_views,
                                         chain_step=max(1, round(p.chain_step_s * rate)))
        if len(views) >= 2:
            mask, more = footprint_mask(img_p, views, box_p, margin_px=p.hand_margin_px, min_diff=p.plate_min_diff)
            numbers.update(more)
            # A tool's box is tight: its footprint fills it. An arm crossing the box does not.
            footprint = mask_box(mask)
            numbers["plate_box_iou"] = box_iou(footprint, box_p) if footprint else 0.0
            if not (p.plate_min_area_ratio <= more["plate_area_ratio"] <= 1.0
                    and numbers["plate_box_iou"] >= p.plate_min_box_iou):
                numbers["plate_rejected_area"] = 1
                mask = None
    seg = ctx.backend("segment")
    seg.set_image(img_p)
    obj = seg.predict(box=box_p, multimask=True, mask_prior=mask)
    if mask is not None and p.plate_union:
        plain = seg.predict(box=box_p, multimask=True)
        return obj.mask | plain.mask, max(obj.score, plain.score), "plate+segmenter", numbers
    return obj.mask, obj.score, "plate" if mask is not None else "segmenter", numbers


def _register(ctx, feats, cf, box_c, cands, limit=None):
    p, rate = ctx.params, ctx.inputs["detect"].data["frame_rate"]
    return register_views(feats, cf, box_c, cands, seed=ctx.seed, local_scale=p.local_scale,
                          chain_step=max(1, round(p.chain_step_s * rate)), min_box_iou=p.min_box_iou,
                          limit=limit or p.views_scored)


def run(ctx) -> Outcome:
    p = ctx.params
    det, con = ctx.inputs["detect"].data, ctx.inputs["contact"].data
    frames, rate = dets.load_window(det, "take"), det["frame_rate"]
    cf, box_c = con["contact_frame"], tuple(con["object_box"])
    max_back = round(p.max_back_s * rate)
    source = ctx.dataset.frames(ctx.item.data["video_id"])
    track = hand_track(frames, con["side"], max_gap=round(p.track_gap_s * rate))
    # Pixel distances are given at EPIC's 456 px wide rgb_frames and scale with the frame.
    near = HandNearness(frames, track, source.size, p.hand_clearance_px * source.size[0] / 456.0,
                        dilate=round(p.track_dilate_s * rate), side=con["side"])
    annotated = annotated_precontact(ctx.item.data["take"].get("critical_frames"), cf)
    search = max([max_back] + [cf - f for f in annotated])
    strict = candidate_frames(frames, cf, con["side"], box_c, max_back=search, near=near, max_area_ratio=p.max_area_ratio)
    loose = candidate_frames(frames, cf, con["side"], box_c, max_back=search, max_area_ratio=p.max_area_ratio,
                             check_hands=False)
    if not loose:
        return skip("object_never_visible", contact_frame=cf, frames_searched=max_back)
    feats = RegionFeatures(source, frames, box_c, homography_config(p), track=track)
    spacing = max(1, round(p.candidate_spacing_s * rate))
    # Views clear of every tracked hand and arm first; where none registers (a hand waiting beside
    # a diagonal tool keeps its box on the tool's box for the whole window), views at least
    # ``near_margin_s`` before contact whatever the boxes say, where the pixels alone decide.
    fho = [c for c in annotated_first(loose, annotated, cf, max_back) if c[0] in annotated][:1]
    pool = fho + spread([c for c in strict if c[0] not in annotated], p.max_candidates, spacing)
    tried_first = len(pool)
    regs, rows = _register(ctx, feats, cf, box_c, pool)
    path = "clear_of_hands"
    if not [r for r in regs if r.view.frame not in annotated]:
        margin = round(p.near_margin_s * rate)
        pool = spread([c for c in loose if c[0] <= cf - margin and c[0] not in {q[0] for q in pool}],
                      p.max_candidates, spacing)
        more, more_rows = _register(ctx, feats, cf, box_c, pool)
        regs, rows, path = regs + more, rows + more_rows, "hand_near"
    separation = max(1, round(p.agreement_separation_s * rate))
    score_views([r.view for r in regs], {r.view.frame: feats.image(r.view.frame) for r in regs}, separation)
    if choose_view([r.view for r in regs], p.min_agreement, p.sharpness_tolerance)[0] is None:
        # The views registered so far disagree (a hand over one of them): register the rest.
        tried = {r["frame"] for r in rows}
        rest = [c for c in pool if c[0] not in tried]
        more, more_rows = _register(ctx, feats, cf, box_c, rest, limit=len(rest))
        regs, rows = regs + more, rows + more_rows
        score_views([r.view for r in regs], {r.view.frame: feats.image(r.view.frame) for r in regs}, separation)
    chosen, why, rejected, views = select_view(
        [r.view for r in regs], rows, feats, cf, box_c, annotated=annotated, seed=ctx.seed,
        min_agreement=p.min_agreement, sharpness_tolerance=p.sharpness_tolerance,
        chain_max=round(p.chain_max_s * rate), chain_links=p.chain_links,
        max_chain_disagreement_px=p.max_chain_disagreement_px)
    if chosen is None:
        reason = "views_disagree" if rejected.get("views_disagree") else "homography_rejected"
        return skip(reason, candidates=len(loose), clear_candidates=len(strict), tried=tried_first,
                    **{f"rejected_{k}": v for k, v in rejected.items()})
    f, box_p, H = chosen.frame, chosen.box, np.linalg.inv(chosen.H_to_contact)
    reg = next(r for r in regs if r.view is chosen)
    est, pa, pb = reg.estimate, reg.matches_contact, reg.matches_view  # the inlier matches, for QA
    img_p = feats.image(f)
    grasp = project_points(H, np.asarray(con["contact_points"], np.float64))
    obj_mask, obj_score, source_name, plate_numbers = _object_mask(ctx, feats, frames, cf, f, box_p, img_p, rate, H, box_c)
    if not obj_mask.any():
        return skip("empty_object_mask", precontact_frame=f, **plate_numbers)
    # Into the object's own colours: not onto table seen through a ring handle the mask filled. Kept
    # as a blob: the far-end functional point (functional, correspond) is chosen on it too.
    solid = object_coloured(img_p, obj_mask)
    # Where the fingers lie on the object at contact, seen in the clean view: the grasp (else the
    # hand's contour points projected and snapped into the object).
    snapped, moved, grasp_source, covered_px = grasp_points(
        solid, png_to_mask(ctx.inputs["contact"].blob("hand_mask")), con["hand_box"], H, grasp,
        erode_px=p.snap_erode_px, min_frac=p.min_cover_frac)
    data = {
        "precontact_frame": f, "contact_frame": cf, "H_contact_to_pre": H, "object_box": box_p,
        "grasp_points_projected": grasp, "grasp_points": snapped, "points_snapped": moved,
        "matches_contact": pa[est.inliers] if len(pa) else [], "matches_pre": pb[est.inliers] if len(pb) else [],
        "object_mask_score": obj_score, "object_mask_source": source_name,
        "precontact_source": "fho" if f in annotated else "detections", "candidates": rows,
        "grasp_source": grasp_source, "covered_px": covered_px,
        "view_choice": why, "view_path": path,
    }
    row = next(r for r in rows if r["frame"] == f)
    numbers = {k: v for k, v in row.items() if isinstance(v, int | float) and k not in ("frame", "partner")}
    numbers.update(frames_back=cf - f, candidates=len(loose), clear_candidates=len(strict), n_matches=est.n_matches, n_inliers=est.n_inliers,
                   inlier_ratio=est.inlier_ratio, reproj_error_px=est.reproj_error_px,
                   views_agreeing=sum(v.agreement is not None and v.agreement >= p.min_agreement for v in views),
                   points_snapped=int(np.sum(moved)), object_mask_area=int(obj_mask.sum()), **plate_numbers,
                   object_box_fill=float(obj_mask.sum()) / max(1.0, box_area(box_p)),
                   grasp_from_cover=int(grasp_source != "snapped_contour"),
                   annotated_candidates=sum(c[0] in annotated for c in loose), annotated_precontact=int(f in annotated),
                   **{f"rejected_{k}": v for k, v in rejected.items()})
    return ok(data, {"object_mask": mask_to_png(obj_mask), "object_solid": mask_to_png(solid)}, **numbers)
