"""A sample's crops: the object box grown by a share of its size, in whole pixels, and the relative
depth over a crop."""

from __future__ import annotations

import numpy as np

from egomine.backends.base import DepthEstimator
from egomine.mining.dets import expand_box
from egomine.types import Box


def crop_box(box: Box, margin: float, size: tuple[int, int]) -> tuple[int, int, int, int]:
    """``box`` grown by ``margin`` times its longer side, inside the frame, as slice bounds
    ``(x1, y1, x2, y2)``: outward to whole pixels, the ends exclusive (``image[y1:y2, x1:x2]``)."""
    m = margin * max(box[2] - box[0], box[3] - box[1])
    x1, y1, x2, y2 = expand_box(box, m, size)
    return int(np.floor(x1)), int(np.floor(y1)), int(np.ceil(x2)) + 1, int(np.ceil(y2)) + 1


def crop_depth(estimator: DepthEstimator, crop_bgr: np.ndarray) -> np.ndarray:
    """uint16 relative depth of the crop: the estimator's output min-max normalised, 65535 = farthest."""
    d = np.asarray(estimator.predict(crop_bgr), np.float64)
    lo, hi = float(d.min()), float(d.max())
    rel = (d - lo) / (hi - lo) if hi - lo > 1e-12 else np.zeros_like(d)
    return np.round(rel * 65535.0).astype(np.uint16)
