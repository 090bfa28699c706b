"""The benchmark's accuracy part: mine each preset's synthetic data with each configuration and
score the store against the truth (per interaction, and per shard sample as a trainer reads it)."""

from __future__ import annotations

import math
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from egomine.bench.configs import CONFIGS, bench_manifest
from egomine.bench.evaluate import evaluate_store
from egomine.engine.runner import run_pipeline
from egomine.synth import generate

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
    ("sample_functional_inside_use_matched_pct", "functional point in part, tool-use matched in the image (%)", "{:.1f}"),
    ("samples_use_matched", "tool-use samples matched in the image", "{:d}"),
    ("sample_functional_inside_far_end_pct", "functional point in part, far-end path (%)", "{:.1f}"),
    ("quality_auc", "quality AUC (both part IoUs >= 0.5)", "{:.3f}"),
    ("right_kept_at_default_pct", "right samples kept at the default --min-quality (%)", "{:.1f}"),
    ("wrong_dropped_at_default_pct", "wrong samples dropped at the default --min-quality (%)", "{:.1f}"),
]


def bench_preset(out: Path, preset: str, videos: int, per_video: int, workers: int, seed: int,
                 configs: list[str] | None = None) -> dict:
    """Generate (or reuse) ``out/data-<preset>``, mine it with each of ``configs`` and score each store."""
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
        s["cpu_per_stage"] = acc.cpu
        s["skips"] = dict(acc.skips)
        s["sample_rows"] = [{**asdict(r), "right": r.right} for r in acc.samples]
        result["configs"][name] = s
    return result


def cost_profile(r: dict) -> str:
    """Per configuration: CPU seconds per interaction, per stage and per operation (egomine.timing),
    "other" being what no operation counted (the stages' own numpy and OpenCV work)."""
    out = []
    for name, c in r["configs"].items():
        per = c.get("cpu_per_stage") or {}
        if not per:
            continue
        ops = sorted({op for d in per.values() for op in d if op != "cpu"})
        out += [f"CPU seconds per interaction, `{name}` (summed over stages: "
                f"{sum(d.get('cpu', 0.0) for d in per.values()):.3f})", "",
                "| stage | cpu | " + " | ".join(ops) + " | other |", "|---|---|" + "---|" * (len(ops) + 1)]
        for st, d in per.items():
            other = d.get("cpu", 0.0) - sum(d.get(op, 0.0) for op in ops)
            out.append(f"| `{st}` | {d.get('cpu', 0.0):.3f} | " + " | ".join(f"{d.get(op, 0.0):.3f}" for op in ops)
                       + f" | {max(0.0, other):.3f} |")
        tot = {op: sum(d.get(op, 0.0) for d in per.values()) for op in ops + ["cpu"]}
        out.append("| **all** | " + f"{tot['cpu']:.3f} | " + " | ".join(f"{tot[op]:.3f}" for op in ops)
                   + f" | {max(0.0, tot['cpu'] - sum(tot[op] for op in ops)):.3f} |")
        out.append("")
    return "\n".join(out)


def tool_table(name: str, rows: list[dict]) -> str:
    """Per tool, the samples of one configuration (``sample_rows``): how many, the share right, the
    part medians and the grasp points in the graspable part; the tools that fail show here."""
    by: dict[str, list[dict]] = {}
    for row in rows:
        by.setdefault(str(row.get("noun") or "?"), []).append(row)
    if not by:
        return ""
    out = [f"Per tool, `{name}`:", "", "| tool | samples | right (%) | graspable IoU, median | functional IoU, median "
           "| grasp points in graspable part (%) |", "|---|---|---|---|---|---|"]
    for tool, rs in sorted(by.items()):
        out.append(f"| {tool} | {len(rs)} | {100 * np.mean([x['right'] for x in rs]):.0f} | {np.median([x['graspable_iou'] for x in rs]):.2f} | "
                   f"{np.median([x['functional_iou'] for x in rs]):.2f} | {100 * np.mean([x['grasp_inside'] for x in rs]):.0f} |")
    return "\n".join(out + [""])


def format_result(r: dict) -> str:
    """One preset's markdown table: a column per configuration."""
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
    lines += ["", tool_table(names[0], r["configs"][names[0]].get("sample_rows", [])), cost_profile(r), "",
              "skip reasons: " + "; ".join(
        f"{n}: " + (", ".join(f"{k} {v}" for k, v in sorted(r["configs"][n]["skips"].items())) or "none")
        for n in names), ""]
    return "\n".join(lines)
