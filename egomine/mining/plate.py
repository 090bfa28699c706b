"""The object's footprint from the scene it leaves behind ("background plate").

A taken object leaves its place: after the take, the same table region seen again (warped by the
table homography) differs from the pre-contact view where the object lay, in every later view,
while a hand, an arm or the carried tool passing over another spot changes it in some views only. That difference is an object mask that does not
depend on the object's colours or texture, which is where box-seeded GrabCut fails on thin,
two-coloured tools on busy tables.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from egomine.geometry.homography import check_homography
from egomine.geometry.masks import box_mask, fill_holes, main_components, mask_box_iou
from egomine.mining import dets
from egomine.mining.precontact import STARVED, HomographyConfig, RegionFeatures
from egomine.types import Box, FrameDetections, box_area


def later_frames(frames: dict[int, FrameDetections], contact_frame: int, min_gap: int, k: int) -> list[int]:
    """``k`` frames spread evenly from ``min_gap`` after contact to the end of the window."""
    later = [f for f in sorted(frames) if f >= contact_frame + min_gap]
    if len(later) <= k:
        return later
    return [later[int(round(i))] for i in np.linspace(0, len(later) - 1, k)]


def scene_difference(img_pre: np.ndarray, views: list[tuple[np.ndarray, np.ndarray]], box: Box,
                     margin_px: float) -> np.ndarray:
    """Per pixel of the pre-contact frame, the smallest Lab distance to any later view warped back
    onto it (``views``: (image, H_pre_to_view)): high where the object lay and has gone, low where the
    scene stayed. A view says nothing where its warp reaches outside its own frame (the camera moved:
    those pixels would be its border smeared in); pixels no view sees are 0. Each view's colours are
    first shifted by the median difference on the table round ``box`` (grown by ``margin_px``):
    exposure drifts between views."""
    h, w = img_pre.shape[:2]
    region = box_mask((h, w), dets.expand_box(box, margin_px, (w, h)))
    grown = dets.expand_box(box, margin_px + 0.5 * max(box[2] - box[0], box[3] - box[1]), (w, h))
    around = box_mask((h, w), grown) & ~region
    lab_a = cv2.cvtColor(cv2.GaussianBlur(img_pre, (3, 3), 0), cv2.COLOR_BGR2LAB).astype(np.float32)
    diff = np.full((h, w), np.inf, np.float32)
    for img, H in views:
        Hinv = np.linalg.inv(H)
        back = cv2.warpPerspective(img, Hinv, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        inside = cv2.warpPerspective(np.ones(img.shape[:2], np.uint8), Hinv, (w, h), flags=cv2.INTER_NEAREST,
                                     borderMode=cv2.BORDER_CONSTANT, borderValue=0).astype(bool)
        lab_b = cv2.cvtColor(cv2.GaussianBlur(back, (3, 3), 0), cv2.COLOR_BGR2LAB).astype(np.float32)
        ref = around & inside
        if ref.sum() >= 50:
            lab_b += np.median(lab_a[ref] - lab_b[ref], axis=0)
        diff = np.where(inside, np.minimum(diff, np.linalg.norm(lab_a - lab_b, axis=2)), diff)
    return np.where(np.isfinite(diff), diff, 0.0)


def footprint_mask(img_pre: np.ndarray, views: list[tuple[np.ndarray, np.ndarray]], box: Box, *,
                   margin_px: float, min_diff: float) -> tuple[np.ndarray, dict]:
    """Where the object lay: pixels of ``box`` (grown by ``margin_px``) that differ from *every*
    later view (``scene_difference``). Once the tool is lifted its place shows table in each of
    them; a hand, an arm or the tool itself passing over some other spot covers it in some views
    only, so the per-pixel minimum over views keeps the footprint and drops them. Otsu-thresholded,
    cleaned, main components."""
    h, w = img_pre.shape[:2]
    region = box_mask((h, w), dets.expand_box(box, margin_px, (w, h)))
    diff = scene_difference(img_pre, views, box, margin_px)
    vals = np.clip(diff[region], 0, 255).astype(np.uint8)
    otsu, _ = cv2.threshold(vals.reshape(-1, 1), 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    thresh = max(float(otsu), min_diff)
    mask = (diff > thresh) & region
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))
    mask = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_CLOSE, kernel).astype(bool)
    if mask.any():
        mask = fill_holes(main_components(mask, min_frac=0.15, max_gap_px=4))
    numbers = {"plate_threshold": thresh, "plate_area": int(mask.sum()), "plate_views": len(views),
               "plate_area_ratio": float(mask.sum()) / max(1.0, box_area(box))}
    return mask, numbers


def footprint_views(feats: RegionFeatures, frames: dict[int, FrameDetections], cf: int, f: int, box_p: Box,
                    box_c: Box, H_c_to_p: np.ndarray, *, min_gap: int, k: int, chain_step: int,
                    seed: int) -> tuple[list[tuple[np.ndarray, np.ndarray]], dict]:
    """``k`` later views (``later_frames``) registered to the pre-contact frame ``f``: directly, or
    where too few features span the gap, pre -> contact (``H_c_to_p`` inverted) and contact -> view
    through neighbouring frames. Returns ((image, H_pre_to_view) per view, numbers)."""
    views, numbers = [], {}
    for g in later_frames(frames, cf, min_gap, k):
        est, _, _ = feats.homography(f, g, seed)
        reason, _ = check_homography(est, box_p, feats.cfg.limits)
        H_pg = est.H
        if reason in STARVED:
            H_cg, _ = feats.checked_chain(list(range(cf, g, chain_step)) + [g], seed, box_c)
            if H_cg is not None:
                H_pg, reason = H_cg @ np.linalg.inv(H_c_to_p), None
                numbers["plate_chained"] = numbers.get("plate_chained", 0) + 1
        if reason is not None:
            numbers[f"plate_rejected_{reason}"] = numbers.get(f"plate_rejected_{reason}", 0) + 1
        else:
            views.append((feats.image(g), H_pg))
    return views, numbers


@dataclass(frozen=True)
class PlateConfig:
    """How the footprint is taken (the precontact stage's ``plate_*`` parameters, in frames)."""

    use: bool  # off: the segmenter prompted with the box alone
    union: bool  # the footprint-seeded mask united with the box-seeded one
    region_scale: float  # features for the footprint's homography: the box scaled by this
    min_gap: int  # later views start this many frames after contact
    views: int  # later views the footprint is taken against
    chain_step: int  # frames between the links of a chained homography
    margin_px: float  # the box grown by this is where the footprint may lie
    min_diff: float  # Lab distance below which a change is noise
    min_area_ratio: float  # a footprint smaller than this share of the box is not the object
    min_box_iou: float  # the footprint's box must match the object's box


def plate_config(p, rate: float, chain_step: int) -> PlateConfig:
    """The footprint settings of the ``precontact`` stage's parameters ``p`` at ``rate`` fps."""
    return PlateConfig(p.plate, p.plate_union, p.plate_region_scale, round(p.plate_min_gap_s * rate), p.plate_views,
                       chain_step, p.hand_margin_px, p.plate_min_diff, p.plate_min_area_ratio, p.plate_min_box_iou)


def object_mask(seg, feats: RegionFeatures, cf: int, f: int, box_p: Box, box_c: Box, img_p: np.ndarray,
                H_c_to_p: np.ndarray, cfg: PlateConfig, seed: int) -> tuple[np.ndarray, float, str, dict]:
    """The object in the pre-contact frame ``f``: its footprint against later views where it has
    gone as the segmenter's prior (united with the box-seeded mask where ``cfg.union``), else the
    segmenter prompted with the box alone. A footprint not of a tool's size and place (an arm
    crossing the box) is dropped. Returns (mask, score, source, numbers)."""
    mask, numbers = None, {}
    if cfg.use:
        # The footprint's homography wants many table features: a wider region than the take's.
        if cfg.region_scale != feats.cfg.region_scale:  # else the take's features serve (computed once)
            wide = HomographyConfig(**{**feats.cfg.__dict__, "region_scale": cfg.region_scale})
            feats = RegionFeatures(feats.source, feats.frames, box_p, wide)
        later, numbers = footprint_views(feats, feats.frames, cf, f, box_p, box_c, H_c_to_p, seed=seed,
                                         min_gap=cfg.min_gap, k=cfg.views, chain_step=cfg.chain_step)
        if len(later) >= 2:
            mask, more = footprint_mask(img_p, later, box_p, margin_px=cfg.margin_px, min_diff=cfg.min_diff)
            numbers.update(more)
            # A tool's box is tight: its footprint fills it. An arm crossing the box does not.
            numbers["plate_box_iou"] = mask_box_iou(mask, box_p)
            if not (cfg.min_area_ratio <= more["plate_area_ratio"] <= 1.0 and numbers["plate_box_iou"] >= cfg.min_box_iou):
                numbers["plate_rejected_area"] = 1
                mask = None
    seg.set_image(img_p)
    obj = seg.predict(box=box_p, multimask=True, mask_prior=mask)
    if mask is not None and cfg.union:
        plain = seg.predict(box=box_p, multimask=True)
        return obj.mask | plain.mask, max(obj.score, plain.score), "plate+segmenter", numbers
    return obj.mask, obj.score, "plate" if mask is not None else "segmenter", numbers
