"""Metrics of egomine.metrics against values worked out by hand on tiny arrays."""

from __future__ import annotations

import math

import numpy as np
import pytest

from egomine.metrics import (
    agd_scores,
    confusion_matrix,
    gat_confusion,
    gat_from_confusion,
    gat_predict,
    gat_scores,
    kld,
    metrics_from_confusion,
    nss,
    predict_labels,
    segmentation_metrics,
    sim,
)
from egomine.metrics import kld_normalised as kld_n
from egomine.metrics import nss_normalised as nss_n
from egomine.metrics import sim_normalised as sim_n

PRED = np.array([[0.0, 1.0], [1.0, 2.0]])
GT = np.array([[0.0, 1.0], [0.0, 1.0]])


def test_egomine_kld_and_sim_by_hand():
    # min-max: P -> [0, .5, .5, 1], sum 2 -> [0, .25, .25, .5]; M -> [0, 1, 0, 1] -> [0, .5, 0, .5].
    # KLD = .5*ln(.5/.25) + .5*ln(.5/.5) = .5*ln 2 (terms with M = 0 vanish).
    assert kld_n(PRED, GT) == pytest.approx(0.5 * math.log(2), abs=1e-9)
    # SIM = min(0,0) + min(.25,.5) + min(.25,0) + min(.5,.5) = .75.
    assert sim_n(PRED, GT) == pytest.approx(0.75, abs=1e-9)


def test_heatmap_metrics_are_invariant_to_affine_rescaling():
    # Both maps are min-max normalised first (seed eq. A.1), so 3P+1 scores as P.
    assert kld_n(3 * PRED + 1, GT) == pytest.approx(kld_n(PRED, GT), abs=1e-9)
    assert sim_n(3 * PRED + 1, 255 * GT) == pytest.approx(sim_n(PRED, GT), abs=1e-9)


def test_identical_maps_are_perfect():
    rng = np.random.default_rng(0)
    m = rng.random((8, 8))
    assert kld_n(m, m) == pytest.approx(0.0, abs=1e-6)
    assert sim_n(m, m) == pytest.approx(1.0, abs=1e-9)


def test_egomine_nss_by_hand():
    # P has mean 1 and population std sqrt(.5): standardised [-sqrt2, 0, 0, sqrt2].
    # GT (already in [0,1]) > 0.1 at the last two pixels (0.05 is below): NSS = (0 + sqrt2) / 2.
    gt = np.array([[0.0, 0.05], [0.5, 1.0]])
    assert nss_n(PRED, gt) == pytest.approx(math.sqrt(2) / 2, abs=1e-9)


def test_nss_without_fixations_is_nan_and_bad_shapes_raise():
    assert math.isnan(nss_n(PRED, np.zeros((2, 2))))
    with pytest.raises(ValueError):
        kld_n(PRED, np.zeros((3, 2)))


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
    assert m["miou_all"] == pytest.approx(5 / 9)
    assert m["miou_fg"] == pytest.approx(1 / 3)
    assert m["f1_all"] == pytest.approx((1 + 0.5 + 0.5) / 3)
    assert m["f1_fg"] == pytest.approx(0.5)
    assert m["accuracy"] == pytest.approx(3 / 5)
    assert m["pixels"] == 5


def test_class_absent_from_gt_and_prediction_is_left_out_of_the_mean():
    scores = np.concatenate([SCORES, np.zeros((1, 2, 3))])  # a third affordance, never present
    m = segmentation_metrics(scores, SEG_GT, tau=0.8)
    assert math.isnan(m["iou"]["3"])
    assert m["miou_all"] == pytest.approx(5 / 9)


def test_tau_changes_the_background():
    # tau 0.6: (1,1) is now cut (.7) but its GT is ignored; (0,2) stays bg. Same numbers.
    assert segmentation_metrics(SCORES, SEG_GT, tau=0.6)["miou_all"] == pytest.approx(5 / 9)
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


# ---- the published definitions (OOAL/LOCATE utils/evaluation.py; Aff-Grasp GAT scores) -------

P_POS = np.array([[1.0, 1.0], [1.0, 2.0]])
GT_OFFSET = np.array([[1.0, 2.0], [1.0, 2.0]])  # a ground truth whose minimum is not 0


def test_published_kld_and_sim_do_not_min_max_the_ground_truth():
    # P / 5 = [.2 .2 .2 .4]; M / 6 = [1/6 1/3 1/6 1/3].
    # KLD = 2 * 1/6 ln((1/6)/.2) + 1/3 ln((1/3)/.2) + 1/3 ln((1/3)/.4) = 1/3 ln(125/108).
    assert kld(P_POS, GT_OFFSET) == pytest.approx(math.log(125 / 108) / 3, abs=1e-9)
    # SIM = 1/6 + .2 + 1/6 + 1/3 = 13/15.
    assert sim(P_POS, GT_OFFSET) == pytest.approx(13 / 15, abs=1e-9)
    # egomine's variant min-maxes M to [0 1 0 1] first, so it differs here.
    assert kld_n(P_POS, GT_OFFSET) != pytest.approx(kld(P_POS, GT_OFFSET), abs=1e-3)
    # With minima at 0 both agree with the hand value .5 ln 2 of the egomine test above.
    assert kld(PRED, GT) == pytest.approx(0.5 * math.log(2), abs=1e-9)


def test_published_nss_by_hand_and_on_an_empty_map():
    gt = np.array([[0.0, 0.05], [0.5, 1.0]])
    # /255 scales P and M alike; standardised P = [-sqrt2 0 0 sqrt2]; fixations: the last two.
    assert nss(PRED, gt) == pytest.approx(math.sqrt(2) / 2, abs=1e-6)
    assert nss(PRED, gt, std_eps=0.0) == pytest.approx(math.sqrt(2) / 2, abs=1e-9)
    # No fixation pixel: sum(S * 0) / sum(0 + 1e-12) = 0, not NaN (egomine's variant says NaN).
    assert nss(PRED, np.zeros((2, 2))) == 0.0
    # A constant prediction: OOAL's eps gives 0, LOCATE's bare std gives NaN.
    assert nss(np.ones((2, 2)), gt) == 0.0
    assert math.isnan(nss(np.ones((2, 2)), gt, std_eps=0.0))


def test_agd_scores_normalise_the_prediction_and_divide_the_gt_by_255():
    gt_png = np.array([[0, 255], [0, 255]], np.uint8)
    # The prediction is min-maxed to [0 .5 .5 1] (1e-10 aside), M = [0 1 0 1]: as the hand case.
    s = agd_scores(3 * PRED + 7, gt_png, crop_size=2)
    assert s["kld"] == pytest.approx(0.5 * math.log(2), abs=1e-6)
    assert s["sim"] == pytest.approx(0.75, abs=1e-6)
    assert s["nss"] == pytest.approx(math.sqrt(2) / 2, abs=1e-6)


def test_gat_predict_min_max_normalises_each_image_before_the_threshold():
    scores = np.array([[[0.1, 0.3]], [[0.2, 0.05]]])
    # Raw scores are all below .8: egomine's raw threshold says background everywhere.
    assert predict_labels(scores, 0.8).tolist() == [[0, 0]]
    # Normalised over the image (min .05, max .3): grasp [.2 1], cut [.6 0] -> [bg, grasp].
    assert gat_predict(scores, 0.8).tolist() == [[0, 1]]
    assert gat_predict(scores, 0.5).tolist() == [[2, 1]]


def test_gat_scores_by_hand():
    # Classes bg, grasp, cut, scoop; scoop is predicted once and never true.
    gt = np.array([[0, 1, 1], [2, 2, 0]])
    pred = np.array([[0, 1, 3], [2, 1, 0]])
    m = gat_scores([gt], [pred], 4, names=["bg", "grasp", "cut", "scoop"])
    # hist diag [2 1 1 0], rows [2 2 2 0], cols [2 2 1 1].
    # IoU [1, 1/3, 1/2, 0]; mIoU over classes present in the truth, background out: (1/3 + 1/2) / 2.
    assert m["iou"] == pytest.approx({"bg": 1.0, "grasp": 1 / 3, "cut": 0.5, "scoop": 0.0})
    assert m["miou"] == pytest.approx(5 / 12)
    # Recall [1 .5 .5 nan] -> mAcc .5; precision [1 .5 1 0]; F1 [1 .5 2/3 0 (nan -> 0)].
    assert m["macc"] == pytest.approx(0.5)
    assert m["f1"] == pytest.approx((0.5 + 2 / 3 + 0.0) / 3)
    assert m["pixel_accuracy"] == pytest.approx(4 / 6)
    # Summing the confusion over images first, as GAT's scores() does.
    split = gat_scores([gt[:1], gt[1:]], [pred[:1], pred[1:]], 4)
    assert split["miou"] == pytest.approx(5 / 12) and split["f1"] == pytest.approx(m["f1"])
    assert (gat_confusion(gt, pred, 4) == np.array([[2, 0, 0, 0], [0, 1, 0, 1], [0, 1, 1, 0], [0, 0, 0, 0]])).all()
    # Truth outside [0, n_class) (255) is skipped, as _fast_hist does.
    ignored = gat_confusion(np.array([[0, 255]]), np.array([[0, 1]]), 4)
    assert ignored.sum() == 1
    assert gat_from_confusion(gat_confusion(gt, pred, 4))["miou"] == pytest.approx(5 / 12)
