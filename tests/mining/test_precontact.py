"""Pre-contact frames and the homographies behind them (egomine.mining.precontact), on crafted
detections and a synthetic camera over a textured table."""

from __future__ import annotations

from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from egomine.geometry.homography import HomographyLimits, homography_error_px
from egomine.mining.cleanview import arm_polygon
from egomine.mining.dets import fused_box
from egomine.mining.precontact import (
    HomographyConfig,
    RegionFeatures,
    box_match_iou,
    candidate_frames,
    chain_disagreement_px,
    chain_frames,
    homography_config,
    masked_homography,
    projected_box,
    region_features,
    spread,
    union_box,
)
from egomine.types import FrameDetections, HandDetection, HandSide, HandState, ObjectDetection, box_iou

SIZE = (456, 256)
TOOL = (200.0, 110.0, 260.0, 130.0)
CFG = HomographyConfig("sift", 0.75, "magsac", 3.0, 4.0, 6.0, HomographyLimits(min_inliers=15))


def _table(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur(rng.integers(0, 255, (SIZE[1], SIZE[0], 3), np.uint8), (0, 0), 1.2)
    cv2.rectangle(img, (200, 110), (260, 130), (30, 40, 180), -1)
    return img


def _shift(f: int, dx: float = 0.5, dy: float = 0.25) -> np.ndarray:
    """Pixels of the contact frame (100) -> frame f: the camera drifts (dx, dy) px a frame."""
    return np.array([[1.0, 0.0, dx * (100 - f)], [0.0, 1.0, dy * (100 - f)], [0, 0, 1]])


class _Source:
    """Frames of a camera drifting over the table; ``raised`` frames see the region near the tool
    move as a second plane (a board under it) that drifts the other way."""

    size = SIZE

    def __init__(self, raised: bool = False):
        self.base, self.raised, self.reads = _table(), raised, []
        self.blank: set[int] = set()

    def read(self, f: int) -> np.ndarray:
        self.reads.append(f)
        if f in self.blank:
            return np.full((SIZE[1], SIZE[0], 3), 128, np.uint8)
        img = cv2.warpPerspective(self.base, _shift(f), SIZE, borderMode=cv2.BORDER_REFLECT)
        if self.raised:
            board = cv2.warpPerspective(self.base, _shift(f, -0.5, 0.0), SIZE, borderMode=cv2.BORDER_REFLECT)
            img[95:146, 165:296] = board[95:146, 165:296]
        return img


def _feats(source: _Source, cfg: HomographyConfig = CFG) -> RegionFeatures:
    frames = {f: FrameDetections(f, (), (ObjectDetection(TOOL, 0.9),)) for f in range(60, 140)}
    return RegionFeatures(source, frames, TOOL, cfg)


def _hand(box, state=HandState.NO_CONTACT) -> HandDetection:
    return HandDetection(tuple(box), 0.9, state, HandSide.RIGHT, (0.0, 0.0))


def test_candidates_skip_contact_and_hands_near_the_object_and_take_a_matching_detected_box():
    jittered = (202.0, 111.0, 262.0, 131.0)
    frames = {f: FrameDetections(f, (_hand((300.0, 150.0, 340.0, 190.0)),), (ObjectDetection(jittered, 0.9),))
              for f in range(80, 100)}
    frames[98] = FrameDetections(98, (_hand((300.0, 150.0, 340.0, 190.0), HandState.PORTABLE_OBJECT),),
                                 frames[98].objects)  # the active hand already holds something
    frames[97] = FrameDetections(97, (_hand((255.0, 125.0, 290.0, 160.0)),), frames[97].objects)  # over the tool
    frames[96] = FrameDetections(96, frames[96].hands, (ObjectDetection((20.0, 20.0, 40.0, 40.0), 0.9),))
    cands = candidate_frames(frames, 100, HandSide.RIGHT, TOOL, max_back=10)
    got = dict(cands)
    assert [f for f, _ in cands] == [99, 96, 95, 94, 93, 92, 91, 90]  # nearest first; 100 - 10 is the last
    assert got[99] == jittered  # the detected box that matches the contact box
    assert got[96] == TOOL  # no matching detection there: the contact box itself
    # Without the hand check only the contact state rules a frame out.
    loose = candidate_frames(frames, 100, HandSide.RIGHT, TOOL, max_back=10, check_hands=False)
    assert 97 in dict(loose) and 98 not in dict(loose)
    # A detected box of very different size is no match, however it overlaps.
    frames[95] = FrameDetections(95, frames[95].hands, (ObjectDetection((190.0, 100.0, 290.0, 160.0), 0.9),))
    assert dict(candidate_frames(frames, 100, HandSide.RIGHT, TOOL, max_back=10))[95] == TOOL


def test_spread_keeps_the_nearest_candidates_at_least_min_gap_apart():
    box = TOOL
    cands = [(f, box) for f in (99, 98, 97, 95, 94, 90, 89, 80)]
    assert [f for f, _ in spread(cands, k=3, min_gap=3)] == [99, 95, 90]
    assert [f for f, _ in spread(cands, k=10, min_gap=3)] == [99, 95, 90, 80]
    assert spread(cands, k=2, min_gap=1) == cands[:2]
    assert spread([], 3, 3) == []


def test_the_fused_box_of_a_still_object_is_nearer_the_truth_than_its_jittered_detections():
    rng = np.random.default_rng(3)
    truth = np.array([200.0, 100.0, 220.0, 160.0])  # a thin handle: a few px of jitter is a third of its width
    frames, single = {}, []
    for f in range(90, 110):
        jittered = tuple(truth + rng.normal(0.0, 3.0, 4))
        other = ObjectDetection((300.0, 40.0, 360.0, 90.0), 0.9)  # another object: never an estimate
        frames[f] = FrameDetections(f, [], [other, ObjectDetection(jittered, 0.9)])
        single.append(box_iou(jittered, tuple(truth)))
    carried = tuple(truth + np.array([4.0, -3.0, 5.0, 4.0]))
    fused, n = fused_box(frames, 100, 105, carried, radius=6)
    assert n == 1 + 11  # the carried box and frames 94..104 (the contact frame 105 and later excluded)
    assert box_iou(fused, tuple(truth)) > max(np.median(single), box_iou(carried, tuple(truth))) + 0.05
    # Radius 0: the carried box and the one detected in the frame itself, halfway between them.
    own = frames[100].objects[1].box
    assert fused_box(frames, 100, 105, carried, radius=0)[0] == pytest.approx(tuple((np.add(carried, own)) / 2))
    # No detection near enough in time: the carried box alone.
    assert fused_box({}, 100, 105, carried, radius=6) == (carried, 1)


def test_union_and_projected_boxes():
    assert union_box((0.0, 5.0, 10.0, 20.0), (3.0, 1.0, 15.0, 12.0)) == (0.0, 1.0, 15.0, 20.0)
    assert projected_box(_shift(90), TOOL) == pytest.approx((205.0, 112.5, 265.0, 132.5))
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0, 0, 1]])
    x1, y1, x2, y2 = projected_box(rot, (0.0, 0.0, 10.0, 10.0))  # the bounding box of the turned square
    assert (x1, y1, x2, y2) == pytest.approx((-10 * s, 0.0, 10 * c, 10 * (s + c)))
    assert box_match_iou(_shift(90), TOOL, (205.0, 112.5, 265.0, 132.5)) == pytest.approx(1.0)
    assert box_match_iou(_shift(90), TOOL, TOOL) < 1.0


def test_region_features_lie_in_the_region_away_from_hands_and_with_arms_away_from_the_forearm():
    img = _table()
    hand = (230.0, 60.0, 260.0, 90.0)
    region = (150.0, 40.0, 320.0, 200.0)
    feats = region_features(img, [hand], region, CFG)
    p = feats.points
    assert len(p) > 50
    assert ((p[:, 0] >= 150) & (p[:, 0] <= 321) & (p[:, 1] >= 40) & (p[:, 1] <= 201)).all()
    m = CFG.hand_margin_px
    inside = (p[:, 0] > hand[0] - m) & (p[:, 0] < hand[2] + m) & (p[:, 1] > hand[1] - m) & (p[:, 1] < hand[3] + m)
    assert not inside.any()
    below = (p[:, 0] > 235) & (p[:, 0] < 255) & (p[:, 1] > 110)
    assert below.any()  # without arms the band down to the bottom edge keeps its features
    armed = region_features(img, [hand], region, CFG, arms=True).points
    poly = arm_polygon(hand, SIZE).astype(np.float32)
    assert all(cv2.pointPolygonTest(poly, (float(x), float(y)), False) < 0 for x, y in armed)
    assert len(armed) < len(p)


def test_homography_config_reads_the_stage_parameters():
    p = SimpleNamespace(features="orb", ratio=0.8, estimator="ransac", threshold_px=2.0, region_scale=5.0,
                        hand_margin_px=4.0, min_inliers=12, min_inlier_ratio=0.3, max_reproj_px=2.5,
                        max_scale_change=1.5)
    cfg = homography_config(p)
    assert (cfg.method, cfg.ratio, cfg.estimator, cfg.threshold_px, cfg.region_scale, cfg.hand_margin_px) == (
        "orb", 0.8, "ransac", 2.0, 5.0, 4.0)
    lim = cfg.limits
    assert (lim.min_inliers, lim.min_inlier_ratio, lim.max_reproj_px, lim.max_scale_change) == (12, 0.3, 2.5, 1.5)


def test_features_are_computed_once_per_frame():
    source = _Source()
    feats = _feats(source)
    assert feats.get(90) is feats.get(90)
    feats.homography(100, 90, seed=0)
    assert source.reads.count(90) == 1 and source.reads.count(100) == 1


def test_the_homography_near_the_object_is_the_plane_it_rests_on():
    source = _Source(raised=True)  # the tool lies on a board that moves unlike the wide table
    wide = HomographyConfig("sift", 0.75, "magsac", 3.0, 6.0, 6.0, HomographyLimits(min_inliers=15))
    feats = _feats(source, wide)  # the board is a small part of the region: the table dominates
    est, pa, pb = feats.homography(100, 90, seed=0)
    assert homography_error_px(est.H, _shift(90), TOOL) < 1.0  # the wide region: the table
    near, na, nb, fit = feats.homography_near(100, 90, 0, TOOL, local_scale=2.0)
    assert fit == "local" and len(na) == len(nb) < len(pa)
    assert homography_error_px(near.H, _shift(90, -0.5, 0.0), TOOL) < 1.0  # the board's
    assert feats.homography_near(100, 90, 0, TOOL, local_scale=0.0)[3] == "wide"  # off
    # Too few matches near the box: the wide estimate.
    assert feats.homography_near(100, 90, 0, (200.0, 110.0, 202.0, 112.0), local_scale=1.0)[3] == "wide"


def test_a_chain_of_checked_links_composes_to_the_direct_homography_and_fails_at_a_bad_link():
    source = _Source()
    feats = _feats(source)
    H, weakest = feats.checked_chain([100, 96, 92, 88], seed=0, box=TOOL)
    assert homography_error_px(H, _shift(88), TOOL) < 1.0 and weakest["n_inliers"] >= 15
    assert homography_error_px(feats.chain([100, 94, 88], 0), _shift(88), TOOL) < 1.0
    source.blank = {92}  # a frame without texture: no features, no model
    feats = _feats(source)
    H, numbers = feats.checked_chain([100, 96, 92, 88], seed=0, box=TOOL)
    assert H is None and numbers["chain_reason"]
    assert feats.chain([100, 92, 88], 0) is None


def test_masked_homography_registers_two_images_and_rejects_one_without_features():
    a = _table()
    H_true = _shift(90)
    b = cv2.warpPerspective(a, H_true, SIZE, borderMode=cv2.BORDER_REFLECT)
    b_box = projected_box(H_true, TOOL)
    est, reason, numbers, pa, pb = masked_homography(a, b, TOOL, b_box, [], [], CFG, seed=0)
    assert reason is None and homography_error_px(est.H, H_true, TOOL) < 1.0 and len(pa) == len(pb)
    blank = np.full_like(a, 128)
    assert masked_homography(a, blank, TOOL, b_box, [], [], CFG, seed=0)[1] is not None


def test_chain_frames_run_evenly_from_contact_back_to_the_view():
    assert chain_frames(100, 90, links=2) == [100, 95, 90]
    assert chain_frames(100, 98, links=4) == [100, 99, 98]  # never more links than frames
    assert chain_frames(100, 91, links=1) == [100, 91]
    H = _shift(90)
    assert chain_disagreement_px(H, None, TOOL) == float("inf")
    assert chain_disagreement_px(H, H, TOOL) == pytest.approx(0.0)
    assert chain_disagreement_px(H, _shift(88), TOOL) == pytest.approx(np.hypot(1.0, 0.5))
