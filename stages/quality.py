"""quality: one score in [0, 1] per mined sample, from the stages' numbers and from checks that
recompute from the stored results: the stored homography on its own matches and on the images,
the prompts inside their masks, the hands' overlap with the object, and mask stability — the same
prompts, carried by a fresh homography into neighbouring frames and segmented there, must give the
same masks once warped back; and how much of its detector box the object mask spans. The shard
stage records it in each sample's metadata."""

from __future__ import annotations

import functools

import numpy as np

from egomine.engine.context import StageResult
from egomine.engine.outcome import Outcome, ok
from egomine.geometry.masks import mask_box_iou, png_to_mask
from egomine.mining import dets
from egomine.mining.parts import finish_settings
from egomine.mining.precontact import HomographyConfig, homography_config
from egomine.quality import factors, quality
from egomine.quality.evidence import (
    mask_stability,
    photometric_agreement,
    points_in_masks,
    stored_transfer_px,
)
from egomine.types import box_area, box_intersection

NAME = "quality"
VERSION = 22
INPUTS = ("detect", "contact", "precontact", "correspond", "segment")
BACKENDS = ("segment",)
PARAMS = {
    "neighbour_offsets_s": [-0.067],  # seconds before the pre-contact frame re-segmented (later ones meet the hand)
    "hand_clearance_px": 3.0,  # a neighbour whose object a hand box comes this near is not used
    "prompt_tolerance_px": 2,  # prompts this close outside their mask still count as inside
}


def _hand_overlap(frame_dets, box) -> float:
    """Largest fraction of the object box covered by one hand box in the pre-contact frame."""
    if frame_dets is None:
        return 0.0
    inter = [box_intersection(box, h.box) for h in frame_dets.hands]
    return max([box_area(b) / max(box_area(box), 1e-6) for b in inter if b] or [0.0])


def _homography_config(pre: StageResult) -> HomographyConfig:
    """The homography settings the precontact result was computed with: its record keeps the
    parameters its key was built from (and this stage's key includes that key), so the checks
    follow a manifest's precontact overrides without reading another stage's parameters."""
    return homography_config(pre.params)


def _rim_band_px(seg: StageResult) -> float:
    """The rim band the segment result split its parts with (its record keeps the parameters its
    key was built from); 0 for a record from before the parameter existed."""
    return float(seg.params.get("rim_band_px", 0.0))


def _snap_distance_rel(pre: dict, grasp: np.ndarray, box) -> float:
    """Median distance of the grasp points from the nearest projected contour point, relative to
    the box diagonal (hand_cover points are sampled over the covered region, so their count and
    order need not match the contour's)."""
    proj = np.asarray(pre["grasp_points_projected"], np.float64).reshape(-1, 2)
    moved = np.sqrt(((grasp[:, None] - proj[None]) ** 2).sum(-1)).min(1) if len(proj) else np.zeros(0)
    diag = float(np.hypot(box[2] - box[0], box[3] - box[1]))
    return float(np.median(moved)) / max(diag, 1e-6) if len(moved) else 0.0


def run(ctx) -> Outcome:
    p = ctx.params
    det, con, pre_r = ctx.inputs["detect"].data, ctx.inputs["contact"], ctx.inputs["precontact"]
    pre, cor, seg_r = pre_r.data, ctx.inputs["correspond"].data, ctx.inputs["segment"]
    frames = dets.load_window(det, "take")
    # The pre-contact frame serves the stability check and the photometric check: decoded once.
    read = functools.lru_cache(maxsize=4)(ctx.dataset.frames(ctx.item.data["video_id"]).read)
    pf, cf, box = pre["precontact_frame"], pre["contact_frame"], tuple(pre["object_box"])
    H = np.asarray(pre["H_contact_to_pre"], np.float64)
    masks = (png_to_mask(seg_r.blob("graspable")), png_to_mask(seg_r.blob("functional")))
    grasp = np.asarray(pre["grasp_points"], np.float64).reshape(-1, 2)
    func = np.asarray([cor["point"]], np.float64)
    hands_c = [h.box for h in frames[cf].hands] if cf in frames else []
    hands_p = [h.box for h in frames[pf].hands] if pf in frames else []
    cfg = _homography_config(pre_r)
    # The same prompts re-segmented in neighbouring frames, carried there by a fresh homography, and
    # finished as the segment result was (its see-through and hole settings). Bench, 50 a preset,
    # quality AUC without the finishing -> with it: wild 0.920 -> 0.935 (an older draw 0.920 -> 0.932),
    # hard 0.835 -> 0.857, easy 1.000 both.
    # The neighbour is the view precontact's chosen view agreed with, where that lies before it and
    # its homography is stored (precontact computed it from features it had), else the offsets'
    # frames with a fresh homography.
    offsets = [round(o * det["frame_rate"]) or -1 for o in p.neighbour_offsets_s]
    nb = pre.get("stability_neighbour")
    known = {int(nb["frame"]): np.asarray(nb["H_pre_to_neighbour"], np.float64)} if nb else None
    finish = finish_settings(seg_r.params, ctx.item.data)
    stab = mask_stability(read, frames, pf, box, masks, grasp, func, ctx.backend("segment"), cfg,
                          ctx.seed, offsets=offsets, hand_clearance_px=p.hand_clearance_px,
                          rim_band_px=_rim_band_px(seg_r), finish=finish, known=known)
    evidence = {
        "stored_transfer_px": stored_transfer_px(H, pre["matches_contact"], pre["matches_pre"]),
        "photometric_ncc": photometric_agreement(read(cf), read(pf), H, box, hands_c + hands_p,
                                                 cfg.region_scale, cfg.hand_margin_px),
        "hand_overlap": _hand_overlap(frames.get(pf), box),
        "prompts_in_masks": points_in_masks(*masks, grasp, func, p.prompt_tolerance_px),
        "snap_distance_rel": _snap_distance_rel(pre, grasp, box),
        "graspable_iou": stab["graspable_iou"], "functional_iou": stab["functional_iou"],
        "neighbours_used": stab["neighbours_used"],
        # A tool spans its box: a mask that lost the handle (or the head) covers only part of it.
        "object_box_span": mask_box_iou(png_to_mask(pre_r.blob("object_mask")), box),
    }
    f = factors(pre_r.record.numbers, seg_r.record.numbers, cor, con.record.numbers, evidence)
    q = quality(f)
    return ok({"quality": q, "factors": f, "evidence": evidence, "neighbours": stab["neighbours"]},
              quality=q, **{k: v for k, v in evidence.items()})
