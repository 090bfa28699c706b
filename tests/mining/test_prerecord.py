"""What the precontact stage records of a take (egomine.mining.prerecord)."""

from __future__ import annotations

from collections import Counter
from dataclasses import replace

import numpy as np

from egomine.geometry.masks import box_mask
from egomine.mining.contact import ObjectGrasp
from egomine.mining.prerecord import no_view_numbers, precontact_record
from egomine.mining.reach import Reach
from egomine.mining.views import search_precontact
from egomine.types import FrameDetections, ObjectDetection
from tests.mining.test_views import SIZE, TOOL, _Source, _stage_params


def _search():
    frames = {f: FrameDetections(f, (), (ObjectDetection(TOOL, 0.9),)) for f in range(60, 140)}
    contact = {"contact_frame": 100, "object_box": TOOL, "side": 1}
    return search_precontact(frames, _Source(), contact, None, _stage_params(), rate=50.0, seed=0)


def test_the_record_holds_the_view_the_object_and_the_grasp_downstream_stages_read():
    sv = _search()
    chosen = sv.found.chosen
    H = np.linalg.inv(chosen.H_to_contact)
    obj = box_mask(SIZE[::-1], chosen.box)
    points = np.array([[210.0, 120.0], [215.0, 121.0]])
    grasp = ObjectGrasp(solid=obj, grip=obj, points=points, moved=np.array([False, True]), source="finger_cover",
                        covered_px=12)
    reach = Reach(obj, "bar", 12.0)
    data, numbers = precontact_record(sv, 100, H, obj, 0.7, "segmenter", {"plate_views": 0}, points, grasp, reach,
                                      0.8, 0)
    assert data["object_reach"] == "bar" and numbers["reach_bar_px"] == 12.0
    assert data["precontact_frame"] == chosen.frame and data["object_box"] == chosen.box
    assert data["grasp_points"] is points and data["object_mask_source"] == "segmenter"
    assert data["candidates"] is sv.found.rows and data["view_path"] == "clear_of_hands"
    assert len(data["matches_contact"]) == len(data["matches_pre"]) == sv.found.registered.estimate.n_inliers
    assert numbers["frames_back"] == 100 - chosen.frame and numbers["points_snapped"] == 1
    assert numbers["grasp_from_cover"] == 1 and numbers["plate_views"] == 0
    x1, y1, x2, y2 = chosen.box
    assert abs(numbers["object_box_fill"] - obj.sum() / ((x2 - x1) * (y2 - y1))) < 1e-9
    assert numbers["candidates"] == len(sv.pools.loose) and numbers["views_agreeing"] >= 1


def test_a_take_without_a_view_records_its_pools_and_why_each_candidate_fell():
    sv = _search()
    sv = replace(sv, found=replace(sv.found, chosen=None, rejected=Counter(too_few_matches=3, views_disagree=1)))
    numbers = no_view_numbers(sv)
    assert numbers == {"candidates": len(sv.pools.loose), "clear_candidates": len(sv.pools.strict),
                       "tried": len(sv.pools.first), "rejected_too_few_matches": 3, "rejected_views_disagree": 1}
