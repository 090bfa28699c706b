"""Pre-contact frames: walk back from a contact to where the object is fully visible.

Shared by the take (``precontact``) and, through ``candidate_frames``, any stage that needs the
last clean view of an object before a hand reaches it.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from egomine.geometry.features import Features, detect_and_describe
from egomine.geometry.homography import (
    HomographyLimits,
    box_corners,
    check_homography,
    compose,
    estimate_from_features,
    estimate_homography,
    homography_error_px,
    project_points,
)
from egomine.mining import dets
from egomine.mining.cleanview import HandNearness, arm_polygon
from egomine.types import Box, FrameDetections, box_area, box_intersection, box_iou

# Reasons a homography fails for want of features shared across the gap (a chain may do better).
STARVED = ("too_few_matches", "too_few_inliers", "low_inlier_ratio")


def candidate_frames(frames: dict[int, FrameDetections], contact_frame: int, side: int, contact_box: Box,
                     *, max_back: int, near: HandNearness | None = None, max_area_ratio: float = 1.6,
                     hand_clearance_px: float = 3.0, min_iou: float = 0.2,
                     check_hands: bool = True) -> list[tuple[int, Box]]:
    """Frames before contact, nearest first, where the active hand is not in contact and no hand
    comes near the object: with ``near`` (egomine.mining.cleanview), no tracked hand or its arm in
    the frames around; without it, no hand box in the frame itself.

    The object box of a frame is the detected box that overlaps the contact box most (IoU >=
    ``min_iou``, similar area), else the contact box itself: a missed or jittered object detection
    must not hide a clean view. The homography then carries the contact box (``projected_box``).
    Without ``check_hands`` no hand box is tested at all (pixel evidence decides later)."""
    out = []
    area = box_area(contact_box)
    for f in range(contact_frame - 1, contact_frame - max_back - 1, -1):
        d = frames.get(f)
        if d is None or dets.in_contact(dets.hand_of(d, side)):
            continue
        box = contact_box
        if d.objects:
            obj = max(d.objects, key=lambda o: box_iou(o.box, contact_box))
            ratio = box_area(obj.box) / max(area, 1e-6)
            if box_iou(obj.box, contact_box) >= min_iou and 1 / max_area_ratio <= ratio <= max_area_ratio:
                box = obj.box
        test = union_box(box, contact_box)
        if not check_hands:  # only the contact state: the caller's pixels decide
            pass
        elif near is not None:
            if near.near(f, test):
                continue
        elif any(box_intersection(test, dets.expand_box(h.box, hand_clearance_px)) for h in d.hands):
            continue
        out.append((f, box))
    return out


def spread(cands: list[tuple[int, Box]], k: int, min_gap: int) -> list[tuple[int, Box]]:
    """At most ``k`` candidates, nearest first, each at least ``min_gap`` frames from those kept."""
    kept: list[tuple[int, Box]] = []
    for c in cands:
        if len(kept) >= k:
            break
        if all(abs(c[0] - o[0]) >= min_gap for o in kept):
            kept.append(c)
    return kept


def union_box(a: Box, b: Box) -> Box:
    return (min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3]))


def projected_box(H: np.ndarray, box: Box) -> Box:
    q = project_points(H, box_corners(box))
    return (float(q[:, 0].min()), float(q[:, 1].min()), float(q[:, 0].max()), float(q[:, 1].max()))


@dataclass
class HomographyConfig:
    method: str
    ratio: float
    estimator: str
    threshold_px: float
    region_scale: float
    hand_margin_px: float
    limits: HomographyLimits


def region_features(image: np.ndarray, hands: list[Box], region: Box, cfg: HomographyConfig,
                    arms: bool = False) -> Features:
    """Features inside ``region`` and away from the hand boxes (and, with ``arms``, from the band
    each hand's forearm covers to the frame edge: the arm moves with the hand, not the table), in
    frame pixels. Detected on the region's crop: its scale pyramid costs a fraction of the frame's."""
    h, w = image.shape[:2]
    mask = dets.feature_mask((h, w), hands, cfg.hand_margin_px, region)
    if arms and hands:
        banned = np.zeros((h, w), np.uint8)
        for b in hands:
            cv2.fillConvexPoly(banned, np.round(arm_polygon(b, (w, h))).astype(np.int32), 1)
        k = 2 * int(cfg.hand_margin_px) + 1
        banned = cv2.dilate(banned, np.ones((k, k), np.uint8))
        mask &= banned == 0
    x1, y1, x2, y2 = (int(v) for v in region)
    feats = detect_and_describe(image[y1:y2 + 1, x1:x2 + 1], mask[y1:y2 + 1, x1:x2 + 1], method=cfg.method)
    feats.points = feats.points + np.array([x1, y1], np.float32)
    return feats


def homography_config(p) -> HomographyConfig:
    """The homography settings of the ``precontact`` stage's parameters (shared with QA checks)."""
    limits = HomographyLimits(min_inliers=p.min_inliers, min_inlier_ratio=p.min_inlier_ratio,
                              max_reproj_px=p.max_reproj_px, max_scale_change=p.max_scale_change)
    return HomographyConfig(p.features, p.ratio, p.estimator, p.threshold_px, p.region_scale,
                            p.hand_margin_px, limits)


class RegionFeatures:
    """Features of frames near one object, away from hands, computed once per frame.

    The region is the object's contact box scaled by ``region_scale``: small camera motion keeps
    the object inside it in every frame searched, and features there lie mostly on the plane the
    object rests on, which is the plane whose homography carries the grasp points.
    """

    def __init__(self, source, frames: dict[int, FrameDetections], box: Box, cfg: HomographyConfig,
                 track: dict[int, Box] | None = None):
        self.source, self.frames, self.cfg = source, frames, cfg
        self.track = track  # the active hand's boxes carried through missed detections (cleanview)
        self.size = source.size
        self.region = dets.scale_box(box, cfg.region_scale, self.size)
        self._cache: dict[int, Features] = {}

    def image(self, f: int) -> np.ndarray:
        return self.source.read(f)

    def get(self, f: int) -> Features:
        if f not in self._cache:
            hands = [h.box for h in self.frames[f].hands] if f in self.frames else []
            if self.track is not None and f in self.track:
                hands.append(self.track[f])
            self._cache[f] = region_features(self.image(f), hands, self.region, self.cfg)
        return self._cache[f]

    def homography(self, a: int, b: int, seed: int):
        """(estimate, matched points of a, of b) for H_ab."""
        c = self.cfg
        return estimate_from_features(self.get(a), self.get(b), c.ratio, c.estimator, c.threshold_px, seed)

    def homography_near(self, a: int, b: int, seed: int, box_a: Box, local_scale: float):
        """H_ab of the plane the object rests on: re-estimated from the matches within the object
        box scaled by ``local_scale`` when there are enough of them (a raised board, a tray or a wall
        nearby has its own homography, and the wide region's features may lie mostly there), else
        the wide region's estimate. Returns (estimate, points of a, points of b, "local"|"wide")."""
        est, pa, pb = self.homography(a, b, seed)
        if local_scale <= 0 or len(pa) == 0:
            return est, pa, pb, "wide"
        x1, y1, x2, y2 = dets.scale_box(box_a, local_scale, self.size)
        near = (pa[:, 0] >= x1) & (pa[:, 0] <= x2) & (pa[:, 1] >= y1) & (pa[:, 1] <= y2)
        lim = self.cfg.limits
        if near.sum() < 2 * lim.min_inliers:
            return est, pa, pb, "wide"
        c = self.cfg
        local = estimate_homography(pa[near], pb[near], estimator=c.estimator, threshold_px=c.threshold_px, seed=seed)
        if local.H is None or local.n_inliers < lim.min_inliers or local.inlier_ratio < lim.min_inlier_ratio:
            return est, pa, pb, "wide"
        return local, pa[near], pb[near], "local"

    def checked_chain(self, frames_seq: list[int], seed: int, box: Box):
        """The product of consecutive estimates along ``frames_seq`` where every link passes the
        limits on the box carried so far (frames far apart share too few features; neighbours share
        many). Returns (H or None, the weakest link's numbers)."""
        Hs, weakest, carried = [], {}, box
        for a, b in zip(frames_seq[:-1], frames_seq[1:], strict=True):
            est, _, _ = self.homography(a, b, seed)
            reason, numbers = check_homography(est, carried, self.cfg.limits)
            if reason is not None:
                return None, {**numbers, "chain_reason": reason}
            if not weakest or numbers["n_inliers"] < weakest["n_inliers"]:
                weakest = numbers
            Hs.append(est.H)
            carried = projected_box(est.H, carried)
        return compose(*Hs), weakest

    def chain(self, frames_seq: list[int], seed: int) -> np.ndarray | None:
        """Product of the consecutive estimates along ``frames_seq``; None if a link finds no model."""
        Hs = []
        for a, b in zip(frames_seq[:-1], frames_seq[1:], strict=True):
            est, _, _ = self.homography(a, b, seed)
            if est.H is None:
                return None
            Hs.append(est.H)
        return compose(*Hs)


def masked_homography(img_a: np.ndarray, img_b: np.ndarray, box_a: Box, box_b: Box, hands_a: list[Box],
                      hands_b: list[Box], cfg: HomographyConfig, seed: int):
    """H_ab of two images (not frames of a source) from features near each box, away from hands,
    checked against the limits: (estimate, reason or None, numbers, points a, points b)."""
    size = (img_a.shape[1], img_a.shape[0])
    fa = region_features(img_a, hands_a, dets.scale_box(box_a, cfg.region_scale, size), cfg)
    fb = region_features(img_b, hands_b, dets.scale_box(box_b, cfg.region_scale, size), cfg)
    est, pa, pb = estimate_from_features(fa, fb, cfg.ratio, cfg.estimator, cfg.threshold_px, seed)
    reason, numbers = check_homography(est, box_a, cfg.limits)
    return est, reason, numbers, pa, pb


def chain_frames(contact: int, pre: int, links: int) -> list[int]:
    """At most ``links`` + 1 frames from contact back to pre, evenly spaced (both ends included)."""
    n = min(links, contact - pre)
    return sorted({int(round(v)) for v in np.linspace(contact, pre, n + 1)}, reverse=True)


def chain_disagreement_px(H_direct: np.ndarray, H_chain: np.ndarray | None, box: Box) -> float:
    return float("inf") if H_chain is None else homography_error_px(H_direct, H_chain, box)


def box_match_iou(H: np.ndarray, contact_box: Box, candidate_box: Box) -> float:
    """IoU of the contact box carried into the candidate frame with the candidate's box."""
    return box_iou(projected_box(H, contact_box), candidate_box)
