"""Views of the object before contact: registered to the contact frame, then one chosen.

``register_views`` gives each candidate frame its homography to the contact frame (re-fitted near
the object, chained through neighbouring frames where too few features span the gap), checked
against the limits and the detected box there; ``select_view`` takes the clearest agreeing view
(egomine.mining.cleanview.choose_view) that also agrees with a chain of estimates. Both record
every candidate's numbers for the QA recording.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

from egomine.geometry.homography import check_homography
from egomine.mining import dets
from egomine.mining.cleanview import HandNearness, ViewCandidate, choose_view, hand_track, score_views
from egomine.mining.critical import annotated_first, annotated_precontact
from egomine.mining.precontact import (
    STARVED,
    RegionFeatures,
    box_match_iou,
    candidate_frames,
    chain_disagreement_px,
    chain_frames,
    homography_config,
    projected_box,
    spread,
)
from egomine.types import Box, FrameDetections, frame_px


@dataclass
class CandidatePools:
    """The frames a pre-contact view may come from, each (frame, object box), nearest contact first."""

    loose: list[tuple[int, Box]]  # the active hand not in contact there (pixels decide the rest)
    strict: list[tuple[int, Box]]  # also clear of every tracked hand and its arm
    first: list[tuple[int, Box]]  # registered first: an annotated frame, then strict ones spread in time
    near: list[tuple[int, Box]]  # the fallback: loose frames far enough before contact, whatever the boxes say
    annotated: list[int]  # annotated pre-contact frames (Ego4D FHO), nearest first


def candidate_pools(frames: dict[int, FrameDetections], cf: int, side: int, box_c: Box, near: HandNearness,
                    critical: dict[str, int] | None, *, max_back: int, max_area_ratio: float,
                    max_candidates: int, spacing: int, near_margin: int) -> CandidatePools:
    """The candidate frames before the contact frame ``cf``: up to ``max_back`` frames back (further
    where an annotated pre-contact frame lies), clear of hands by ``near`` for the strict pool;
    ``max_candidates`` strict ones at least ``spacing`` apart are tried first, the loose ones at
    least ``near_margin`` frames before contact are the fallback."""
    annotated = annotated_precontact(critical, cf)
    search = max([max_back] + [cf - f for f in annotated])
    strict = candidate_frames(frames, cf, side, box_c, max_back=search, near=near, max_area_ratio=max_area_ratio)
    loose = candidate_frames(frames, cf, side, box_c, max_back=search, max_area_ratio=max_area_ratio,
                             check_hands=False)
    fho = [c for c in annotated_first(loose, annotated, cf, max_back) if c[0] in annotated][:1]
    first = fho + spread([c for c in strict if c[0] not in annotated], max_candidates, spacing)
    return CandidatePools(loose, strict, first, [c for c in loose if c[0] <= cf - near_margin], annotated)


@dataclass
class Registered:
    """A registered view with the direct estimate and matches behind it (for the record and QA)."""

    view: ViewCandidate
    estimate: object  # egomine.geometry.homography.HomographyEstimate of the direct fit
    matches_contact: np.ndarray
    matches_view: np.ndarray


def register_views(feats: RegionFeatures, cf: int, box_c: Box, cands: list[tuple[int, Box]], *, seed: int,
                   local_scale: float, chain_step: int, min_box_iou: float, limit: int,
                   fuse_radius: int = 0) -> tuple[list[Registered], list[dict]]:
    """Homographies contact -> each candidate, nearest first, until ``limit`` views passed; each
    view's object box fused from the carried contact box and the detections within ``fuse_radius``
    frames (``dets.fused_box``). Returns (the views that passed, every candidate's numbers)."""
    views, rows = [], []
    for f, box_f in cands:
        est, pa, pb, fit = feats.homography_near(cf, f, seed, box_c, local_scale)
        reason, numbers = check_homography(est, box_c, feats.cfg.limits)
        H = est.H
        if reason in STARVED and cf - f > chain_step:
            # Too few features shared across the gap: through neighbours, which share many.
            H_chain, numbers_c = feats.checked_chain(list(range(cf, f, -chain_step)) + [f], seed, box_c)
            if H_chain is not None:
                H, reason, numbers, fit = H_chain, None, numbers_c, "chain"
        row = {"frame": f, "fit": fit,
               **{k: numbers[k] for k in ("n_inliers", "inlier_ratio", "reproj_error_px") if k in numbers}}
        if reason is None:
            carried = projected_box(H, box_c)
            if box_f != box_c:  # a detected box there: the carried contact box must meet it
                row["box_match_iou"] = box_match_iou(H, box_c, box_f)
                if row["box_match_iou"] < min_box_iou:
                    reason = "object_moved"
            # The contact box carried here covers the whole object even where the box detected here is
            # cut or jittered; the boxes detected around this frame are more estimates of the same box.
            box_v, row["boxes_fused"] = dets.fused_box(feats.frames, f, cf, carried, fuse_radius)
        row["rejected"] = reason
        rows.append(row)
        if reason is None:
            view = ViewCandidate(f, tuple(float(v) for v in box_v), np.linalg.inv(H))
            views.append(Registered(view, est, pa, pb))
            if len(views) >= limit:  # enough to compare; nearer views come first
                break
    return views, rows


def gather_views(feats: RegionFeatures, cf: int, box_c: Box, first: list[tuple[int, Box]],
                 near: list[tuple[int, Box]], annotated: list[int], s: ViewSearch, *, seed: int
                 ) -> tuple[list[Registered], list[dict], str]:
    """Registered, scored views: ``first`` (clear of every tracked hand and arm, an annotated frame
    first) until ``views_scored`` pass; where none but an annotated one registers (a hand waiting
    beside a diagonal tool keeps its box on the tool's box for the whole window), ``near`` (frames
    far enough before contact, whatever the boxes say, spread in time), where the pixels alone
    decide (unless ``s.hand_near`` is off); where the views registered so far disagree (a hand over
    one of them), the rest of the pool. Returns (views, every candidate's numbers, the path:
    "clear_of_hands" or "hand_near")."""
    def register(cands: list[tuple[int, Box]], limit: int) -> tuple[list[Registered], list[dict]]:
        return register_views(feats, cf, box_c, cands, seed=seed, local_scale=s.local_scale, chain_step=s.chain_step,
                              min_box_iou=s.min_box_iou, limit=limit, fuse_radius=s.fuse_radius)

    def scored(regs: list[Registered]) -> None:
        score_views([r.view for r in regs], {r.view.frame: feats.image(r.view.frame) for r in regs}, s.separation)

    pool = first
    regs, rows = register(pool, s.views_scored)
    path = "clear_of_hands"
    if s.hand_near and not [r for r in regs if r.view.frame not in annotated]:
        pool = spread([c for c in near if c[0] not in {q[0] for q in pool}], s.max_candidates, s.spacing)
        more, more_rows = register(pool, s.views_scored)
        regs, rows, path = regs + more, rows + more_rows, "hand_near"
    scored(regs)
    if choose_view([r.view for r in regs], s.min_agreement, s.sharpness_tolerance, s.earliest)[0] is None:
        tried = {r["frame"] for r in rows}
        rest = [c for c in pool if c[0] not in tried]
        more, more_rows = register(rest, len(rest))
        regs, rows = regs + more, rows + more_rows
        scored(regs)
    return regs, rows, path


def select_view(views: list[ViewCandidate], rows: list[dict], feats: RegionFeatures, cf: int, box_c: Box,
                s: ViewSearch, *, annotated: list[int], seed: int
                ) -> tuple[ViewCandidate | None, str, Counter, list[ViewCandidate]]:
    """The annotated view if one registered, else the clearest agreeing view; a view nearer than
    ``chain_max`` frames to contact must agree with a chain of ``chain_links`` estimates, or the next
    is taken. Fills the rows' view numbers. Returns (view or None, why, rejection counts, the views
    left after the chain check)."""
    rejected = Counter(r["rejected"] for r in rows if r["rejected"])
    pool, chosen, why = list(views), None, "no_candidates"
    while pool:
        fho = [v for v in pool if v.frame in annotated]
        chosen, why = (fho[0], "annotated") if fho else choose_view(pool, s.min_agreement, s.sharpness_tolerance, s.earliest)
        if chosen is None:
            rejected[why] += 1
            break
        row = next(r for r in rows if r["frame"] == chosen.frame)
        if cf - chosen.frame <= s.chain_max:
            H_chain = feats.chain(chain_frames(cf, chosen.frame, s.chain_links), seed)
            row["chain_disagreement_px"] = chain_disagreement_px(np.linalg.inv(chosen.H_to_contact), H_chain, box_c)
            if row["chain_disagreement_px"] > s.max_chain_disagreement_px:
                row["rejected"] = "chain_disagreement"
                rejected["chain_disagreement"] += 1
                pool.remove(chosen)
                chosen = None
                continue
        break
    for v in pool:
        row = next(r for r in rows if r["frame"] == v.frame)
        row.update(sharpness=round(v.sharpness, 2), agreement=None if v.agreement is None else round(v.agreement, 4),
                   partner=v.partner)
    return chosen, why, rejected, pool


@dataclass(frozen=True)
class ViewSearch:
    """How views are registered, scored and chosen (the precontact stage's parameters, in frames)."""

    local_scale: float
    chain_step: int  # frames between the links of a chained homography
    min_box_iou: float
    views_scored: int
    max_candidates: int
    spacing: int  # candidates at least this many frames apart
    separation: int  # a view is compared with views at least this many frames away
    min_agreement: float
    sharpness_tolerance: float
    chain_max: int  # views nearer contact than this are cross-checked against a chain
    chain_links: int
    max_chain_disagreement_px: float
    fuse_radius: int  # a view's object box fused from the detections this many frames around it
    hand_near: bool = True  # where no view clear of hands registers, views near them are tried
    earliest: bool = False  # of the sharp agreeing views the farthest from contact, else the nearest


def view_search(p, rate: float) -> ViewSearch:
    """The view-search settings of the ``precontact`` stage's parameters ``p`` at ``rate`` fps."""
    return ViewSearch(p.local_scale, max(1, round(p.chain_step_s * rate)), p.min_box_iou, p.views_scored,
                      p.max_candidates, max(1, round(p.candidate_spacing_s * rate)),
                      max(1, round(p.agreement_separation_s * rate)), p.min_agreement, p.sharpness_tolerance,
                      round(p.chain_max_s * rate), p.chain_links, p.max_chain_disagreement_px,
                      round(p.box_fuse_s * rate), bool(p.hand_near_views), bool(p.earliest_view))


@dataclass
class FoundView:
    """The outcome of ``find_view``: the chosen view (None: none) with its registration, why it was
    chosen, what was rejected, the views left after the chain check, every candidate's numbers and
    the path taken ("clear_of_hands" or "hand_near")."""

    chosen: ViewCandidate | None
    registered: Registered | None
    why: str
    rejected: Counter
    views: list[ViewCandidate]
    rows: list[dict]
    path: str


def find_view(feats: RegionFeatures, cf: int, box_c: Box, pools: CandidatePools, s: ViewSearch,
              seed: int) -> FoundView:
    """The pre-contact view of the object: the candidates registered and scored (``gather_views``),
    then the annotated or clearest agreeing one that a chain of estimates confirms (``select_view``)."""
    regs, rows, path = gather_views(feats, cf, box_c, pools.first, pools.near, pools.annotated, s, seed=seed)
    chosen, why, rejected, views = select_view([r.view for r in regs], rows, feats, cf, box_c, s,
                                               annotated=pools.annotated, seed=seed)
    reg = next((r for r in regs if r.view is chosen), None)
    return FoundView(chosen, reg, why, rejected, views, rows, path)


def view_numbers(chosen: Registered, rows: list[dict], views: list[ViewCandidate], min_agreement: float) -> dict:
    """The chosen view's numbers for the record: its candidate row's, its direct estimate's, and how
    many views agreed."""
    row = next(r for r in rows if r["frame"] == chosen.view.frame)
    est = chosen.estimate
    numbers = {k: v for k, v in row.items() if isinstance(v, int | float) and k not in ("frame", "partner")}
    numbers.update(n_matches=est.n_matches, n_inliers=est.n_inliers, inlier_ratio=est.inlier_ratio,
                   reproj_error_px=est.reproj_error_px,
                   views_agreeing=sum(v.agreement is not None and v.agreement >= min_agreement for v in views))
    return numbers


def neighbour_view(feats: RegionFeatures, chosen: ViewCandidate, seed: int) -> dict | None:
    """The chosen view's partner (the view it agreed with) where that lies before it, with the
    homography chosen -> partner from the features both already have (none computed anew), checked
    against the limits on the chosen box: the quality stage re-segments the object there. None
    where the partner is later (nearer the hand), absent or its homography fails."""
    n = chosen.partner
    if n is None or n >= chosen.frame:
        return None
    est, _, _ = feats.homography(chosen.frame, n, seed)
    reason, _ = check_homography(est, chosen.box, feats.cfg.limits)
    return None if reason is not None else {"frame": int(n), "H_pre_to_neighbour": est.H}


@dataclass
class PrecontactSearch:
    """The pre-contact view search of one take (``search_precontact``): its candidate pools, the
    features it computed (their frames are read once, and the stage reuses them) and what it found
    (None where no candidate frame exists at all)."""

    pools: CandidatePools
    feats: RegionFeatures
    found: FoundView | None
    search: ViewSearch
    max_back: int  # frames searched back from contact


def search_precontact(frames: dict[int, FrameDetections], source, contact: dict, critical: dict | None, p,
                      rate: float, seed: int) -> PrecontactSearch:
    """The ``precontact`` stage's view search: the active hand's track (through missed detections),
    the candidate pools clear of every hand and arm (an annotated frame first, else the near-hand
    fallback ``near_margin_s`` before contact), and the view registered, scored and chosen
    (``find_view``). ``contact``: the contact record's data; ``p``: the stage's parameters."""
    cf, box_c, side = contact["contact_frame"], tuple(contact["object_box"]), contact["side"]
    max_back = round(p.max_back_s * rate)
    track = hand_track(frames, side, max_gap=round(p.track_gap_s * rate))
    # Pixel distances are given at EPIC's 456 px wide rgb_frames and scale with the frame.
    near = HandNearness(frames, track, source.size, frame_px(p.hand_clearance_px, source.size[0]),
                        dilate=round(p.track_dilate_s * rate), side=side)
    search = view_search(p, rate)
    pools = candidate_pools(frames, cf, side, box_c, near, critical, max_back=max_back,
                            max_area_ratio=p.max_area_ratio, max_candidates=p.max_candidates,
                            spacing=search.spacing, near_margin=round(p.near_margin_s * rate))
    feats = RegionFeatures(source, frames, box_c, homography_config(p), track=track)
    found = find_view(feats, cf, box_c, pools, search, seed) if pools.loose else None
    return PrecontactSearch(pools, feats, found, search, max_back)


def no_view_reason(found: FoundView, hand_near: bool) -> str:
    """Why no view was chosen: the registered views disagree, none registered clear of hands with
    the near-hand fallback off, or no homography passed."""
    if found.rejected.get("views_disagree"):
        return "views_disagree"
    return "no_clear_view" if not hand_near and not found.views else "homography_rejected"


def pool_numbers(pools: CandidatePools, frame: int | None = None) -> dict:
    """The candidate pools' counts for the record (and whether ``frame`` is an annotated one)."""
    out = {"candidates": len(pools.loose), "clear_candidates": len(pools.strict),
           "annotated_candidates": sum(c[0] in pools.annotated for c in pools.loose)}
    if frame is not None:
        out["annotated_precontact"] = int(frame in pools.annotated)
    return out
