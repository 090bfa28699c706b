"""Registering views to the contact frame and choosing one (egomine.mining.views), and the
footprint's later views (egomine.mining.plate.footprint_views), on a synthetic moving camera."""

from __future__ import annotations

from collections import Counter
from dataclasses import replace

import cv2
import numpy as np
import pytest

from egomine.geometry.homography import HomographyLimits, homography_error_px
from egomine.mining.contact import grasp_points
from egomine.mining.plate import PlateConfig, footprint_views, object_mask, plate_config
from egomine.mining.precontact import HomographyConfig, RegionFeatures
from egomine.mining.views import ViewSearch, gather_views, register_views, select_view, view_numbers
from egomine.types import FrameDetections, ObjectDetection

SIZE = (456, 256)
TOOL = (200.0, 110.0, 260.0, 130.0)
# The view search these tests run with (in frames).
SEARCH = ViewSearch(local_scale=3.0, chain_step=6, min_box_iou=0.5, views_scored=2, max_candidates=4, spacing=3,
                    separation=2, min_agreement=0.8, sharpness_tolerance=0.5, chain_max=60, chain_links=2,
                    max_chain_disagreement_px=4.0, fuse_radius=0)


def _shift(f: int) -> np.ndarray:
    """Pixels of the contact frame (100) -> frame f: the camera drifts 0.5 px a frame."""
    return np.array([[1.0, 0.0, 0.5 * (100 - f)], [0.0, 1.0, 0.25 * (100 - f)], [0, 0, 1]])


class _Source:
    size = SIZE

    def __init__(self):
        rng = np.random.default_rng(0)
        base = cv2.GaussianBlur(rng.integers(0, 255, (SIZE[1], SIZE[0], 3), np.uint8), (0, 0), 1.2)
        cv2.rectangle(base, (200, 110), (260, 130), (30, 40, 180), -1)
        self.base = base
        self.covered: set[int] = set()

    def read(self, f: int) -> np.ndarray:
        img = cv2.warpPerspective(self.base, _shift(f), SIZE, borderMode=cv2.BORDER_REFLECT)
        if f in self.covered:  # a hand over the tool
            cv2.ellipse(img, (232, 121), (26, 16), 0, 0, 360, (140, 170, 220), -1)
        return img


def _feats(source: _Source) -> RegionFeatures:
    cfg = HomographyConfig("sift", 0.75, "magsac", 3.0, 4.0, 6.0, HomographyLimits(min_inliers=15))
    frames = {f: FrameDetections(f, (), (ObjectDetection(TOOL, 0.9),)) for f in range(60, 140)}
    return RegionFeatures(source, frames, TOOL, cfg)


def test_views_are_registered_nearest_first_until_enough_passed():
    feats = _feats(_Source())
    cands = [(f, TOOL) for f in (96, 93, 90, 87)]
    regs, rows = register_views(feats, 100, TOOL, cands, seed=0, local_scale=3.0, chain_step=6,
                                min_box_iou=0.5, limit=2)
    assert [r.view.frame for r in regs] == [96, 93] and [r["frame"] for r in rows] == [96, 93]
    for r in regs:
        H_c_to_f = np.linalg.inv(r.view.H_to_contact)
        assert homography_error_px(H_c_to_f, _shift(r.view.frame), TOOL) < 0.5
        assert len(r.matches_contact) == len(r.matches_view) > 0
    # A detected box far from where the contact box lands there: the object moved.
    moved = (300.0, 40.0, 360.0, 60.0)
    _, rows = register_views(feats, 100, TOOL, [(95, moved)], seed=0, local_scale=3.0, chain_step=6,
                             min_box_iou=0.5, limit=1)
    assert rows[0]["rejected"] == "object_moved"


def test_the_chosen_view_is_an_agreeing_one_never_the_one_with_a_hand_over_the_tool():
    source = _Source()
    source.covered = {96}
    feats = _feats(source)
    cands = [(f, TOOL) for f in (96, 93, 90)]
    regs, rows = register_views(feats, 100, TOOL, cands, seed=0, local_scale=3.0, chain_step=6,
                                min_box_iou=0.5, limit=3)
    from egomine.mining.cleanview import score_views

    views = [r.view for r in regs]
    score_views(views, {v.frame: source.read(v.frame) for v in views}, min_separation=2)
    chosen, why, rejected, left = select_view(views, rows, feats, 100, TOOL, SEARCH, annotated=[], seed=0)
    assert chosen is not None and chosen.frame == 93 and why == "agreeing_view"
    assert {r["frame"]: r.get("agreement") for r in rows}[96] < 0.8
    assert "chain_disagreement_px" in next(r for r in rows if r["frame"] == 93)
    # An impossible chain tolerance rejects every view in turn.
    none, _, rej, left = select_view(views, rows, feats, 100, TOOL, replace(SEARCH, max_chain_disagreement_px=-1.0),
                                     annotated=[], seed=0)
    assert none is None and rej["chain_disagreement"] >= 1


def test_footprint_views_register_later_frames_to_the_pre_contact_view():
    source = _Source()
    feats = _feats(source)
    H_c_to_p = _shift(90)
    views, numbers = footprint_views(feats, feats.frames, 100, 90, TOOL, TOOL, H_c_to_p, min_gap=10, k=2,
                                     chain_step=6, seed=0)
    assert len(views) == 2 and not any(k.startswith("plate_rejected") for k in numbers)
    for img, H in views:
        assert img.shape == (SIZE[1], SIZE[0], 3) and np.isfinite(H).all()


def test_grasp_points_fall_back_to_snapping_where_the_hand_covers_nothing():
    solid = np.zeros((SIZE[1], SIZE[0]), bool)
    solid[110:131, 200:261] = True
    hand = np.zeros_like(solid)
    projected = np.array([[190.0, 120.0], [230.0, 120.0]])
    pts, moved, source, covered = grasp_points(solid, hand, (0, 0, 1, 1), np.eye(3), projected,
                                               erode_px=2, min_frac=0.03)
    assert source == "snapped_contour" and covered == 0 and moved.tolist() == [True, False]
    hand[100:140, 240:275] = True
    pts, moved, source, covered = grasp_points(solid, hand, (240, 100, 275, 140), np.eye(3), projected,
                                               erode_px=2, min_frac=0.03)
    assert source != "snapped_contour" and covered > 0 and (pts[:, 0] >= 238).all()


def test_views_disagreeing_at_first_make_the_rest_of_the_pool_registered():
    source = _Source()
    source.covered = {96}
    feats = _feats(source)
    first = [(f, TOOL) for f in (96, 93, 90)]
    regs, rows, path = gather_views(feats, 100, TOOL, first, [], [], SEARCH, seed=0)
    # 96 (a hand over the tool) and 93 disagree, so 90 is registered too, and 93 agrees with it.
    assert path == "clear_of_hands" and [r.view.frame for r in regs] == [96, 93, 90]
    assert all(r.view.agreement is not None for r in regs)
    numbers = view_numbers(regs[1], rows, [r.view for r in regs], 0.8)
    assert numbers["n_inliers"] >= 15 and numbers["views_agreeing"] >= 2 and "frame" not in numbers


def test_where_no_view_clear_of_hands_registers_the_views_near_the_hand_are_tried():
    feats = _feats(_Source())
    near = [(f, TOOL) for f in (90, 88, 86, 84, 82)]
    regs, rows, path = gather_views(feats, 100, TOOL, [], near, [], replace(SEARCH, max_candidates=2, spacing=4),
                                    seed=0)
    # Spread in time (at most 2, at least 4 frames apart), nearest first.
    assert path == "hand_near" and [r.view.frame for r in regs] == [90, 86]
    # Off (stages.precontact.hand_near_views: false), a take without a clear view gets none.
    regs, rows, path = gather_views(feats, 100, TOOL, [], near, [], replace(SEARCH, hand_near=False), seed=0)
    assert regs == [] and rows == [] and path == "clear_of_hands"


class _TakenSource(_Source):
    """The tool is gone from frame 110 on: its place shows the table."""

    def __init__(self):
        super().__init__()
        rng = np.random.default_rng(1)
        self.table = cv2.GaussianBlur(rng.integers(0, 255, (SIZE[1], SIZE[0], 3), np.uint8), (0, 0), 1.2)
        self.table[:100], self.table[140:] = self.base[:100], self.base[140:]
        self.table[:, :190], self.table[:, 270:] = self.base[:, :190], self.base[:, 270:]

    def read(self, f: int) -> np.ndarray:
        if f < 110:
            return super().read(f)
        return cv2.warpPerspective(self.table, _shift(f), SIZE, borderMode=cv2.BORDER_REFLECT)


def test_the_object_mask_is_seeded_by_the_footprint_the_tool_leaves():
    from egomine.backends.segment.classical import ClassicalSegmenter
    from egomine.geometry.masks import box_mask, mask_iou

    feats = _feats(_TakenSource())
    img = feats.image(90)
    kw = dict(union=True, region_scale=6.0, min_gap=10, views=2, chain_step=6, margin_px=6.0, min_diff=18.0,
              min_area_ratio=0.08, min_box_iou=0.5)
    truth = box_mask(img.shape[:2], (205.0, 112.5, 265.0, 132.5))  # the tool, seen in frame 90
    box_p = (201.0, 108.5, 269.0, 136.5)  # its box there, with a detector's slack
    mask, _, source, numbers = object_mask(ClassicalSegmenter(), feats, 100, 90, box_p, TOOL, img, _shift(90),
                                           PlateConfig(use=True, **kw), 0)
    assert source == "plate+segmenter" and numbers["plate_views"] == 2
    assert mask_iou(mask, truth) > 0.6
    _, _, plain, numbers = object_mask(ClassicalSegmenter(), feats, 100, 90, box_p, TOOL, img, _shift(90),
                                       PlateConfig(use=False, **kw), 0)
    assert plain == "segmenter" and numbers == {}


def test_the_plate_settings_come_from_the_stage_parameters_in_frames():
    import stages.precontact
    from egomine.engine.context import Params

    cfg = plate_config(Params(stages.precontact.PARAMS), 50.0, chain_step=5)
    p = stages.precontact.PARAMS
    assert cfg.use is p["plate"] and cfg.union is p["plate_union"] and cfg.chain_step == 5
    assert cfg.min_gap == round(p["plate_min_gap_s"] * 50) and cfg.views == p["plate_views"]
    assert cfg.margin_px == p["hand_margin_px"] and cfg.min_box_iou == p["plate_min_box_iou"]


def test_candidate_pools_try_the_annotated_frame_first_and_keep_the_near_ones_for_the_fallback():
    from egomine.mining.cleanview import HandNearness
    from egomine.mining.views import candidate_pools
    from egomine.types import HandDetection, HandSide, HandState

    def hand(box, state=HandState.NO_CONTACT):
        return HandDetection(box, 0.9, state, HandSide.RIGHT, (0.0, 0.0))

    tool = ObjectDetection(TOOL, 0.9)
    beside = (TOOL[2] + 2.0, TOOL[1], TOOL[2] + 30.0, TOOL[3])  # a hand waiting beside the tool
    frames = {f: FrameDetections(f, (hand(beside),) if f >= 90 else (), (tool,)) for f in range(60, 100)}
    frames[100] = FrameDetections(100, (hand(TOOL, HandState.PORTABLE_OBJECT),), (tool,))
    near = HandNearness(frames, {}, SIZE, 3.0, dilate=0, side=HandSide.RIGHT)
    pools = candidate_pools(frames, 100, HandSide.RIGHT, TOOL, near, {"pre_frame": 95}, max_back=30,
                            max_area_ratio=1.6, max_candidates=3, spacing=4, near_margin=5)
    assert pools.annotated == [95]
    assert [f for f, _ in pools.loose] == list(range(99, 69, -1))  # the contact state only
    assert all(f < 90 for f, _ in pools.strict) and pools.strict[0][0] == 89  # no hand box near the tool
    assert [f for f, _ in pools.first] == [95, 89, 85, 81]  # the annotated frame, then strict ones spread
    assert max(f for f, _ in pools.near) == 95  # at least 5 frames before contact


def test_the_view_search_settings_come_from_the_stage_parameters_in_frames():
    import stages.precontact
    from egomine.engine.context import Params
    from egomine.mining.views import view_search

    p = stages.precontact.PARAMS
    s = view_search(Params(p), 50.0)
    assert s.chain_step == round(p["chain_step_s"] * 50) and s.spacing == round(p["candidate_spacing_s"] * 50)
    assert s.separation == round(p["agreement_separation_s"] * 50) and s.chain_max == round(p["chain_max_s"] * 50)
    assert s.min_agreement == p["min_agreement"] and s.views_scored == p["views_scored"]
    assert s.fuse_radius == round(p["box_fuse_s"] * 50) and s.earliest is p["earliest_view"] is False
    assert view_search(Params({**p, "earliest_view": True}), 50.0).earliest


def test_find_view_chooses_the_agreeing_view_and_names_its_registration():
    from egomine.mining.views import CandidatePools, ViewSearch, find_view

    source = _Source()
    source.covered = {96}
    cands = [(f, TOOL) for f in (96, 93, 90)]
    pools = CandidatePools(loose=cands, strict=cands, first=cands, near=[], annotated=[])
    s = ViewSearch(local_scale=3.0, chain_step=6, min_box_iou=0.5, views_scored=3, max_candidates=3, spacing=3,
                   separation=2, min_agreement=0.8, sharpness_tolerance=0.5, chain_max=60, chain_links=2,
                   max_chain_disagreement_px=4.0, fuse_radius=3)
    feats = _feats(source)
    found = find_view(feats, 100, TOOL, pools, s, seed=0)
    assert found.chosen is not None and found.chosen.frame == 93 and found.why == "agreeing_view"
    assert found.registered.view is found.chosen and found.path == "clear_of_hands"
    assert {r["frame"] for r in found.rows} == {96, 93, 90}
    # The view's box is the fused one: the carried contact box and the detections around the view.
    from egomine.mining import dets
    from egomine.mining.precontact import projected_box

    carried = projected_box(np.linalg.inv(found.chosen.H_to_contact), TOOL)
    fused, n = dets.fused_box(feats.frames, 93, 100, carried, 3)
    assert found.chosen.box == pytest.approx(fused) and next(r for r in found.rows if r["frame"] == 93)["boxes_fused"] == n


def _stage_params(**changes):
    from types import SimpleNamespace

    from stages.precontact import PARAMS

    return SimpleNamespace(**{**PARAMS, "features": "sift", **changes})


def test_the_precontact_search_finds_a_clear_view_before_contact_and_says_why_when_none():
    from egomine.mining.views import no_view_reason, pool_numbers, search_precontact

    frames = {f: FrameDetections(f, (), (ObjectDetection(TOOL, 0.9),)) for f in range(60, 140)}
    contact = {"contact_frame": 100, "object_box": TOOL, "side": 1}
    sv = search_precontact(frames, _Source(), contact, None, _stage_params(), rate=50.0, seed=0)
    assert sv.found is not None and sv.found.chosen is not None and 0 < 100 - sv.found.chosen.frame <= sv.max_back
    assert sv.found.path == "clear_of_hands" and sv.search.chain_step == 5  # 0.1 s at 50 fps
    numbers = pool_numbers(sv.pools, sv.found.chosen.frame)
    assert numbers["candidates"] >= numbers["clear_candidates"] > 0 and numbers["annotated_precontact"] == 0
    # No frame before contact where the object is seen: nothing is searched.
    late = {f: d for f, d in frames.items() if f >= 100}
    assert search_precontact(late, _Source(), contact, None, _stage_params(), rate=50.0, seed=0).found is None
    # Why nothing was chosen, as the stage records it.
    empty = replace(sv.found, chosen=None, views=[], rejected=Counter())
    assert no_view_reason(empty, hand_near=True) == "homography_rejected"
    assert no_view_reason(empty, hand_near=False) == "no_clear_view"
    assert no_view_reason(replace(empty, rejected=Counter(views_disagree=2)), hand_near=False) == "views_disagree"


def test_the_neighbour_for_the_stability_check_is_the_earlier_partner_registered_from_cached_features():
    from egomine.mining.cleanview import ViewCandidate
    from egomine.mining.views import neighbour_view

    feats = _feats(_Source())
    feats.get(93), feats.get(90)  # as the view search left them
    computed = []
    real = feats.get

    def get(f):
        computed.append(f not in feats._cache)
        return real(f)

    feats.get = get
    chosen = ViewCandidate(93, TOOL, np.eye(3), partner=90)
    nb = neighbour_view(feats, chosen, seed=0)
    assert nb["frame"] == 90 and not any(computed)  # no features computed anew
    # The camera drifts 0.5 px and 0.25 px a frame: 93 -> 90 moves the image by (1.5, 0.75).
    H_true = _shift(90) @ np.linalg.inv(_shift(93))
    assert homography_error_px(nb["H_pre_to_neighbour"], H_true, TOOL) < 0.5
    assert neighbour_view(feats, ViewCandidate(93, TOOL, np.eye(3), partner=96), seed=0) is None  # later: the hand
    assert neighbour_view(feats, ViewCandidate(93, TOOL, np.eye(3), partner=None), seed=0) is None
