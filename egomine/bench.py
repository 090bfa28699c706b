"""``egomine bench`` / ``make bench``: accuracy against synthetic ground truth, and speed.

For each preset it generates a synthetic dataset, mines it with the default configuration and
with the anchor configuration of the public release (SIFT, ratio 0.7, RANSAC at 4 px, the first
matching frame, no cross-checks) and with pycolmap's LO-RANSAC, and prints one table per preset.
Beside the per-interaction numbers it scores every shard sample as a trainer reads it (label map
un-cropped, compared with the truth at the sample's own frame; egomine.evaluate). ``--quick`` (4
videos x 3 interactions, default configuration only, data and stores under ``<out>/quick``) is for
fast iteration. Generated data is reused while ``<out>/data-<preset>`` exists: delete it after
changing the generator. Results also go to
``bench-results/bench.json`` (with one row per shard sample) and ``bench-results/bench.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import asdict
from pathlib import Path

from egomine.engine.runner import run_pipeline
from egomine.evaluate import evaluate_store
from egomine.manifest import Manifest, parse_manifest

CONFIGS: dict[str, dict] = {
    "default": {},
    "pycolmap": {"precontact": {"estimator": "pycolmap"}},
    "anchor": {"precontact": {"features": "sift", "ratio": 0.7, "estimator": "ransac", "threshold_px": 4.0,
                              "max_candidates": 1, "chain_max_s": 0.0, "min_inliers": 4,
                              "min_inlier_ratio": 0.0, "max_reproj_px": 1e9, "max_scale_change": 1e9,
                              "min_box_iou": 0.0, "region_scale": 100.0}},
}

ROWS = [
    ("precontact_valid_pct", "pre-contact frame valid (%)", "{:.1f}"),
    ("homography_median_px", "homography error, median (px)", "{:.2f}"),
    ("grasp_inside_pct", "grasp points in graspable part (%)", "{:.1f}"),
    ("functional_inside_pct", "functional point in functional part (%)", "{:.1f}"),
    ("graspable_iou_median", "graspable mask IoU, median", "{:.3f}"),
    ("functional_iou_median", "functional mask IoU, median", "{:.3f}"),
    ("yield_pct", "yield (% reaching a shard)", "{:.1f}"),
    # Per shard sample, scored at the sample's own frame (what a trainer reads).
    ("take_yield_pct", "takes reaching a shard (%)", "{:.1f}"),
    ("clean_view_pct", "samples at a clean view (%)", "{:.1f}"),
    ("sample_graspable_iou_median", "sample graspable IoU, median", "{:.3f}"),
    ("sample_functional_iou_median", "sample functional IoU, median", "{:.3f}"),
    ("sample_grasp_inside_pct", "sample grasp points in graspable part (%)", "{:.1f}"),
    ("sample_part_iou_below_half_pct", "samples with a part IoU < 0.5 (%)", "{:.1f}"),
    ("sample_functional_inside_tooluse_pct", "functional point in part, tool-use path (%)", "{:.1f}"),
    ("sample_functional_inside_far_end_pct", "functional point in part, far-end path (%)", "{:.1f}"),
    ("quality_auc", "quality AUC (both part IoUs >= 0.5)", "{:.3f}"),
]


def bench_manifest(root: Path, preset: str, config: dict, store: Path) -> Manifest:
    return parse_manifest({
        "name": f"bench-{preset}", "store": str(store),
        "dataset": {"root": str(root), "narrations": ["EPIC_100_train.csv"], "verb_classes": "EPIC_100_verb_classes.csv",
                    "noun_classes": "EPIC_100_noun_classes.csv", "video_info": "EPIC_100_video_info.csv",
                    "frames": "rgb_frames"},
        "stages": config,
    })


def bench_preset(out: Path, preset: str, videos: int, per_video: int, workers: int, seed: int,
                 configs: list[str] | None = None) -> dict:
    from egomine.synth import generate

    root = out / f"data-{preset}"
    t0 = time.perf_counter()
    if not (root / "EPIC_100_train.csv").exists():
        generate(root, preset=preset, seed=seed, n_videos=videos, interactions_per_video=per_video)
    gen_s = time.perf_counter() - t0
    result = {"preset": preset, "generate_s": round(gen_s, 1), "configs": {}}
    for name in configs or list(CONFIGS):
        config = CONFIGS[name]
        store = out / f"store-{preset}-{name}"
        m = bench_manifest(root, preset, config, store)
        t0 = time.perf_counter()
        summary = run_pipeline(m, "shard", workers=workers, executor="process" if workers > 1 else "local",
                               progress=False)
        wall = time.perf_counter() - t0
        acc = evaluate_store(m)
        s = acc.summary()
        s["interactions_per_min"] = round(60.0 * summary.items / wall, 1) if wall > 0 else None
        s["wall_s"] = round(wall, 1)
        s["seconds_per_stage"] = {k: round(v, 3) for k, v in acc.seconds.items()}
        s["skips"] = dict(acc.skips)
        s["sample_rows"] = [asdict(r) for r in acc.samples]
        result["configs"][name] = s
    return result


def format_result(r: dict) -> str:
    names = list(r["configs"])
    lines = [f"### preset `{r['preset']}` ({r['configs'][names[0]]['interactions']} interactions, "
             f"generated in {r['generate_s']} s)", "",
             "| metric | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    def cell(v, fmt: str) -> str:
        return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else fmt.format(v)

    for key, label, fmt in ROWS:
        lines.append(f"| {label} | " + " | ".join(cell(r["configs"][n].get(key), fmt) for n in names) + " |")
    lines.append("| interactions per minute (end to end) | "
                 + " | ".join(str(r["configs"][n]["interactions_per_min"]) for n in names) + " |")
    stages = list(r["configs"][names[0]]["seconds_per_stage"])
    for st in stages:
        lines.append(f"| s/item `{st}` | " + " | ".join(
            f"{r['configs'][n]['seconds_per_stage'].get(st, 0):.3f}" for n in names) + " |")
    lines += ["", "skip reasons: " + "; ".join(
        f"{n}: " + (", ".join(f"{k} {v}" for k, v in sorted(r["configs"][n]["skips"].items())) or "none")
        for n in names), ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="egomine bench", description=__doc__)
    ap.add_argument("--presets", default="easy,hard,wild")
    ap.add_argument("--videos", type=int, default=None, help="videos per preset (default 10; 4 with --quick)")
    ap.add_argument("--per-video", type=int, default=None,
                    help="interactions per video (default 5; 3 with --quick)")
    ap.add_argument("--configs", default=None,
                    help=f"comma list of: {', '.join(CONFIGS)} (default all; default only with --quick)")
    ap.add_argument("--quick", action="store_true",
                    help="4 videos x 3 interactions, default configuration, accuracy part only unless --parts")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default=".egomine/bench")
    ap.add_argument("--results", default="bench-results")
    ap.add_argument("--parts", default=None,
                    help="comma list of: accuracy, backends, grasp, scale (default all; accuracy with --quick)")
    ap.add_argument("--device", default="cpu", help="device for the backend benchmark")
    ap.add_argument("--grasp-trials", type=int, default=100)
    ap.add_argument("--real-size", action="store_true", help="backends at real size (SAM ViT-B, DINOv2 ViT-B/14)")
    args = ap.parse_args(argv or [])
    if args.parts is None:
        args.parts = "accuracy" if args.quick else "accuracy,backends,grasp,scale"
    videos = args.videos or (4 if args.quick else 10)
    per_video = args.per_video or (3 if args.quick else 5)
    configs = args.configs.split(",") if args.configs else (["default"] if args.quick else list(CONFIGS))
    bad = sorted(set(configs) - set(CONFIGS))
    if bad:
        ap.error(f"unknown config(s) {', '.join(bad)}; choose from {', '.join(CONFIGS)}")
    out = Path(args.out) / "quick" if args.quick else Path(args.out)
    parts = set(args.parts.split(","))
    results: dict = {}
    texts = []
    if "accuracy" in parts:
        results["accuracy"] = [bench_preset(out, p, videos, per_video, args.workers, args.seed, configs)
                               for p in args.presets.split(",")]
        texts += [format_result(r) for r in results["accuracy"]]
    if "backends" in parts:
        from egomine.backends.bench_hf import run_backend_bench

        rows = run_backend_bench(device=args.device, real_size=args.real_size)
        results["backends"] = rows
        texts.append(format_rows(f"### learned backends ({args.device}, "
                                 f"{'real-size' if args.real_size else 'tiny'} random weights)", rows))
    if "grasp" in parts:
        from egomine.grasp.evaluate import bench as grasp_bench

        g = grasp_bench(n_trials=args.grasp_trials, seed=args.seed)
        results["grasp"] = g
        rows = [{"mode": m, **{k: r[k] for k in ("correct_affordance", "grasp_success", "interaction_success")}}
                for m, r in g["modes"].items()]
        texts.append(format_rows(f"### grasp evaluation in MuJoCo ({args.grasp_trials} trials per mode, "
                                 f"ground-truth part masks)", rows))
        texts.append(f"{g.get('seconds_per_trial', float('nan')):.2f} s per trial; "
                     f"{g.get('proposal_calls_per_second', float('nan')):.1f} proposal calls/s, {g.get('grasps_per_second', float('nan')):.0f} grasps/s\n")
        texts += _bench_video_grasps(out, args.presets.split(","), args.workers, results)
    if "scale" in parts:
        from egomine.bench_scale import format_scale, run_scale_bench

        results["scale"] = run_scale_bench()
        texts.append(format_scale(results["scale"]))
    text = "\n".join(texts)
    print(text)
    res = Path(args.results)
    res.mkdir(parents=True, exist_ok=True)
    (res / "bench.json").write_text(json.dumps(results, indent=1, default=str))
    (res / "bench.md").write_text(text)
    return 0


def _bench_video_grasps(out: Path, presets: list[str], workers: int, results: dict) -> list[str]:
    """``grasp_eval`` on each preset's default-config store (mined by the accuracy part), scored
    against the synthetic truth (egomine.grasp.video_eval)."""
    from egomine.grasp.video_eval import bench_grasps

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


def format_rows(title: str, rows: list[dict]) -> str:
    """A markdown table of a list of flat dicts (the columns of the first row)."""
    if not rows:
        return f"{title}\n\n(no rows)\n"
    cols = list(rows[0])
    lines = [title, "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        lines.append("| " + " | ".join(f"{r.get(c):.4g}" if isinstance(r.get(c), float) else str(r.get(c))
                                       for c in cols) + " |")
    return "\n".join(lines) + "\n"
