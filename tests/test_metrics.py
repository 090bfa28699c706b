"""Metrics of egomine.metrics against values worked out by hand on tiny arrays."""

from __future__ import annotations

import math

import numpy as np
import pytest

from egomine.metrics import (
    confusion_matrix,
    kld,
    metrics_from_confusion,
    nss,
    predict_labels,
    segmentation_metrics,
    sim,
)

PRED = np.array([[0.0, 1.0], [1.0, 2.0]])
GT = np.array([[0.0, 1.0], [0.0, 1.0]])


def test_kld_and_sim_by_hand():
    # min-max: P -> [0, .5, .5, 1], sum 2 -> [0, .25, .25, .5]; M -> [0, 1, 0, 1] -> [0, .5, 0, .5].
    # KLD = .5*ln(.5/.25) + .5*ln(.5/.5) = .5*ln 2 (terms with M = 0 vanish).
    assert kld(PRED, GT) == pytest.approx(0.5 * math.log(2), abs=1e-9)
    # SIM = min(0,0) + min(.25,.5) + min(.25,0) + min(.5,.5) = .75.
    assert sim(PRED, GT) == pytest.approx(0.75, abs=1e-9)


def test_heatmap_metrics_are_invariant_to_affine_rescaling():
    # Both maps are min-max normalised first (seed eq. A.1), so 3P+1 scores as P.
    assert kld(3 * PRED + 1, GT) == pytest.approx(kld(PRED, GT), abs=1e-9)
    assert sim(3 * PRED + 1, 255 * GT) == pytest.approx(sim(PRED, GT), abs=1e-9)


def test_identical_maps_are_perfect():
    rng = np.random.default_rng(0)
    m = rng.random((8, 8))
    assert kld(m, m) == pytest.approx(0.0, abs=1e-6)
    assert sim(m, m) == pytest.approx(1.0, abs=1e-9)


def test_nss_by_hand():
    # P has mean 1 and population std sqrt(.5): standardised [-sqrt2, 0, 0, sqrt2].
    # GT (already in [0,1]) > 0.1 at the last two pixels (0.05 is below): NSS = (0 + sqrt2) / 2.
    gt = np.array([[0.0, 0.05], [0.5, 1.0]])
    assert nss(PRED, gt) == pytest.approx(math.sqrt(2) / 2, abs=1e-9)


def test_nss_without_fixations_is_nan_and_bad_shapes_raise():
    assert math.isnan(nss(PRED, np.zeros((2, 2))))
    with pytest.raises(ValueError):
        kld(PRED, np.zeros((3, 2)))


# Two affordances on a 2x3 image; tau = 0.8.
SCORES = np.array(
    [
        [[0.90, 0.85, 0.10], [0.20, 0.50, 0.95]],  # grasp
        [[0.10, 0.90, 0.30], [0.85, 0.70, 0.80]],  # cut
    ]
)
SEG_GT = np.array([[1, 1, 0], [2, 255, 2]])


def test_predict_labels_implicit_background():
    # (0,0) grasp .9; (0,1) cut .9 beats grasp .85; (0,2) max .3 < .8 -> bg; (1,0) cut .85;
    # (1,1) max .7 < .8 -> bg; (1,2) grasp .95.
    assert predict_labels(SCORES, 0.8).tolist() == [[1, 2, 0], [2, 0, 1]]
    # A score equal to tau is foreground: only "all below tau" is background.
    assert predict_labels(np.full((1, 1, 1), 0.8), 0.8).tolist() == [[1]]


def test_segmentation_metrics_by_hand():
    m = segmentation_metrics(SCORES, SEG_GT, tau=0.8, names=["background", "grasp", "cut"])
    # Valid (GT, pred) pairs, 255 skipped: (1,1) (1,2) (0,0) (2,2) (2,1).
    # bg: tp 1, fp 0, fn 0 -> IoU 1, F1 1.  grasp: tp 1, fp 1, fn 1 -> IoU 1/3, F1 2/4.  cut: same.
    assert m["iou"] == pytest.approx({"background": 1.0, "grasp": 1 / 3, "cut": 1 / 3})
    assert m["miou"] == pytest.approx(5 / 9)
    assert m["miou_fg"] == pytest.approx(1 / 3)
    assert m["f1"] == pytest.approx((1 + 0.5 + 0.5) / 3)
    assert m["f1_fg"] == pytest.approx(0.5)
    assert m["accuracy"] == pytest.approx(3 / 5)
    assert m["pixels"] == 5


def test_class_absent_from_gt_and_prediction_is_left_out_of_the_mean():
    scores = np.concatenate([SCORES, np.zeros((1, 2, 3))])  # a third affordance, never present
    m = segmentation_metrics(scores, SEG_GT, tau=0.8)
    assert math.isnan(m["iou"]["3"])
    assert m["miou"] == pytest.approx(5 / 9)


def test_tau_changes_the_background():
    # tau 0.6: (1,1) is now cut (.7) but its GT is ignored; (0,2) stays bg. Same numbers.
    assert segmentation_metrics(SCORES, SEG_GT, tau=0.6)["miou"] == pytest.approx(5 / 9)
    # tau 0.96: every pixel is background -> bg IoU 1/5 (tp 1, fp 4); others 0.
    m = segmentation_metrics(SCORES, SEG_GT, tau=0.96)
    assert m["iou"]["0"] == pytest.approx(1 / 5)
    assert m["accuracy"] == pytest.approx(1 / 5)


def test_confusion_matrices_add_up_over_images():
    rng = np.random.default_rng(1)
    ga, gb, pa, pb = rng.integers(0, 3, (4, 4, 5))
    whole = confusion_matrix(np.concatenate([pa, pb]), np.concatenate([ga, gb]), 3)
    assert (confusion_matrix(pa, ga, 3) + confusion_matrix(pb, gb, 3) == whole).all()
    assert metrics_from_confusion(whole)["pixels"] == 40


def test_bad_ground_truth_raises():
    with pytest.raises(ValueError, match="outside"):
        segmentation_metrics(SCORES, np.array([[1, 1, 0], [2, 5, 2]]))
    with pytest.raises(ValueError, match="outside"):
        segmentation_metrics(SCORES, SEG_GT, ignore_index=None)  # 255 is then a real (bad) class
    with pytest.raises(ValueError):
        segmentation_metrics(SCORES, SEG_GT[:, :2])
