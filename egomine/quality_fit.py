"""Fit the quality calibration on synthetic ground truth: ``python -m egomine.quality_fit``.

Generates a calibration set with its own seed (never the benchmark's), mines every preset with the
default configuration, scores each shard sample against the truth at its own frame
(egomine.evaluate: right = both part IoUs >= 0.5), fits ``egomine.quality.fit_calibration`` on the
samples' factors, and writes ``egomine/data/quality_calibration.json`` with the threshold that
``--min-quality`` defaults to: the highest one that keeps at least ``--keep`` of the right samples.
The quality stage's VERSION must be bumped with a new calibration (a test pins the pair).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from egomine.quality import CALIBRATION_FILE, fit_calibration, quality


def calibration_rows(out: Path, presets: list[str], videos: int, per_video: int, seed: int,
                     workers: int) -> list[dict]:
    """Per shard sample of every preset: its factors, whether it is right, its preset."""
    from egomine.bench import CONFIGS, bench_manifest
    from egomine.engine.runner import run_pipeline
    from egomine.evaluate import evaluate_shards
    from egomine.shards import ShardIndex
    from egomine.shards.index import run_index_path
    from egomine.synth import generate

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
                    rows.append({"preset": preset, "item": e.sample_id, "right": judged[e.sample_id].right,
                                 "factors": meta["scores"]})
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m egomine.quality_fit", description=__doc__)
    ap.add_argument("--presets", default="easy,hard,wild")
    ap.add_argument("--videos", type=int, default=6)
    ap.add_argument("--per-video", type=int, default=4)
    ap.add_argument("--seed", type=int, default=11, help="never the benchmark's seed (1)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--keep", type=float, default=0.9, help="share of right samples the default threshold keeps")
    ap.add_argument("--out", default=".egomine/quality-fit")
    ap.add_argument("--write", action="store_true", help=f"write {CALIBRATION_FILE}")
    args = ap.parse_args(argv)
    rows = calibration_rows(Path(args.out), args.presets.split(","), args.videos, args.per_video, args.seed,
                            args.workers)
    cal = fit_calibration([(r["factors"], r["right"]) for r in rows])
    scores = np.array([quality(r["factors"], cal) for r in rows])
    right = np.array([r["right"] for r in rows], bool)
    cal["min_quality"] = threshold_for(scores, right, args.keep)
    cal["fitted_on"] = {"presets": args.presets, "videos": args.videos, "per_video": args.per_video,
                        "seed": args.seed}
    from egomine.evaluate import rank_auc

    kept = scores >= cal["min_quality"]
    presets = np.array([r["preset"] for r in rows])
    report = {"samples": len(rows), "right": int(right.sum()), "min_quality": cal["min_quality"],
              "right_kept": float(kept[right].mean()) if right.any() else None,
              "wrong_dropped": float((~kept[~right]).mean()) if (~right).any() else None,
              "auc": rank_auc(scores, right),
              "auc_per_preset": {p: rank_auc(scores[presets == p], right[presets == p]) for p in sorted(set(presets))}}
    print(json.dumps({"calibration": cal, "on_its_own_samples": report}, indent=1))
    if args.write:
        CALIBRATION_FILE.write_text(json.dumps(cal, indent=1, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
