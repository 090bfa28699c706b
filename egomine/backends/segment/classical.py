"""Classical prompted segmentation (GrabCut + geodesic part split), the no-weights default.

Frames larger than the working size (``work_side``, the longer side, default 640 px) are segmented
on a copy scaled down to it (INTER_AREA), and the masks scaled back up: every pixel parameter here
(margins, gaps, bands, seed radii) is tuned on EPIC's 456x256 frames, and at 1080p a 1 px boundary
band or a 4 px part gap mean a quarter of what they should. Frames at or below the working size take
the path they always took. Where GrabCut in the crop around the box finds nothing in a larger frame,
plain ``cv2.grabCut`` with the box as its rectangle on the whole working-size image is tried, and on
the full-size frame after that: the object mask is never empty where GrabCut itself finds one
(``small_rect_fallback`` does the same for frames at or below the working size, 456x256 EPIC
frames included; off by default so that their output, and the bench measured on them, stay as
they were).

Prompts follow the SAM semantics the stages use: a box and/or points with labels (1 positive,
0 negative). With points and a box, all points are taken to lie on the object (the negatives mark
another part of the same tool): the object is segmented with every point as a foreground seed, then
split between positives and negatives, and the positive part is returned.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from egomine.backends.base import SegmentResult, check_prompt
from egomine.backends.registry import register
from egomine.geometry.segmentation import (
    COARSE_UPSCALE_TO,
    UPSCALE_TO,
    grabcut_rect,
    mask_score,
    refine_boundary,
    segment_in_box,
    split_parts,
)
from egomine.types import Box


def _points_box(points: np.ndarray, shape: tuple[int, ...]) -> Box:
    # The points' extent grown by half of it (at least 24 px): points sit inside the object.
    lo, hi = points.min(axis=0), points.max(axis=0)
    pad = np.maximum(24.0, 0.5 * (hi - lo))
    h, w = shape[:2]
    return (
        float(max(0.0, lo[0] - pad[0])),
        float(max(0.0, lo[1] - pad[1])),
        float(min(w - 1.0, hi[0] + pad[0])),
        float(min(h - 1.0, hi[1] + pad[1])),
    )


class ClassicalSegmenter:
    """``set_image`` once, ``predict`` many times; object masks are cached per (box, point set)."""

    capability = "segment"

    # A 1 px margin: detection boxes are tight, and a wider one lets GrabCut take in table (bench).
    # One GrabCut iteration: with the boundary refinement and the see-through step of the segment
    # stage it meets the bench's accuracy targets at 1.3x the speed of two (easy graspable IoU 0.87
    # either way; functional 0.87 vs 0.89).
    # Boundary pixels re-decided within 1 px by their colour mix (blur halos; bench: hard graspable
    # IoU 0.64 -> 0.69).
    # Parts of the object GrabCut separates (a joint of table colour) are kept within 4 px.
    def __init__(self, iters: int = 1, margin_px: int = 1, refine_band_px: int = 1, part_gap_px: int = 4,
                 refine_threshold: float = 0.6, refine_window_px: int = 9, work_side: int = 640,
                 small_rect_fallback: bool = False, ring_colour_tau: float = 8.0):
        if int(work_side) < 64:
            raise ValueError(f"work_side must be at least 64 px, got {work_side}")
        self.work_side = int(work_side)
        # Frames at or below the working size keep their old output unless this is set (the accuracy
        # bench is measured on them: on 12 `hard` items the fallback changed one contact record).
        self.small_rect_fallback = bool(small_rect_fallback)
        # Box pixels this near (Lab) a colour of the box's surroundings start as background (0: off):
        # a board under the tool that continues beyond a loose detector box is not taken for the tool.
        # Bench at 8 against off, seed 1, 50 a preset, sample part IoU medians graspable / functional
        # and samples with a part < 0.5: wild 0.417 / 0.670 / 64 % -> 0.520 / 0.699 / 55 % (the 4
        # takes it loses were all wrong samples), hard 0.736 / 0.697 / 38 % -> 0.745 / 0.712 / 35 %,
        # easy 0.868 / 0.883 / 12 % -> 0.855 / 0.887 / 6 %.
        self.ring_colour_tau = float(ring_colour_tau)
        self.iters = int(iters)
        self.margin_px = int(margin_px)
        self.part_gap_px = int(part_gap_px)
        self.refine = ({"band_px": int(refine_band_px), "threshold": float(refine_threshold),
                        "window_px": int(refine_window_px)} if refine_band_px > 0 else None)
        self.image: np.ndarray | None = None  # the image segmented: the frame, or its working-size copy
        self.full: np.ndarray | None = None  # the frame as given
        self.scale = 1.0  # working pixels per frame pixel
        self._objects: dict[tuple, tuple[np.ndarray, float]] = {}
        self._splits: dict = {}  # split_parts' step costs and distances for this image

    def set_image(self, image: np.ndarray) -> None:
        if (
            not isinstance(image, np.ndarray)
            or image.dtype != np.uint8
            or image.ndim != 3
            or image.shape[2] != 3
        ):
            raise ValueError("image must be a uint8 BGR array of shape HxWx3")
        h, w = image.shape[:2]
        self.full, self.scale = image, min(1.0, self.work_side / max(h, w))
        if self.scale < 1.0:
            size = (max(1, round(w * self.scale)), max(1, round(h * self.scale)))
            self.image = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
        else:
            self.image = image
        self._objects, self._splits = {}, {}

    # Frame pixels <-> working pixels (OpenCV's resize convention: pixel centres at integers).
    def _to_work(self, pts: np.ndarray) -> np.ndarray:
        return (np.asarray(pts, np.float64) + 0.5) * self.scale - 0.5

    def _box_to_work(self, box: Box) -> Box:
        (x1, y1), (x2, y2) = self._to_work(np.array([box[:2], box[2:]], np.float64))
        return (float(x1), float(y1), float(x2), float(y2))

    def _mask_to_work(self, mask: np.ndarray) -> np.ndarray:
        h, w = self.image.shape[:2]
        return cv2.resize(mask.astype(np.float32), (w, h), interpolation=cv2.INTER_AREA) > 0.5

    def _mask_to_frame(self, mask: np.ndarray) -> np.ndarray:
        """A working-size mask at frame size, its boundary re-decided there within one working pixel."""
        h, w = self.full.shape[:2]
        up = cv2.resize(mask.astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR) > 0.5
        if self.refine is None or not up.any():
            return up
        band = int(np.ceil(1.0 / self.scale))
        window = 2 * int(round(self.refine["window_px"] / self.scale / 2)) + 1
        return refine_boundary(self.full, up, band_px=band, threshold=self.refine["threshold"], window_px=window)

    def _object(self, box: Box, seeds: np.ndarray, negatives: np.ndarray,
                prior: np.ndarray | None = None, upscale_to: int = UPSCALE_TO) -> tuple[np.ndarray, float]:
        # The graspable and functional prompts share box and point set (labels swapped, so in another
        # order): segment once. Seeds are discs stamped into GrabCut's mask, their order is immaterial.
        seeds = seeds[np.lexsort(seeds.T[::-1])] if len(seeds) else seeds
        key = (tuple(round(float(v), 3) for v in box), seeds.round(3).tobytes(), negatives.round(3).tobytes(),
               None if prior is None else hash(np.packbits(prior).tobytes()), upscale_to)
        if key not in self._objects:
            mask, score = segment_in_box(
                self.image,
                box,
                positives=seeds,
                negatives=negatives,
                iters=self.iters,
                margin_px=self.margin_px,
                prior=prior,
                part_gap_px=self.part_gap_px,
                refine=self.refine,
                ring_tau=self.ring_colour_tau,
                upscale_to=upscale_to,
            )
            if not mask.any() and (self.scale < 1.0 or self.small_rect_fallback):
                mask = grabcut_rect(self.image, box)
                score = mask_score(self.image, mask)
            self._objects[key] = (mask, score)
        return self._objects[key]

    def _full_rect_fallback(self, box: Box) -> tuple[np.ndarray, float] | None:
        """Plain GrabCut with the frame-pixel box on the full-size frame (working size found nothing)."""
        if self.scale >= 1.0:
            return None
        mask = grabcut_rect(self.full, box)
        return (mask, mask_score(self.full, mask)) if mask.any() else None

    def predict(
        self,
        points: np.ndarray | None = None,
        labels: np.ndarray | None = None,
        box: Box | None = None,
        multimask: bool = True,
        mask_prior: np.ndarray | None = None,
        coarse: bool = False,
    ) -> SegmentResult:
        if self.image is None:
            raise RuntimeError("call set_image before predict")
        pts, lab, _ = check_prompt(points, labels, box, "predict")
        if box is None:
            box = _points_box(pts, self.full.shape)
        # A coarse region's crop is upsampled less (``COARSE_UPSCALE_TO``).
        upscale_to = COARSE_UPSCALE_TO if coarse else UPSCALE_TO
        if self.scale == 1.0:
            return self._predict(pts, lab, box, mask_prior, upscale_to)
        prior = self._mask_to_work(mask_prior) if mask_prior is not None and mask_prior.any() else None
        r = self._predict(self._to_work(pts).reshape(-1, 2), lab, self._box_to_work(box), prior, upscale_to)
        extra = {**r.extra, "work_scale": self.scale}
        mask = self._mask_to_frame(r.mask)
        if not mask.any() and r.extra.get("path") in ("object", "box_negatives"):
            full = self._full_rect_fallback(box)
            if full is not None:
                return SegmentResult(mask=full[0], score=full[1], extra={**extra, "path": "full_rect"})
        return SegmentResult(mask=mask, score=r.score, extra=extra)

    def _predict(self, pts: np.ndarray, lab: np.ndarray, box: Box, mask_prior: np.ndarray | None,
                 upscale_to: int) -> SegmentResult:
        """``predict`` on the working image, with prompts in its pixels."""
        pos, neg = pts[lab == 1], pts[lab == 0]
        # A prior object mask (e.g. the footprint of egomine.mining.plate) initialises GrabCut's
        # foreground: the colour model then cleans what the prior got wrong.
        prior = mask_prior.astype(bool) if mask_prior is not None and mask_prior.any() else None
        if len(pos) == 0:
            # Only negatives: the object in the box, with the negatives as background strokes.
            mask, score = self._object(box, np.zeros((0, 2)), neg, prior, upscale_to)
            return SegmentResult(mask=mask, score=score, extra={"path": "box_negatives"})
        if prior is not None:
            # With a prior object mask the prompts only choose the part: split it as it is (the
            # mask was already segmented from this frame; a second GrabCut would only drift).
            obj, obj_score = prior, mask_score(self.image, prior)
        else:
            obj, obj_score = self._object(box, pts, np.zeros((0, 2)), upscale_to=upscale_to)
        if len(neg) == 0:
            return SegmentResult(mask=obj, score=obj_score, extra={"path": "object"})
        part, _ = split_parts(self.image, obj, pos, neg, cache=self._splits)
        # The object score, tempered by how well the part itself stands out (edges, colour).
        score = obj_score * mask_score(self.image, part) ** 0.5 if part.any() else 0.0
        return SegmentResult(
            mask=part,
            score=float(score),
            extra={"path": "object_split", "object_score": obj_score, "object_area": int(obj.sum())},
        )


@register("segment", "classical", description="GrabCut in the box + geodesic part split (no weights)",
          version=11)
def make_classical_segmenter(weights: str | None, **config: Any) -> ClassicalSegmenter:
    return ClassicalSegmenter(**config)
