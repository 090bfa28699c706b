"""What the precontact stage records of a take: the data the later stages read (the view, its
homography, the object box, the grasp points, the inlier matches for QA) and the numbers the
quality score and a reviewer read (the chosen view's, the candidate pools', the object mask's)."""

from __future__ import annotations

import numpy as np

from egomine.mining.contact import ObjectGrasp
from egomine.mining.reach import Reach
from egomine.mining.views import FoundView, PrecontactSearch, neighbour_view, pool_numbers, view_numbers
from egomine.types import box_area


def rejected_numbers(found: FoundView) -> dict:
    """How many candidates each check rejected, as ``rejected_<reason>`` numbers."""
    return {f"rejected_{k}": v for k, v in found.rejected.items()}


def no_view_numbers(sv: PrecontactSearch) -> dict:
    """The numbers of a take where no view was chosen: the pools' sizes, how many were tried, and why
    each was rejected."""
    return {"candidates": len(sv.pools.loose), "clear_candidates": len(sv.pools.strict),
            "tried": len(sv.pools.first), **rejected_numbers(sv.found)}


def precontact_record(sv: PrecontactSearch, contact_frame: int, H: np.ndarray, obj_mask: np.ndarray,
                      obj_score: float, obj_source: str, plate_numbers: dict, grasp_projected: np.ndarray,
                      grasp: ObjectGrasp, reach: Reach, min_agreement: float, seed: int) -> tuple[dict, dict]:
    """(data, numbers) of the view ``sv`` chose, the object mask found there (``reach``: whether the
    handle it missed was joined), and the grasp on it. ``H``: contact -> view; ``grasp_projected``: the
    contact points carried by it."""
    found, pools = sv.found, sv.pools
    f, box, reg = found.chosen.frame, found.chosen.box, found.registered
    est, pa, pb = reg.estimate, reg.matches_contact, reg.matches_view  # the inlier matches, for QA
    data = {
        "precontact_frame": f, "contact_frame": contact_frame, "H_contact_to_pre": H, "object_box": box,
        "grasp_points_projected": grasp_projected, "grasp_points": grasp.points, "points_snapped": grasp.moved,
        "matches_contact": pa[est.inliers] if len(pa) else [], "matches_pre": pb[est.inliers] if len(pb) else [],
        "object_mask_score": obj_score, "object_mask_source": obj_source,
        "precontact_source": "fho" if f in pools.annotated else "detections", "candidates": found.rows,
        "grasp_source": grasp.source, "covered_px": grasp.covered_px, "object_reach": reach.why,
        "view_choice": found.why, "view_path": found.path,
        # The view the chosen one agreed with, registered to it from the features already computed:
        # where the quality stage re-segments the object (no features computed there anew).
        "stability_neighbour": neighbour_view(sv.feats, found.chosen, seed),
    }
    numbers = view_numbers(reg, found.rows, found.views, min_agreement)
    numbers.update(frames_back=contact_frame - f, points_snapped=int(np.sum(grasp.moved)), **pool_numbers(pools, f),
                   object_mask_area=int(obj_mask.sum()), grip_area=int(grasp.grip.sum()), **plate_numbers,
                   reach_bar_px=reach.bar_px,
                   object_box_fill=float(obj_mask.sum()) / max(1.0, box_area(box)),
                   grasp_from_cover=int(grasp.source != "snapped_contour"), **rejected_numbers(found))
    return data, numbers
