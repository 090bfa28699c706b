"""Contact points: where the hand touches the object in the contact frame (seed 5.2.1)."""

from __future__ import annotations

import numpy as np

from egomine.geometry.masks import largest_contour
from egomine.geometry.sampling import farthest_point_sampling, nearest_to
from egomine.types import Box, box_centre


def contact_points(hand_mask: np.ndarray, overlap: Box, *, n_sample: int, n_keep: int,
                   min_points: int) -> tuple[np.ndarray, str, dict]:
    """Points on the hand contour inside the overlap box: FPS to ``n_sample``, keep the ``n_keep``
    nearest the overlap centre. Falls back to mask pixels in the box, then to the box centre;
    returns (points (K,2), path, numbers)."""
    x1, y1, x2, y2 = overlap
    centre = np.array(box_centre(overlap), np.float32)
    contour = largest_contour(hand_mask) if hand_mask.any() else np.zeros((0, 2), np.int32)
    inside = contour[(contour[:, 0] >= x1) & (contour[:, 0] <= x2) & (contour[:, 1] >= y1) & (contour[:, 1] <= y2)]
    numbers = {"contour_points": len(contour), "contour_in_overlap": len(inside)}
    if len(inside) >= min_points:
        pts, path = inside.astype(np.float32), "contour"
    else:
        ys, xs = np.nonzero(hand_mask[int(max(0, y1)):int(y2) + 1, int(max(0, x1)):int(x2) + 1])
        if len(xs) >= min_points:
            pts = np.stack([xs + int(max(0, x1)), ys + int(max(0, y1))], 1).astype(np.float32)
            path = "mask_in_overlap"
        else:
            return centre[None], "overlap_centre", numbers
    # Start FPS at the point nearest the centre: deterministic and independent of contour order.
    start = int(np.argmin(((pts - centre) ** 2).sum(1)))
    sampled = pts[farthest_point_sampling(pts, min(n_sample, len(pts)), start=start)]
    kept = sampled[nearest_to(sampled, centre, min(n_keep, len(sampled)))]
    return kept, path, numbers
