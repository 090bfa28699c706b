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

from collections import Counter

import numpy as np

from egomine.engine.outcome import Outcome, ok, skip
from egomine.geometry.features import default_method
from egomine.geometry.homography import check_homography, project_points
from egomine.geometry.masks import mask_box, mask_to_png, png_to_mask
from egomine.geometry.sampling import snap_into_mask
from egomine.geometry.segmentation import object_coloured
from egomine.mining import dets
from egomine.mining.cleanview import (
    HandNearness,
    ViewCandidate,
    choose_view,
    hand_track,
    score_views,
)
from egomine.mining.contact import grasp_from_cover
from egomine.mining.critical import annotated_first, annotated_precontact
from egomine.mining.plate import footprint_mask, later_frames
from egomine.mining.precontact import (
    HomographyConfig,
    RegionFeatures,
    box_match_iou,
    candidate_frames,
    chain_disagreement_px,
    chain_frames,
    homography_config,
    projected_box,
    spread,
)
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
    (egomine.mining.plate.footprint_mask) as the segmenter's prior, else the segmenter prompted with
    the box alone. Returns (mask, score, source, numbers)."""
    p = ctx.params
    numbers: dict = {}
    mask = None
    if p.plate:
        # The footprint's homography wants many table features: a wider region than the take's.
        if p.plate_region_scale != p.region_scale:  # else the take's features serve (computed once)
            cfg = HomographyConfig(**{**feats.cfg.__dict__, "region_scale": p.plate_region_scale})
            feats = RegionFeatures(feats.source, frames, box_p, cfg)
        views = []
        step = max(1, round(p.chain_step_s * rate))
        for g in later_frames(frames, cf, round(p.plate_min_gap_s * rate), p.plate_views):
            est, _, _ = feats.homography(f, g, ctx.seed)
            reason, _ = check_homography(est, box_p, feats.cfg.limits)
            H_pg = est.H
            if reason in STARVED:  # pre -> contact (known), then contact -> g through neighbours
                H_cg, _ = feats.checked_chain(list(range(cf, g, step)) + [g], ctx.seed, box_c)
                if H_cg is not None:
                    H_pg, reason = H_cg @ np.linalg.inv(H_c_to_p), None
                    numbers["plate_chained"] = numbers.get("plate_chained", 0) + 1
            if reason is not None:
                numbers[f"plate_rejected_{reason}"] = numbers.get(f"plate_rejected_{reason}", 0) + 1
            else:
                views.append((feats.image(g), H_pg))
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


STARVED = ("too_few_matches", "too_few_inliers", "low_inlier_ratio")


def _views(ctx, feats: RegionFeatures, frames, cf: int, box_c, cands,
           limit: int | None = None) -> tuple[list[ViewCandidate], list[dict]]:
    """Homographies contact -> each candidate, checked; (passing views, every candidate's numbers)."""
    p = ctx.params
    views, rows = [], []
    step = max(1, round(p.chain_step_s * ctx.inputs["detect"].data["frame_rate"]))
    for f, box_f in cands:
        est, _, _, fit = feats.homography_near(cf, f, ctx.seed, box_c, p.local_scale)
        reason, numbers = check_homography(est, box_c, feats.cfg.limits)
        H = est.H
        if reason in STARVED and cf - f > step:
            # Too few features shared across the gap: through neighbours, which share many.
            links = list(range(cf, f, -step)) + [f]
            H_chain, numbers_c = feats.checked_chain(links, ctx.seed, box_c)
            if H_chain is not None:
                H, reason, numbers, fit = H_chain, None, numbers_c, "chain"
        row = {"frame": f, "fit": fit, **{k: numbers[k] for k in ("n_inliers", "inlier_ratio", "reproj_error_px") if k in numbers}}
        if reason is None:
            carried = projected_box(H, box_c)
            if box_f != box_c:  # a detected box there: the carried contact box must meet it
                row["box_match_iou"] = box_match_iou(H, box_c, box_f)
                if row["box_match_iou"] < p.min_box_iou:
                    reason = "object_moved"
            # The contact box carried here covers the whole object even where the box detected here is
            # cut or jittered; a detected box that matches it is a second estimate of the same box.
            box_v = tuple((a + b) / 2 for a, b in zip(carried, box_f, strict=True)) if box_f != box_c else carried
        row["rejected"] = reason
        rows.append(row)
        if reason is None:
            views.append(ViewCandidate(f, tuple(float(v) for v in box_v), np.linalg.inv(H)))
            if len(views) >= (limit or p.views_scored):  # enough to compare; nearer views come first
                break
    return views, rows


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
    views, rows = _views(ctx, feats, frames, cf, box_c, pool)
    path = "clear_of_hands"
    if not [v for v in views if v.frame not in annotated]:
        margin = round(p.near_margin_s * rate)
        extra = spread([c for c in loose if c[0] <= cf - margin and c[0] not in {q[0] for q in pool}],
                       p.max_candidates, spacing)
        more_views, more_rows = _views(ctx, feats, frames, cf, box_c, extra)
        views, rows, path = views + more_views, rows + more_rows, "hand_near"
    separation = max(1, round(p.agreement_separation_s * rate))
    score_views(views, {v.frame: feats.image(v.frame) for v in views}, separation)
    if choose_view(views, p.min_agreement, p.sharpness_tolerance)[0] is None:
        # The views registered so far disagree (a hand over one of them): register the rest.
        tried = {r["frame"] for r in rows}
        rest = [c for c in (pool if path == "clear_of_hands" else extra) if c[0] not in tried]
        more_views, more_rows = _views(ctx, feats, frames, cf, box_c, rest, limit=len(rest))
        views, rows = views + more_views, rows + more_rows
        score_views(views, {v.frame: feats.image(v.frame) for v in views}, separation)
    rejected = Counter(r["rejected"] for r in rows if r["rejected"])
    chosen = None
    while views:
        fho = [v for v in views if v.frame in annotated]
        chosen, why = (fho[0], "annotated") if fho else choose_view(views, p.min_agreement, p.sharpness_tolerance)
        if chosen is None:
            rejected[why] += 1
            break
        row = next(r for r in rows if r["frame"] == chosen.frame)
        if cf - chosen.frame <= round(p.chain_max_s * rate):
            H_chain = feats.chain(chain_frames(cf, chosen.frame, p.chain_links), ctx.seed)
            row["chain_disagreement_px"] = chain_disagreement_px(np.linalg.inv(chosen.H_to_contact), H_chain, box_c)
            if row["chain_disagreement_px"] > p.max_chain_disagreement_px:
                row["rejected"] = "chain_disagreement"
                rejected["chain_disagreement"] += 1
                views.remove(chosen)
                chosen = None
                continue
        break
    for v in views:
        row = next(r for r in rows if r["frame"] == v.frame)
        row.update(sharpness=round(v.sharpness, 2), agreement=None if v.agreement is None else round(v.agreement, 4),
                   partner=v.partner)
    if chosen is None:
        reason = "views_disagree" if rejected.get("views_disagree") else "homography_rejected"
        return skip(reason, candidates=len(loose), clear_candidates=len(strict), tried=len(pool),
                    **{f"rejected_{k}": v for k, v in rejected.items()})
    f, box_p, H = chosen.frame, chosen.box, np.linalg.inv(chosen.H_to_contact)
    est, pa, pb, _ = feats.homography_near(cf, f, ctx.seed, box_c, p.local_scale)  # the inlier matches for QA
    img_p = feats.image(f)
    grasp = project_points(H, np.asarray(con["contact_points"], np.float64))
    obj_mask, obj_score, source_name, plate_numbers = _object_mask(ctx, feats, frames, cf, f, box_p, img_p, rate, H, box_c)
    if not obj_mask.any():
        return skip("empty_object_mask", precontact_frame=f, **plate_numbers)
    # Into the object's own colours: not onto table seen through a ring handle the mask filled. Kept
    # as a blob: the far-end functional point (functional, correspond) is chosen on it too.
    solid = object_coloured(img_p, obj_mask)
    snapped, moved = snap_into_mask(grasp, solid, p.snap_erode_px)
    # Where the hand lies on the object at contact, seen in the clean view: the grasp. Points spread
    # over it are distinct and inside the object even on a 3 px handle, where snapping the contour
    # points sends them all to one pixel.
    from_cover, grasp_source, covered_px = grasp_from_cover(
        solid, png_to_mask(ctx.inputs["contact"].blob("hand_mask")), con["hand_box"], H, grasp,
        erode_px=p.snap_erode_px, min_frac=p.min_cover_frac)
    if from_cover is not None:
        snapped, moved = from_cover, np.ones(len(from_cover), bool)
    else:
        grasp_source = "snapped_contour"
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
                   grasp_from_cover=int(from_cover is not None),
                   annotated_candidates=sum(c[0] in annotated for c in loose), annotated_precontact=int(f in annotated),
                   **{f"rejected_{k}": v for k, v in rejected.items()})
    return ok(data, {"object_mask": mask_to_png(obj_mask), "object_solid": mask_to_png(solid)}, **numbers)
