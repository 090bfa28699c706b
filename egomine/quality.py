"""Per-sample quality in [0, 1] from evidence already in the store (no extra computation).

Each factor maps one number that the stages recorded to [0, 1]; the quality is their geometric
mean, so one bad factor (a weak homography, a snapped point, a low mask score) pulls it down.
"""

from __future__ import annotations

import math
from typing import Any


def _clip(v: float) -> float:
    return 0.0 if not math.isfinite(v) else min(1.0, max(0.0, v))


def factors(pre: dict[str, Any], seg: dict[str, Any], cor: dict[str, Any], contact: dict[str, Any]) -> dict[str, float]:
    """Named factors, each in [0, 1]; the inputs are the stages' recorded numbers."""
    chain = pre.get("chain_disagreement_px")
    out = {
        # Many inliers, a high inlier ratio and a low reprojection error mean a trustworthy H.
        "homography_inliers": _clip(pre.get("n_inliers", 0) / 60.0),
        "homography_inlier_ratio": _clip(pre.get("inlier_ratio", 0.0) / 0.6),
        "homography_reprojection": _clip(1.0 - pre.get("reproj_error_px", 3.0) / 4.0),
        # Agreement of the direct estimate with the chain of consecutive frames.
        "chain_agreement": 0.75 if chain is None else _clip(1.0 - float(chain) / 6.0),
        # Grasp points that had to be snapped into the object were projected off it.
        "points_on_object": _clip(1.0 - pre.get("points_snapped", 0) / max(1, contact.get("points", 5))),
        "contact_points": 1.0 if contact.get("points", 0) >= 3 else 0.5,
        "graspable_mask_score": _clip(seg.get("graspable_score", 0.0)),
        "functional_mask_score": _clip(seg.get("functional_score", 0.0)),
        "correspondence": _clip(cor.get("score", 0.0)) if cor.get("method") != "same_frame" else 0.8,
    }
    return {k: round(v, 4) for k, v in out.items()}


def quality(f: dict[str, float]) -> float:
    vals = [max(1e-3, v) for v in f.values()]
    return round(math.exp(sum(math.log(v) for v in vals) / len(vals)), 4) if vals else 0.0
