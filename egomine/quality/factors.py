"""The factors of a mined sample's quality, each in [0, 1], and their weighted geometric mean.

Each factor maps one number to [0, 1]. The first group comes from the numbers the stages recorded
(``factors(pre, seg, cor, contact)`` alone still works, for a store without a ``quality`` stage);
the second from ``evidence``: checks the ``quality`` stage recomputes from stored data (see
``egomine.quality.evidence``), which catch what the recorded numbers cannot — a stored homography
that does not fit its own matches or the images, masks that moved off their prompts, masks that
change when the same prompts are segmented a few frames away.

Only the factors that judge the result itself are scored (``SCORED``): how well each part mask
stands out, the recomputed checks, the clean view's agreement with another moment, how much of its
detector box the object mask spans. The estimators'
self-reports (inlier counts and ratios, reprojection on their own fit, box matches, mask fill, flags
of the path taken) stay in the record for inspection: in the geometric mean they ranked samples worse
(rank AUC for "both part IoUs >= 0.5", calibration set, seed 11, easy+hard+wild: 0.69 with them, 0.76
without; bench set, seed 1: 0.83 -> 0.87, and better on each preset). The geometric mean lets one bad
factor pull it down hard; recomputed checks weigh double because they test the result rather than
an estimator's self-report. The stored homography's error on its own matches (``stored_transfer``)
re-reads the estimator's fit, and is kept out the same way: where the homography passed its limits,
samples go wrong through their masks, and it ranked them backwards (rank AUC 0.37-0.57 alone on the
bench's presets and draws); without it the calibration set's pooled AUC went 0.930 -> 0.935, better
on `wild` in each of its three seeds. ``egomine.quality.calibration`` turns it into a probability.
"""

from __future__ import annotations

import math
from typing import Any

NEUTRAL = 0.75  # a check that could not be made neither rewards nor condemns
FLOOR = 0.02  # so a single zero factor does not erase how good everything else is
SCORED = frozenset({"graspable_mask_score", "functional_mask_score", "graspable_stability", "functional_stability",
                    "points_on_object", "prompts_in_masks", "photometric_agreement",
                    "view_agreement", "chain_agreement", "mask_spans_box"})
WEIGHTS = {"photometric_agreement": 2.0, "prompts_in_masks": 2.0,
           "graspable_stability": 2.0, "functional_stability": 2.0}


def _clip(v: float | None, default: float = NEUTRAL) -> float:
    if v is None or not math.isfinite(v):
        return default
    return min(1.0, max(0.0, float(v)))


def _num(d: dict[str, Any], key: str) -> float | None:
    v = d.get(key)
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else None


def factors(pre: dict[str, Any], seg: dict[str, Any], cor: dict[str, Any], contact: dict[str, Any],
            evidence: dict[str, Any] | None = None) -> dict[str, float]:
    """Named factors, each in [0, 1]. ``pre``, ``seg``, ``contact``: the stages' recorded numbers;
    ``cor``: the correspond data (or numbers); ``evidence``: the quality stage's recomputed checks."""
    chain = _num(pre, "chain_disagreement_px")
    reproj = _num(pre, "reproj_error_px")
    out = {
        # Saturating: 20 inliers is decent, 60 is plenty.
        "homography_inliers": 1.0 - math.exp(-(_num(pre, "n_inliers") or 0.0) / 20.0),
        "homography_inlier_ratio": _clip((_num(pre, "inlier_ratio") or 0.0) / 0.6),
        "homography_reprojection": _clip(1.0 - (3.0 if reproj is None else reproj) / 4.0),
        # Agreement of the direct estimate with the chain of consecutive frames.
        "chain_agreement": NEUTRAL if chain is None else _clip(1.0 - chain / 6.0),
        "box_match": _clip(((_num(pre, "box_match_iou") or 0.5) - 0.3) / 0.6),
        "contact_points": 1.0 if (_num(contact, "points") or 0) >= 3 else 0.5,
        "graspable_mask_score": _clip(_num(seg, "graspable_score"), 0.0),
        "functional_mask_score": _clip(_num(seg, "functional_score"), 0.0),
        "correspondence": 0.8 if cor.get("method") == "same_frame" else _clip(_num(cor, "score"), 0.0),
    }
    # The clean-view evidence of precontact (egomine.mining.cleanview): the object region's agreement
    # with another view, and how many views agreed at all.
    agreement = _num(pre, "agreement")
    out["view_agreement"] = NEUTRAL if agreement is None else _clip((agreement - 0.5) / 0.5)
    agreeing = _num(pre, "views_agreeing")
    out["views_agreeing"] = NEUTRAL if agreeing is None else _clip(agreeing / 3.0)
    # How much of its box the object mask fills: a thin diagonal tool fills little, but a mask that
    # fills almost nothing lost the tool and one that fills the whole box took in the table.
    fill = _num(pre, "object_box_fill")
    out["mask_not_tiny"] = NEUTRAL if fill is None else _clip(fill / 0.1)
    out["mask_not_box"] = NEUTRAL if fill is None else _clip((1.0 - fill) / 0.3)
    out["footprint"] = 1.0 if (_num(pre, "plate_views") or 0) >= 2 and "plate_rejected_area" not in pre else 0.5
    out["grasp_from_cover"] = 1.0 if _num(pre, "grasp_from_cover") else 0.5
    ev = evidence or {}
    if "snap_distance_rel" in ev:
        # Grasp points come from the hand's contour, so some snapping is normal; snapping across the object is not.
        out["points_on_object"] = math.exp(-max(0.0, _num(ev, "snap_distance_rel") or 0.0) / 0.4)
    else:
        n = max(1.0, _num(contact, "points") or 5.0)
        out["points_on_object"] = _clip(1.0 - (_num(pre, "points_snapped") or 0.0) / n / 2.0)
    if evidence is not None:
        t = _num(ev, "stored_transfer_px")
        out["stored_transfer"] = 0.0 if t is None or not math.isfinite(t) else _clip(1.0 - t / 4.0)
        out["photometric_agreement"] = _clip(((_num(ev, "photometric_ncc") or math.nan) - 0.3) / 0.6)
        out["hand_clearance"] = _clip(1.0 - (_num(ev, "hand_overlap") or 0.0))
        out["prompts_in_masks"] = _clip(_num(ev, "prompts_in_masks"))
        out["graspable_stability"] = _clip(_num(ev, "graspable_iou"))
        out["functional_stability"] = _clip(_num(ev, "functional_iou"))
        # A tool spans its detector box (its two ends sit in opposite corners): an object mask whose own
        # box meets the detector's at IoU 0.5 or less lost a part; jittered boxes of a right mask meet
        # it at 0.75-0.95.
        span = _num(ev, "object_box_span")
        out["mask_spans_box"] = NEUTRAL if span is None else _clip((span - 0.5) / 0.5)
    return {k: round(v, 4) for k, v in out.items()}


def scored(f: dict[str, float]) -> dict[str, float]:
    """The factors of ``f`` that the quality score is made of (``SCORED``)."""
    return {k: v for k, v in f.items() if k in SCORED}


def geometric_quality(f: dict[str, float]) -> float:
    """Weighted geometric mean of the factors (0 for none); ``quality`` takes it over ``scored(f)``."""
    if not f:
        return 0.0
    wsum = sum(WEIGHTS.get(k, 1.0) for k in f)
    logs = sum(WEIGHTS.get(k, 1.0) * math.log(max(FLOOR, v)) for k, v in f.items())
    return round(math.exp(logs / wsum), 4)
