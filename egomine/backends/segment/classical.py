"""Classical prompted segmentation (GrabCut + geodesic part split), the no-weights default.

Prompts follow the SAM semantics the stages use: a box and/or points with labels (1 positive,
0 negative). With points and a box, all points are taken to lie on the object (the negatives mark
another part of the same tool): the object is segmented with every point as a foreground seed, then
split between positives and negatives, and the positive part is returned.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from egomine.backends.base import SegmentResult, check_prompt
from egomine.backends.registry import register
from egomine.geometry.segmentation import mask_score, segment_in_box, split_parts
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
                 refine_threshold: float = 0.6, refine_window_px: int = 9):
        self.iters = int(iters)
        self.margin_px = int(margin_px)
        self.part_gap_px = int(part_gap_px)
        self.refine = ({"band_px": int(refine_band_px), "threshold": float(refine_threshold),
                        "window_px": int(refine_window_px)} if refine_band_px > 0 else None)
        self.image: np.ndarray | None = None
        self._objects: dict[tuple, tuple[np.ndarray, float]] = {}

    def set_image(self, image: np.ndarray) -> None:
        if (
            not isinstance(image, np.ndarray)
            or image.dtype != np.uint8
            or image.ndim != 3
            or image.shape[2] != 3
        ):
            raise ValueError("image must be a uint8 BGR array of shape HxWx3")
        self.image = image
        self._objects = {}

    def _object(self, box: Box, seeds: np.ndarray, negatives: np.ndarray,
                prior: np.ndarray | None = None) -> tuple[np.ndarray, float]:
        # The graspable and functional prompts share box and point set (labels swapped, so in another
        # order): segment once. Seeds are discs stamped into GrabCut's mask, their order is immaterial.
        seeds = seeds[np.lexsort(seeds.T[::-1])] if len(seeds) else seeds
        key = (tuple(round(float(v), 3) for v in box), seeds.round(3).tobytes(), negatives.round(3).tobytes(),
               None if prior is None else hash(np.packbits(prior).tobytes()))
        if key not in self._objects:
            self._objects[key] = segment_in_box(
                self.image,
                box,
                positives=seeds,
                negatives=negatives,
                iters=self.iters,
                margin_px=self.margin_px,
                prior=prior,
                part_gap_px=self.part_gap_px,
                refine=self.refine,
            )
        return self._objects[key]

    def predict(
        self,
        points: np.ndarray | None = None,
        labels: np.ndarray | None = None,
        box: Box | None = None,
        multimask: bool = True,
        mask_prior: np.ndarray | None = None,
    ) -> SegmentResult:
        if self.image is None:
            raise RuntimeError("call set_image before predict")
        pts, lab, _ = check_prompt(points, labels, box, "predict")
        pos, neg = pts[lab == 1], pts[lab == 0]
        # A prior object mask (e.g. the footprint of egomine.mining.plate) initialises GrabCut's
        # foreground: the colour model then cleans what the prior got wrong.
        prior = mask_prior.astype(bool) if mask_prior is not None and mask_prior.any() else None
        if box is None:
            box = _points_box(pts, self.image.shape)
        if len(pos) == 0:
            # Only negatives: the object in the box, with the negatives as background strokes.
            mask, score = self._object(box, np.zeros((0, 2)), neg, prior)
            return SegmentResult(mask=mask, score=score, extra={"path": "box_negatives"})
        if prior is not None:
            # With a prior object mask the prompts only choose the part: split it as it is (the
            # mask was already segmented from this frame; a second GrabCut would only drift).
            obj, obj_score = prior, mask_score(self.image, prior)
        else:
            obj, obj_score = self._object(box, pts, np.zeros((0, 2)))
        if len(neg) == 0:
            return SegmentResult(mask=obj, score=obj_score, extra={"path": "object"})
        part, _ = split_parts(self.image, obj, pos, neg)
        # The object score, tempered by how well the part itself stands out (edges, colour).
        score = obj_score * mask_score(self.image, part) ** 0.5 if part.any() else 0.0
        return SegmentResult(
            mask=part,
            score=float(score),
            extra={"path": "object_split", "object_score": obj_score, "object_area": int(obj.sum())},
        )


@register("segment", "classical", description="GrabCut in the box + geodesic part split (no weights)",
          version=9)
def make_classical_segmenter(weights: str | None, **config: Any) -> ClassicalSegmenter:
    return ClassicalSegmenter(**config)
