"""Fit the quality calibration on synthetic ground truth: ``egomine bench quality-fit``.

Generates a calibration set for each of its own seeds (never the benchmark's), mines every preset
with the default configuration, scores each shard sample against the truth at its own frame
(egomine.bench.evaluate: right = both part IoUs >= 0.5), fits ``egomine.quality.fit_calibration`` on the
samples' scored factors (``egomine.quality.factors.SCORED``), and writes
``egomine/data/quality_calibration.json`` with the threshold that ``--min-quality`` defaults to: the
highest one that keeps at least ``--keep`` of the right samples. The quality stage's VERSION must be
bumped with a new calibration (a test pins the pair).

The fit is a logistic of the scored factors' geometric mean (two parameters) on three seeds' samples
(342 at 10 x 4 a preset): one seed's 112 samples set the threshold less well. On the bench's own
samples (seed 1, never fitted) the same ranking then keeps 92.9 % of the right samples against
90.3 % and drops the same 81.8 % of the wrong ones. A weight per factor (``--form per-factor``,
L2-shrunk) was measured and not shipped: on four splits of seeds 11, 7 and 1 it ranked ``wild``
better (rank AUC 0.874 -> 0.900 on the held-out seeds) and all presets together about the same
(0.934 -> 0.940), but fitted on seeds 11, 7 and 13 its threshold dropped 72.7-78.8 % of the bench's
wrong samples instead of 81.8 %.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from egomine.bench.configs import CONFIGS, bench_manifest
from egomine.bench.evaluate import evaluate_shards, rank_auc
from egomine.engine.runner import run_pipeline
from egomine.quality import CALIBRATION_FILE, fit_calibration, quality
from egomine.quality.factors import scored
from egomine.shards import ShardIndex
from egomine.shards.index import run_index_path
from egomine.synth import generate

BENCH_SEED = 1  # egomine bench's default seed: its samples judge the calibration, never fit it
L2 = {"geometric": 1.0, "per-factor": 3.0}  # each form's L2 shrinkage (see the module docstring)


def calibration_rows(out: Path, presets: list[str], videos: int, per_video: int, seed: int,
                     workers: int) -> list[dict]:
    """Per shard sample of every preset of one seed: its factors, whether it is right, its preset."""
    rows = []
    for preset in presets:
        root = out / f"data-{preset}-{seed}"
        if not (root / "EPIC_100_train.csv").exists():
            generate(root, preset=preset, seed=seed, n_videos=videos, interactions_per_video=per_video)
        m = bench_manifest(root, preset, CONFIGS["default"], out / f"store-{preset}-{seed}")
        run_pipeline(m, "shard", workers=workers, executor="process" if workers > 1 else "local", progress=False)
        judged = {s.item: s for s in evaluate_shards(m)}
        index = ShardIndex.load(run_index_path(m.store_path, m.name))
        try:
            for e in index:
                if e.sample_id in judged:
                    meta = index.open_sample(e.sample_id).meta
                    rows.append({"preset": preset, "seed": seed, "item": e.sample_id,
                                 "right": judged[e.sample_id].right, "factors": meta["scores"]})
        finally:
            index.close()
    return rows


def threshold_for(scores: np.ndarray, right: np.ndarray, keep: float) -> float:
    """The highest threshold that keeps at least ``keep`` of the right samples."""
    good = np.sort(scores[right])
    if len(good) == 0:
        return 0.0
    k = int(np.floor((1.0 - keep) * len(good)))
    return float(np.round(good[k] - 1e-4, 4))


def fit(out: Path, presets: list[str], videos: int, per_video: int, seeds: list[int], workers: int, keep: float,
        per_factor: bool = False, l2: float | None = None) -> dict:
    """The calibration fitted on ``presets`` of every seed, mined under ``out`` (its ``min_quality``
    keeps ``keep`` of the right samples), and how it does on its own samples."""
    if BENCH_SEED in seeds:
        raise ValueError(f"seed {BENCH_SEED} is the benchmark's: its samples judge the calibration and cannot fit it")
    l2 = L2["per-factor" if per_factor else "geometric"] if l2 is None else l2
    rows = [r for seed in seeds for r in calibration_rows(out, presets, videos, per_video, seed, workers)]
    cal = fit_calibration([(scored(r["factors"]), r["right"]) for r in rows], l2=l2, per_factor=per_factor)
    scores = np.array([quality(r["factors"], cal) for r in rows])
    right = np.array([r["right"] for r in rows], bool)
    cal["min_quality"] = threshold_for(scores, right, keep)
    cal["fitted_on"] = {"presets": ",".join(presets), "videos": videos, "per_video": per_video,
                        "seeds": list(seeds), "l2": l2}
    kept = scores >= cal["min_quality"]
    names = np.array([r["preset"] for r in rows])
    report = {"samples": len(rows), "right": int(right.sum()), "min_quality": cal["min_quality"],
              "right_kept": float(kept[right].mean()) if right.any() else None,
              "wrong_dropped": float((~kept[~right]).mean()) if (~right).any() else None,
              "auc": rank_auc(scores, right),
              "auc_per_preset": {p: rank_auc(scores[names == p], right[names == p]) for p in sorted(set(names))}}
    return {"calibration": cal, "on_its_own_samples": report}


def write_calibration(cal: dict) -> None:
    """Ship ``cal`` as egomine/data/quality_calibration.json (what egomine.quality loads)."""
    CALIBRATION_FILE.write_text(json.dumps(cal, indent=1, sort_keys=True) + "\n")
