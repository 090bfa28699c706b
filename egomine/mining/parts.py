"""Graspable and functional masks from one prompted segmenter, made disjoint."""

from __future__ import annotations

import numpy as np

from egomine.backends.base import Segmenter, SegmentResult
from egomine.geometry.masks import largest_component
from egomine.types import Box


def segment_parts(seg: Segmenter, image: np.ndarray, grasp: np.ndarray, func: np.ndarray, box: Box,
                  prior: np.ndarray | None = None) -> tuple[SegmentResult, SegmentResult, np.ndarray, np.ndarray]:
    """The two parts of the object in ``box``, from one embedding of ``image``: graspable with the
    grasp points positive and the functional points negative, functional the other way round, then
    made disjoint. ``prior``: where the object is known to lie. Returns (graspable result,
    functional result, graspable mask, functional mask); the results keep the segmenter's scores.
    The segment stage and the quality evidence (the same prompts in neighbouring frames) both call
    it, so the check re-segments exactly as the stage did."""
    seg.set_image(image)
    g = seg.predict(*prompt_points(grasp, func), box=box, multimask=True, mask_prior=prior)
    f = seg.predict(*prompt_points(func, grasp), box=box, multimask=True, mask_prior=prior)
    gm, fm = disjoint(g.mask, f.mask, grasp, func)
    return g, f, gm, fm


def prompt_points(positives: np.ndarray, negatives: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positive then negative points, and their labels (1, 0), as a segmenter prompt."""
    pts = np.concatenate([positives, negatives]).astype(np.float64)
    labels = np.concatenate([np.ones(len(positives), np.int64), np.zeros(len(negatives), np.int64)])
    return pts, labels


def disjoint(a: np.ndarray, b: np.ndarray, seeds_a: np.ndarray, seeds_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Give each pixel both masks claim to the mask whose nearest seed is closer."""
    both = a & b
    if both.any():
        ys, xs = np.nonzero(both)
        p = np.stack([xs, ys], 1).astype(np.float64)
        da = np.min(np.linalg.norm(p[:, None] - seeds_a[None], axis=2), axis=1)
        db = np.min(np.linalg.norm(p[:, None] - seeds_b[None], axis=2), axis=1)
        a, b = a.copy(), b.copy()
        a[ys[da > db], xs[da > db]] = False
        b[ys[da <= db], xs[da <= db]] = False
    return (largest_component(a) if a.any() else a), (largest_component(b) if b.any() else b)
