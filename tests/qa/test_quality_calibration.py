"""The quality score is a calibrated probability (egomine.quality, egomine.bench.quality_fit)."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from egomine import quality as q
from egomine.bench.evaluate import rank_auc
from egomine.bench.quality_fit import threshold_for


def _rows(n: int = 200, seed: int = 0):
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(n):
        right = bool(rng.random() < 0.6)
        # One informative factor (higher when right), one pure noise factor.
        f = {"view_agreement": float(np.clip(rng.normal(0.85 if right else 0.45, 0.15), 0.01, 1)),
             "noise": float(rng.uniform(0.05, 1))}
        rows.append((f, right))
    return rows


def test_the_fit_learns_which_factor_predicts_right_samples_and_ignores_noise():
    rows = _rows()
    cal = q.fit_calibration(rows, per_factor=True)
    assert cal["weights"]["view_agreement"] > 1.0
    assert abs(cal["weights"]["noise"]) < 0.5 * cal["weights"]["view_agreement"]
    held_out = _rows(seed=1)
    scores = [q.quality(f, cal) for f, _ in held_out]
    assert all(0.0 <= s <= 1.0 for s in scores)
    assert rank_auc(scores, [r for _, r in held_out]) > 0.9
    # Calibrated: among samples scored about 0.8, about 80 % are right.
    s = np.array(scores)
    y = np.array([r for _, r in held_out])
    band = (s > 0.65) & (s < 0.95)
    assert band.sum() > 10 and abs(y[band].mean() - s[band].mean()) < 0.15


def test_the_default_calibration_is_monotone_in_the_geometric_mean():
    cal = q.fit_calibration(_rows())
    assert set(cal) >= {"bias", "slope"} and cal["slope"] > 0
    lo, hi = {"view_agreement": 0.3, "noise": 0.5}, {"view_agreement": 0.9, "noise": 0.5}
    assert q.quality(hi, cal) > q.quality(lo, cal)


def test_the_default_threshold_keeps_the_asked_share_of_right_samples():
    scores = np.linspace(0, 1, 101)
    right = scores > 0.3
    t = threshold_for(scores, right, keep=0.9)
    kept = scores >= t
    assert kept[right].mean() >= 0.9 and kept[right].mean() < 0.95


def test_without_a_calibration_the_geometric_mean_of_the_scored_factors_is_used():
    f = {"graspable_mask_score": 0.9, "functional_mask_score": 0.4}
    assert q.quality(f, calibration={}) == q.geometric_quality(f) == pytest.approx(0.6, abs=1e-3)


def test_estimators_self_reports_do_not_move_the_score():
    # The inlier count and the box match are the estimator's own account of itself: recorded, not scored.
    judged = {"graspable_mask_score": 0.8, "functional_mask_score": 0.7, "graspable_stability": 0.9}
    with_reports = {**judged, "homography_inliers": 0.05, "box_match": 0.1, "mask_not_box": 0.0}
    cal = q.load_calibration()
    assert q.quality(with_reports, cal) == q.quality(judged, cal)
    assert q.quality({**judged, "graspable_stability": 0.1}, cal) < q.quality(judged, cal)


def test_the_shipped_calibration_weighs_only_the_scored_factors():
    # A weight for an estimator's self-report would let it move the score (see the test above).
    from egomine.quality.factors import SCORED

    cal = q.load_calibration()
    if cal is None:
        pytest.skip("no calibration shipped")
    names = set(cal["weights"]) if "weights" in cal else set()
    assert names <= SCORED
    if names:
        # The recomputed checks that judge the masks themselves carry weight of the right sign.
        assert cal["weights"]["graspable_stability"] > 0 and cal["weights"]["mask_spans_box"] > 0
    assert 1 not in cal.get("fitted_on", {}).get("seeds", [])  # never the benchmark's own seed


def test_the_fit_refuses_the_benchmarks_seed(tmp_path):
    from egomine.bench.quality_fit import fit

    with pytest.raises(ValueError, match="benchmark"):
        fit(tmp_path, ["easy"], 1, 1, [11, 1], workers=1, keep=0.9)
    assert not any(tmp_path.iterdir())  # refused before generating anything


# The quality stage's records hold the score computed with the shipped calibration: a new
# calibration must come with a new stage VERSION, or old stores would keep old scores.
CALIBRATION_VERSIONS = {
    "none": 4,
    "0ee5fc7b7f0fc792": 6,  # fitted by egomine.bench.quality_fit on the final precontact, seed 11, easy/hard/wild 6 x 4
    "e5146c379105526a": 7,  # the same set, the geometric mean of the scored factors only (quality.factors.SCORED)
    "8c916717498c8507": 8,  # the same set, mined with the classical segmenter's ring colours (ring_colour_tau 8)
    "842a3cdd8b6acb4e": 9,  # the same set, unmatched use points at the far end (correspond v8)
    "1f1d124dc5aad14b": 10,  # the mask-spans-its-box factor, fitted on 10 x 4 a preset (113 samples)
    "2a80bd4285273804": 11,  # the same set, mined with the hand on a coarse crop (contact v5) and correspond v9
    "36d05b979754e64a": 12,  # the same set, mined with the object boxes fused over frames (contact v6, precontact v15)
    "f2f25770476a6660": 13,  # the same set, mined with the contact object the offsets keep pointing at (contact v7)
    "bafa955236ffa0fc": 14,  # the same seed, its wild clips regenerated with correlated detector jitter (Preset.jitter_correlation)
    "0c076f6633037882": 15,  # the same set, its stability check finishing masks as segment v6 does (holes, see-through)
    "5286fb816bce5353": 16,  # seeds 11, 7 and 13, 10 x 4 a preset (342 samples): the threshold from three times the samples
    "beb7901954b083f9": 17,  # the same seeds, mined with grasp points that never share a pixel (precontact v18)
    "9ed31fd2a9deddc2": 18,  # the same seeds, the stability check on the view precontact chose agreeing with (precontact v19)
    "2d68accef974ca5f": 19,  # the same seeds, stored_transfer no longer scored (it ranked samples backwards)
    "fe5469422e5e0bb7": 20,  # the same seeds, refit on segment v8 (parts along a tool split across its axis)
    "4447f63c8a3372cd": 21,  # the same seeds, refit on segment v9 (a solid head's holes filled)
    "ce99b7c1d8bfd85b": 22,  # the same seeds, refit on segment v11 (a cup's parts met at its body's outline)
}


def test_a_changed_calibration_comes_with_a_new_quality_stage_version():
    import stages.quality as stage

    path = q.CALIBRATION_FILE
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:16] if path.is_file() else "none"
    assert CALIBRATION_VERSIONS.get(digest) == stage.VERSION, (
        f"calibration {digest} shipped with quality VERSION {stage.VERSION}: bump the VERSION and pin the pair")
    if path.is_file():
        assert 0.0 <= q.DEFAULT_MIN_QUALITY <= 1.0
        assert q.DEFAULT_MIN_QUALITY == q.load_calibration()["min_quality"]
