"""The functional point on the take's pre-contact view, where it does not come from the use clip's
own frame: the far end of the object from the grasp points, and the checks a point carried from
the use clip passes before it prompts the segmenter.

Grasp and function lie at opposite ends of a tool (seed 5.2.1): a carried point near the grasp
points is a bad match, and the far end stands in for it (``too_near_grasp``). A carried point is the
functional part's extreme pixel, nearest the target, on the outline (often in a gap between tines);
a little way back toward the grasp points it lies on the part itself (``inset_toward``).
"""

from __future__ import annotations

import numpy as np

from egomine.geometry.masks import png_to_mask
from egomine.geometry.sampling import far_end_point, farthest_mask_point


def far_end_method(why: str, method: str) -> str:
    """The correspond method of a point the far end stands in for (``why``: "unmatched" or "guard"),
    naming what the corresponder answered (``method``)."""
    return f"farthest_{why}({method})"


def is_far_end(method: str | None) -> bool:
    """Whether a correspond method names a point the far end stood in for (``far_end_method``)."""
    return str(method or "").startswith("farthest_")


# The far end: object pixels beyond this share of the farthest distance from the grasp points
# (egomine.geometry.sampling.far_end_point), the same in the functional and correspond stages.
FAR_FRAC = 0.3


def far_end_of(pre, far_frac: float = FAR_FRAC) -> tuple[float, float]:
    """The far end of a precontact result ``pre`` (its ``data`` and ``blob``): the middle of the object's
    far end from its grasp points, on the object's own colours (``object_solid``). The functional
    stage's fallback and the point the correspond stage puts in place of one it cannot carry."""
    grasp = np.asarray(pre.data["grasp_points"], np.float64)
    return far_end_point(png_to_mask(pre.blob("object_solid")), grasp, far_frac)


def too_near_grasp(point: np.ndarray, grasp: np.ndarray, mask: np.ndarray, min_separation_frac: float) -> bool:
    """Does ``point`` lie nearer the mean of the ``grasp`` points than ``min_separation_frac`` of the
    distance from it to the farthest pixel of ``mask``?"""
    far = np.asarray(farthest_mask_point(mask, grasp), np.float64)
    centre = grasp.mean(0)
    ratio = float(np.linalg.norm(np.asarray(point) - centre) / max(1e-6, np.linalg.norm(far - centre)))
    return ratio < min_separation_frac


def inset_toward(point: np.ndarray, grasp: np.ndarray, frac: float) -> np.ndarray:
    """``point`` moved ``frac`` of the way toward the mean of the ``grasp`` points."""
    p = np.asarray(point, np.float64)
    return p + frac * (grasp.mean(0) - p)
