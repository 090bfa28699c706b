"""The sample-level judge of egomine.bench.evaluate on crafted inputs: AUC, un-cropping, scoring, summary."""

from __future__ import annotations

import math

import numpy as np
import pytest

from egomine.bench.evaluate import Accuracy, SampleAccuracy, rank_auc, score_sample, uncrop


def test_rank_auc_by_hand():
    # Pairs (pos, neg): (0.35 vs 0.1) win, (0.35 vs 0.4) lose, (0.8 vs both) win: 3 of 4.
    assert rank_auc([0.1, 0.4, 0.35, 0.8], [False, False, True, True]) == pytest.approx(0.75)
    assert rank_auc([1, 2, 3, 4], [False, False, True, True]) == 1.0
    assert rank_auc([4, 3, 2, 1], [False, False, True, True]) == 0.0
    # Ties count half: one tied pair of four.
    assert rank_auc([0.5, 0.2, 0.5, 0.9], [False, False, True, True]) == pytest.approx(0.875)
    assert rank_auc([0.7, 0.7, 0.7], [True, False, True]) == pytest.approx(0.5)
    assert math.isnan(rank_auc([0.1, 0.2], [True, True]))


def test_uncrop_places_the_crop_at_its_box_and_clips_at_the_border():
    crop = np.arange(1, 13, dtype=np.uint8).reshape(3, 4)
    out = uncrop(crop, (5, 2, 9, 5), (10, 12))
    assert out.shape == (10, 12) and out[2, 5] == 1 and out[4, 8] == 12 and out.sum() == crop.sum()
    assert out[:2].sum() == 0 and out[:, :5].sum() == 0
    edge = uncrop(crop, (10, -1, 14, 2), (10, 12))  # sticks out right and top
    assert edge[0, 10] == crop[1, 0] and edge[1, 11] == crop[2, 1] and edge.sum() == crop[1:, :2].sum()


class StubTruth:
    """Just what score_sample reads: the whole tool's labels at a frame and the clean flag."""

    def __init__(self, labels: dict[int, np.ndarray], clean: set[int]):
        self.labels, self.clean = labels, clean

    def tool_labels(self, frame: int):
        return self.labels.get(frame)

    def is_clean(self, frame: int) -> bool:
        return frame in self.clean


def _truth() -> np.ndarray:
    lab = np.zeros((40, 60), np.uint8)
    lab[10:14, 10:30] = 1  # a 4 px handle
    lab[8:16, 30:45] = 2  # the head
    return lab


def _meta(frame: int, box, grasp, func, quality=0.9, path="tooluse") -> dict:
    return {"sample_id": "P01_101_0", "frames": {"precontact": frame, "functional_path": path},
            "crop_box": list(box), "quality": quality,
            "points": {"grasp_source": grasp, "functional_source": [func]}}


def test_a_sample_that_matches_the_truth_scores_perfectly_and_a_shifted_one_loses():
    truth = _truth()
    gt = StubTruth({7: truth}, clean={7})
    box = (5, 4, 50, 20)
    label = truth[4:20, 5:50].copy()
    row = score_sample(_meta(7, box, [[12, 11], [20, 12], [28, 13]], [40, 12]), label, gt)
    assert (row.graspable_iou, row.functional_iou, row.grasp_inside, row.functional_inside) == (1.0, 1.0, 1.0, True)
    assert row.clean and row.in_window and row.right and row.path == "tooluse"
    # The same crop written 2 px too far right (the crop box says x1 = 7): handle IoU 18*4 / (22*4).
    row = score_sample(_meta(7, (7, 4, 52, 20), [[12, 11], [31, 12]], [46, 12]), label, gt)
    assert row.graspable_iou == pytest.approx(72 / 88) and row.grasp_inside == 0.5 and not row.functional_inside
    # Drawn on the fingers: the graspable label covers only half the handle.
    cut = label.copy()
    cut[:, :16] = 0
    row = score_sample(_meta(7, box, [[12, 11]], [40, 12]), cut, gt)
    assert row.graspable_iou == pytest.approx(9 / 20) and not row.right


def test_a_sample_at_a_frame_without_truth_scores_zero_and_not_clean():
    gt = StubTruth({7: _truth()}, clean={7})
    row = score_sample(_meta(99, (5, 4, 50, 20), [[12, 11]], [40, 12]), _truth()[4:20, 5:50], gt)
    assert not row.in_window and not row.clean and row.graspable_iou == 0.0 and not row.right


def test_sample_summary_splits_by_path_and_counts_wrong_samples():
    def r(item, clean, gi, fi, q, path, inside):
        return SampleAccuracy(item, 1, clean, True, gi, fi, 1.0 if clean else 0.0, inside, q, path)

    acc = Accuracy(takes=5, samples=[r("a", True, 0.9, 0.8, 0.9, "tooluse", True),
                                     r("b", True, 0.7, 0.4, 0.5, "farthest", False),
                                     r("c", False, 0.2, 0.9, 0.3, "farthest", True),
                                     r("d", True, 0.8, 0.6, 0.7, "tooluse", False)])
    s = acc.sample_summary()
    assert s["take_yield_pct"] == 80.0 and s["clean_view_pct"] == 75.0
    assert s["sample_part_iou_below_half_pct"] == 50.0
    assert s["sample_functional_inside_tooluse_pct"] == 50.0 and s["sample_functional_inside_far_end_pct"] == 50.0
    assert s["sample_graspable_iou_median"] == pytest.approx(0.75) and s["sample_grasp_inside_pct"] == 75.0
    assert s["quality_auc"] == 1.0  # right ones (a, d) score 0.9 and 0.7, wrong ones 0.5 and 0.3
    # The default --min-quality filter on the same samples: kept / dropped by the shipped threshold.
    from egomine.quality.calibration import DEFAULT_MIN_QUALITY as t
    assert s["right_kept_at_default_pct"] == 50.0 * ((0.9 >= t) + (0.7 >= t))
    assert s["wrong_dropped_at_default_pct"] == 50.0 * ((0.5 < t) + (0.3 < t))


def test_the_tool_use_samples_matched_in_the_image_are_counted_apart():
    def r(item, method, inside):
        return SampleAccuracy(item, 1, True, True, 0.9, 0.9, 1.0, inside, 0.9, "tooluse", method)

    acc = Accuracy(takes=3, samples=[r("a", "affine", True), r("b", "farthest_unmatched(normalised_position)", True),
                                     r("c", "homography", False)])
    s = acc.sample_summary()
    assert s["samples_use_matched"] == 2 and s["sample_functional_inside_use_matched_pct"] == 50.0
    assert s["sample_functional_inside_tooluse_pct"] == pytest.approx(200 / 3)
