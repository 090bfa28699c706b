"""The whole benchmark: its parts in order (accuracy, backends, grasp, scale), printed as markdown
and written to ``<results>/bench.json`` and ``<results>/bench.md``."""

from __future__ import annotations

import json
from pathlib import Path

from egomine.bench.accuracy import bench_preset, format_result
from egomine.bench.backends import run_backend_bench
from egomine.bench.configs import CONFIGS, bench_manifest
from egomine.bench.grasp_video import bench_grasps
from egomine.bench.scale import format_scale, run_scale_bench
from egomine.bench.tables import format_rows

PARTS = ("accuracy", "backends", "grasp", "scale")


def run_suite(out: Path, results_dir: Path, *, parts: set[str], presets: list[str], videos: int, per_video: int,
              configs: list[str], workers: int, seed: int, device: str, grasp_trials: int,
              real_size: bool) -> dict:
    """Run the chosen ``parts``, print their tables and write them to ``results_dir``; returns the numbers."""
    results: dict = {}
    texts = []
    if "accuracy" in parts:
        results["accuracy"] = [bench_preset(out, p, videos, per_video, workers, seed, configs)
                               for p in presets]
        texts += [format_result(r) for r in results["accuracy"]]
    if "backends" in parts:
        rows = run_backend_bench(device=device, real_size=real_size)
        results["backends"] = rows
        texts.append(format_rows(f"### learned backends ({device}, "
                                 f"{'real-size' if real_size else 'tiny'} random weights)", rows))
    if "grasp" in parts:
        from egomine.grasp.evaluate import bench as grasp_bench  # imports MuJoCo

        g = grasp_bench(n_trials=grasp_trials, seed=seed)
        results["grasp"] = g
        rows = [{"mode": m, **{k: r[k] for k in ("correct_affordance", "grasp_success", "interaction_success")}}
                for m, r in g["modes"].items()]
        texts.append(format_rows(f"### grasp evaluation in MuJoCo ({grasp_trials} trials per mode, "
                                 f"ground-truth part masks)", rows))
        texts.append(f"{g.get('seconds_per_trial', float('nan')):.2f} s per trial; "
                     f"{g.get('proposal_calls_per_second', float('nan')):.1f} proposal calls/s, {g.get('grasps_per_second', float('nan')):.0f} grasps/s\n")
        texts += _bench_video_grasps(out, presets, workers, results)
    if "scale" in parts:
        results["scale"] = run_scale_bench()
        texts.append(format_scale(results["scale"]))
    text = "\n".join(texts)
    print(text)
    results_dir.mkdir(parents=True, exist_ok=True)
    (results_dir / "bench.json").write_text(json.dumps(results, indent=1, default=str))
    (results_dir / "bench.md").write_text(text)
    return results


def _bench_video_grasps(out: Path, presets: list[str], workers: int, results: dict) -> list[str]:
    """``grasp_eval`` on each preset's default-config store (mined by the accuracy part), scored
    against the synthetic truth (egomine.bench.grasp_video)."""
    texts = []
    for preset in presets:
        root, store = out / f"data-{preset}", out / f"store-{preset}-default"
        if not (root / "EPIC_100_train.csv").exists():
            continue  # the accuracy part generates and mines the data
        r = bench_grasps(bench_manifest(root, preset, CONFIGS["default"], store), workers=workers)
        results.setdefault("video_grasps", {})[preset] = r
        texts.append(format_rows(f"### grasp proposals on mined video, preset `{preset}` "
                                 f"(grasp_eval, pseudo-depth; contacts vs. true parts)", r["rows"]))
        texts.append(f"{r['seconds_per_item']:.2f} s per item\n")
    return texts

