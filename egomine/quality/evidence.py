"""Checks of a mined sample that recompute from what the stages stored, rather than trusting their numbers.

* ``stored_transfer_px``: the stored homography applied to its own stored inlier matches.
* ``photometric_agreement``: normalised cross-correlation of the pre-contact frame with the contact
  frame warped by the stored homography, around the object and away from hands.
* ``points_in_masks``: the prompts lie inside the masks they prompted.
* ``mask_stability``: the masks re-segmented in neighbouring frames, with prompts carried there by a
  fresh homography and finished as the segment stage finished its own (``finish_parts``), then
  warped back, agree with the stored masks (IoU).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import cv2
import numpy as np

from egomine.geometry.homography import project_points
from egomine.geometry.masks import dilate, mask_iou
from egomine.mining import dets
from egomine.mining.parts import RIM_BAND_PX, finish_parts, segment_parts
from egomine.mining.precontact import HomographyConfig, masked_homography, projected_box
from egomine.types import Box, FrameDetections, box_intersection


def stored_transfer_px(H: np.ndarray, pts_a: np.ndarray, pts_b: np.ndarray) -> float:
    """Median transfer error (px) of ``H`` on matched points; inf without points or with a broken H."""
    a, b = np.asarray(pts_a, np.float64).reshape(-1, 2), np.asarray(pts_b, np.float64).reshape(-1, 2)
    if len(a) == 0:
        return float("inf")
    err = np.hypot(*(project_points(np.asarray(H, np.float64), a) - b).T)
    err = err[np.isfinite(err)]
    return float(np.median(err)) if len(err) else float("inf")


def photometric_agreement(img_a: np.ndarray, img_b: np.ndarray, H_ab: np.ndarray, box_b: Box,
                          hands: Sequence[Box], region_scale: float = 3.0, margin_px: float = 6.0) -> float:
    """NCC in [-1, 1] of ``img_b`` and ``img_a`` warped by ``H_ab``, over the object's surroundings in b
    minus hands; nan when too few pixels are left to compare."""
    h, w = img_b.shape[:2]
    warped = cv2.warpPerspective(img_a, np.asarray(H_ab, np.float64), (w, h), flags=cv2.INTER_LINEAR)
    valid = cv2.warpPerspective(np.ones(img_a.shape[:2], np.uint8), np.asarray(H_ab, np.float64), (w, h),
                                flags=cv2.INTER_NEAREST) > 0
    region = dets.feature_mask((h, w), hands, margin_px, dets.scale_box(box_b, region_scale, (w, h))) & valid
    if region.sum() < 50:
        return float("nan")
    ga = cv2.cvtColor(warped, cv2.COLOR_BGR2GRAY)[region].astype(np.float64)
    gb = cv2.cvtColor(img_b, cv2.COLOR_BGR2GRAY)[region].astype(np.float64)
    ga, gb = ga - ga.mean(), gb - gb.mean()
    denom = np.sqrt((ga * ga).sum() * (gb * gb).sum())
    return float((ga * gb).sum() / denom) if denom > 0 else float("nan")


def _inside(mask: np.ndarray, pts: np.ndarray) -> np.ndarray:
    h, w = mask.shape
    r = np.rint(np.asarray(pts, np.float64).reshape(-1, 2)).astype(np.int64)
    ok = (r[:, 0] >= 0) & (r[:, 0] < w) & (r[:, 1] >= 0) & (r[:, 1] < h)
    out = np.zeros(len(r), bool)
    out[ok] = mask[r[ok, 1], r[ok, 0]]
    return out


def points_in_masks(graspable: np.ndarray, functional: np.ndarray, grasp: np.ndarray, func: np.ndarray,
                    tolerance_px: int = 2) -> float:
    """Fraction of prompts inside their own (slightly dilated) mask: a shifted mask leaves its prompts."""
    g, f = _inside(dilate(graspable, tolerance_px), grasp), _inside(dilate(functional, tolerance_px), func)
    n = len(g) + len(f)
    return float((g.sum() + f.sum()) / n) if n else 0.0


def mask_stability(read: Callable[[int], np.ndarray], frames: dict[int, FrameDetections], frame: int,
                   box: Box, masks: tuple[np.ndarray, np.ndarray], grasp: np.ndarray, func: np.ndarray,
                   segmenter, cfg: HomographyConfig, seed: int, offsets: Sequence[int] = (-3, -6),
                   hand_clearance_px: float = 3.0, rim_band_px: float = RIM_BAND_PX,
                   finish: dict | None = None, known: dict[int, np.ndarray] | None = None) -> dict:
    """Per-part IoU of the stored masks with the masks re-segmented in neighbouring frames.

    A neighbour counts when its frame has detections, no hand box comes near the object carried
    there, and a homography from ``frame`` passes the limits. Returns the mean IoUs (nan when no
    neighbour counted) and what happened per neighbour. ``rim_band_px``: as the segment stage split
    the parts (egomine.mining.parts.segment_parts); ``finish``: the keywords of
    ``egomine.mining.parts.finish_parts`` it finished them with (None: as segmented); ``known``:
    neighbours whose homography from ``frame`` is already known (frame -> H), tried instead of
    ``offsets`` with no features computed."""
    img = read(frame)
    h, w = img.shape[:2]
    hands = [hd.box for hd in frames[frame].hands] if frame in frames else []
    ious_g, ious_f, tried = [], [], {}
    for n in list(known) if known else [frame + d for d in offsets]:
        if n not in frames:
            tried[str(n)] = "no_detections"
            continue
        img_n = read(n)
        hands_n = [hd.box for hd in frames[n].hands]
        if known:
            H = np.asarray(known[n], np.float64)
        else:
            est, reason, _, _, _ = masked_homography(img, img_n, box, box, hands, hands_n, cfg, seed)
            if reason is not None:
                tried[str(n)] = reason
                continue
            H = est.H
        box_n = projected_box(H, box)
        if any(box_intersection(box_n, dets.expand_box(b, hand_clearance_px)) for b in hands_n):
            tried[str(n)] = "hand_near_object"
            continue
        gp, fp = project_points(H, grasp), project_points(H, func)
        # As the segment stage, without its prior.
        _, _, g, f = segment_parts(segmenter, img_n, gp, fp, box_n, rim_band_px=rim_band_px)
        if finish is not None:
            g, f = finish_parts(img_n, g, f, grasp=gp, func=fp, **finish)
        back = np.linalg.inv(H)
        warp = [cv2.warpPerspective(m.astype(np.uint8), back, (w, h), flags=cv2.INTER_NEAREST) > 0 for m in (g, f)]
        ious_g.append(mask_iou(warp[0], masks[0]))
        ious_f.append(mask_iou(warp[1], masks[1]))
        tried[str(n)] = "ok"
    mean = lambda v: float(np.mean(v)) if v else float("nan")  # noqa: E731
    return {"graspable_iou": mean(ious_g), "functional_iou": mean(ious_f), "neighbours": tried,
            "neighbours_used": len(ious_g)}
