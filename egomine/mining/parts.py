"""Graspable and functional masks from one prompted segmenter, made disjoint."""

from __future__ import annotations

import numpy as np

from egomine.geometry.masks import largest_component


def prompt_points(positives: np.ndarray, negatives: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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
