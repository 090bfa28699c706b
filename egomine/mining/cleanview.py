"""Is the object clean in a frame? Evidence from the hand's track, its arm and the pixels themselves.

Real hand-object detections drop the hand in blurred frames, flip its contact state for a few frames
around a take, and box the hand without the forearm that lies over the table. A box test on one
frame then passes frames with fingers on the tool. So a frame counts as clear of the hand only if

- the active hand's *track* (its boxes carried through missed detections by interpolation, and
  dilated in time) stays away from the object box in every frame around it, and so do the other hands;
- the arm, the region from each hand box to the frame edge it enters from, stays away too;

and among such frames the view is chosen from pixels: the object region of each candidate, warped by
the homography into its fellow candidates, must agree with at least one of them taken at another
moment (a hand, an arm or blur over the tool changes those pixels, a static table does not), and
the sharpest agreeing view wins (``choose_view``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from egomine.mining import dets
from egomine.types import Box, FrameDetections, HandSide, frame_px


def hand_track(frames: dict[int, FrameDetections], side: HandSide | int, max_gap: int) -> dict[int, Box]:
    """Boxes of the ``side`` hand per frame, with gaps of up to ``max_gap`` frames filled: linear
    interpolation between the detections on both sides, or the nearest one where only one side has
    a detection within the gap. Frames farther than ``max_gap`` from any detection get no box."""
    seen = {f: dets.hand_of(d, side) for f, d in frames.items()}
    known = sorted(f for f, h in seen.items() if h is not None)
    out: dict[int, Box] = {f: tuple(seen[f].box) for f in known}
    if not known:
        return out
    arr = np.asarray(known)
    for f in sorted(frames):
        if f in out:
            continue
        i = int(np.searchsorted(arr, f))
        before = known[i - 1] if i > 0 else None
        after = known[i] if i < len(known) else None
        near_b = before is not None and f - before <= max_gap
        near_a = after is not None and after - f <= max_gap
        if near_b and near_a:
            t = (f - before) / (after - before)
            out[f] = tuple(float((1 - t) * a + t * b) for a, b in zip(out[before], out[after], strict=True))
        elif near_b or near_a:
            out[f] = out[before] if near_b else out[after]
    return out


def entry_edge(box: Box, size: tuple[int, int]) -> str:
    """The frame edge a hand's forearm enters from. In egocentric views that is the bottom edge,
    whatever the hand reaches for (a hand at the top of the frame has its arm across the frame);
    a side edge only where the hand box touches it in the upper half of the frame."""
    w, h = size
    x1, y1, x2, y2 = box
    if y2 < h / 2 and x1 <= 0.02 * w:
        return "left"
    if y2 < h / 2 and x2 >= 0.98 * w - 1:
        return "right"
    return "bottom"


def wrist_point(box: Box, size: tuple[int, int]) -> tuple[float, float]:
    """The middle of the hand box's side that faces the arm's entry edge."""
    x1, y1, x2, y2 = box
    return {"bottom": ((x1 + x2) / 2, y2), "left": (x1, (y1 + y2) / 2),
            "right": (x2, (y1 + y2) / 2)}[entry_edge(box, size)]


def arm_polygon(box: Box, size: tuple[int, int], side: HandSide | int | None = None) -> np.ndarray:
    """The hand box and the band its forearm covers to the entry edge (``entry_edge``), as a convex
    polygon. From the bottom edge the band widens towards the hand's own corner (a right forearm
    runs down to the right), half way to it; without a side it runs straight down."""
    w, h = size
    x1, y1, x2, y2 = box
    edge = entry_edge(box, size)
    if edge == "bottom":
        lo, hi = x1, x2
        if side is not None and int(side) == int(HandSide.RIGHT):
            hi = x2 + 0.5 * (w - 1 - x2)
        elif side is not None and int(side) == int(HandSide.LEFT):
            lo = x1 / 2
        far = [(lo, h - 1.0), (hi, h - 1.0)]
    elif edge == "left":
        far = [(0.0, y1), (0.0, y2)]
    else:
        far = [(w - 1.0, y1), (w - 1.0, y2)]
    pts = np.array([(x1, y1), (x2, y1), (x2, y2), (x1, y2), *far], np.float32)
    return cv2.convexHull(pts).reshape(-1, 2)


def _box_poly(box: Box) -> np.ndarray:
    x1, y1, x2, y2 = box
    return np.array([(x1, y1), (x2, y1), (x2, y2), (x1, y2)], np.float32)


def touches(poly: np.ndarray, box: Box, clearance_px: float) -> bool:
    """Does the convex ``poly`` come within ``clearance_px`` of ``box``?"""
    grown = _box_poly(dets.expand_box(box, clearance_px))
    area, _ = cv2.intersectConvexConvex(np.ascontiguousarray(poly, np.float32), grown)
    return area > 0


@dataclass
class HandNearness:
    """Per frame: does a hand or an arm come near the object box, on the tracked hand boxes?"""

    frames: dict[int, FrameDetections]
    track: dict[int, Box]
    size: tuple[int, int]
    clearance_px: float
    dilate: int  # frames: a frame within this many of a "near" frame is near too

    side: HandSide | int | None = None  # the tracked hand's side

    def _near_at(self, f: int, box: Box) -> bool:
        hands = [(h.box, h.side) for h in self.frames[f].hands] if f in self.frames else []
        if f in self.track:
            hands.append((self.track[f], self.side))
        return any(touches(arm_polygon(b, self.size, s), box, self.clearance_px) for b, s in hands)

    def near(self, f: int, box: Box) -> bool:
        return any(self._near_at(g, box) for g in range(f - self.dilate, f + self.dilate + 1))


CANONICAL_PX = 96  # patches are compared at this size (longer side): the same decision at any resolution


def _canonical(box: Box, margin_px: float, size: tuple[int, int]) -> tuple[np.ndarray, tuple[int, int]]:
    """The affine map from frame pixels into a canonical patch of the grown box, and the patch size."""
    x1, y1, x2, y2 = dets.expand_box(box, margin_px, size)
    s = CANONICAL_PX / max(x2 - x1, y2 - y1, 1.0)
    A = np.array([[s, 0, -x1 * s], [0, s, -y1 * s], [0, 0, 1]], np.float64)
    return A, (max(2, int(round((x2 - x1) * s)) + 1), max(2, int(round((y2 - y1) * s)) + 1))


def _gray(img: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.ndim == 3 else img


def sharpness(gray: np.ndarray, box: Box, margin_px: float = 3.0) -> float:
    """Variance of the Laplacian over ``box`` grown by ``margin_px`` (the object's outline is in
    it), at the canonical patch size: motion blur lowers it."""
    h, w = gray.shape[:2]
    A, size = _canonical(box, frame_px(margin_px, w), (w, h))
    patch = cv2.warpAffine(_gray(gray), A[:2], size, flags=cv2.INTER_AREA, borderMode=cv2.BORDER_REPLICATE)
    return float(cv2.Laplacian(patch, cv2.CV_32F).var())


def region_agreement(img_a: np.ndarray, img_b: np.ndarray, H_ab: np.ndarray, box_a: Box,
                     blur_sigma: float = 1.5) -> float:
    """Zero-mean normalised cross-correlation of ``img_a``'s box region with ``img_b`` warped onto
    it by ``H_ab``, both at the canonical patch size and smoothed (so a pixel of misregistration or
    a little blur does not count)."""
    h, w = img_a.shape[:2]
    A, size = _canonical(box_a, frame_px(2.0, w), (w, h))
    a = cv2.warpPerspective(_gray(img_a), A, size, flags=cv2.INTER_AREA, borderMode=cv2.BORDER_REPLICATE)
    b = cv2.warpPerspective(_gray(img_b), A @ np.linalg.inv(H_ab), size, flags=cv2.INTER_LINEAR,
                            borderMode=cv2.BORDER_REPLICATE)
    va = cv2.GaussianBlur(a, (0, 0), blur_sigma).astype(np.float64).ravel()
    vb = cv2.GaussianBlur(b, (0, 0), blur_sigma).astype(np.float64).ravel()
    va, vb = va - va.mean(), vb - vb.mean()
    den = float(np.sqrt((va @ va) * (vb @ vb)))
    return float(va @ vb / den) if den > 1e-9 else float("nan")


@dataclass
class ViewCandidate:
    """One frame whose homography to the contact frame passed its checks."""

    frame: int
    box: Box  # the object box in this frame (the contact box carried by the homography)
    H_to_contact: np.ndarray  # pixels of this frame -> contact frame
    sharpness: float = 0.0
    agreement: float | None = None  # best region agreement with a candidate at another moment
    partner: int | None = None


def score_views(cands: list[ViewCandidate], images: dict[int, np.ndarray], min_separation: int) -> None:
    """Fill each candidate's sharpness and its best agreement with a candidate at least
    ``min_separation`` frames away (a hand moving over the tool does not agree with itself later)."""
    for c in cands:
        c.sharpness = sharpness(images[c.frame], c.box)
    for c in cands:
        best, partner = None, None
        for o in cands:
            if abs(o.frame - c.frame) < min_separation:
                continue
            H_co = np.linalg.inv(o.H_to_contact) @ c.H_to_contact
            v = region_agreement(images[c.frame], images[o.frame], H_co, c.box)
            if np.isfinite(v) and (best is None or v > best):
                best, partner = v, o.frame
        c.agreement, c.partner = best, partner


def choose_view(cands: list[ViewCandidate], min_agreement: float, sharpness_tolerance: float,
                earliest: bool = False) -> tuple[ViewCandidate | None, str]:
    """The clearest agreeing view: candidates whose agreement is at least ``min_agreement`` (or that
    have no partner to compare with, when they are the only one), then the sharpest, preferring the
    nearest to contact among views within ``sharpness_tolerance`` of the sharpest (less camera
    motion, the object as it lies when taken), or with ``earliest`` the farthest from it (the
    reaching hand farther from the tool). Returns (candidate or None, why)."""
    if not cands:
        return None, "no_candidates"
    if len(cands) == 1 or all(c.agreement is None for c in cands):
        return max(cands, key=lambda c: (c.sharpness, c.frame)), "single_view"
    agreeing = [c for c in cands if c.agreement is not None and c.agreement >= min_agreement]
    if not agreeing:
        return None, "views_disagree"
    top = max(c.sharpness for c in agreeing)
    sharp = [c for c in agreeing if c.sharpness >= (1.0 - sharpness_tolerance) * top]
    return (min if earliest else max)(sharp, key=lambda c: c.frame), "agreeing_view"

