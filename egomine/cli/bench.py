"""``egomine bench``: the benchmark against synthetic ground truth (egomine.bench); ``egomine bench
scale`` and ``egomine bench quality-fit`` run its scale part and the quality calibration's fit alone."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def cmd_bench(args) -> int:
    from egomine.bench.configs import CONFIGS
    from egomine.bench.suite import run_suite

    if args.parts is None:
        args.parts = "accuracy" if args.quick else "accuracy,backends,grasp,scale"
    videos = args.videos or (4 if args.quick else 10)
    per_video = args.per_video or (3 if args.quick else 5)
    configs = args.configs.split(",") if args.configs else (["default"] if args.quick else list(CONFIGS))
    bad = sorted(set(configs) - set(CONFIGS))
    if bad:
        args.bench_parser.error(f"unknown config(s) {', '.join(bad)}; choose from {', '.join(CONFIGS)}")
    out = Path(args.out) / "quick" if args.quick else Path(args.out)
    run_suite(out, Path(args.results), parts=set(args.parts.split(",")), presets=args.presets.split(","),
              videos=videos, per_video=per_video, configs=configs, workers=args.workers, seed=args.seed,
              device=args.device, grasp_trials=args.grasp_trials, real_size=args.real_size)
    return 0


def cmd_bench_scale(args) -> int:
    from egomine.bench.scale import format_scale, noop_bench, run_scale_bench

    if args.noop_only:
        res = noop_bench(Path(args.out) / "noop" if args.out else None, n_items=args.noop_items)
        print(json.dumps(res, indent=1))
        return 0
    res = run_scale_bench(Path(args.out) if args.out else None, copies=args.copies, ray=not args.no_ray,
                          kills=args.kills, noop_items=args.noop_items, throughput_items=args.throughput_items)
    results = Path(args.results)
    results.mkdir(parents=True, exist_ok=True)
    (results / "scale.json").write_text(json.dumps(res, indent=1))
    (results / "scale.md").write_text(format_scale(res) + "\n")
    print(format_scale(res))
    return 0


def cmd_quality_fit(args) -> int:
    from egomine.bench.quality_fit import fit, write_calibration

    try:
        seeds = [int(v) for v in args.seeds.split(",") if v.strip()]
    except ValueError:
        raise SystemExit(f"egomine bench quality-fit: --seeds {args.seeds!r} is not a comma list of integers") from None
    try:
        res = fit(Path(args.out), args.presets.split(","), args.videos, args.per_video, seeds, args.workers,
                  args.keep, per_factor=args.form == "per-factor", l2=args.l2)
    except ValueError as e:
        raise SystemExit(f"egomine bench quality-fit: {e}") from None
    print(json.dumps(res, indent=1))
    if args.write:
        write_calibration(res["calibration"])
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``bench`` (with its ``scale`` and ``quality-fit`` parts) to the ``egomine`` parser's subparsers."""
    import egomine.bench  # its docstring is the command's description; the package itself imports nothing
    from egomine.bench.configs import CONFIGS
    from egomine.quality import CALIBRATION_FILE

    ap = sub.add_parser("bench", help="accuracy and speed against synthetic ground truth",
                        description=egomine.bench.__doc__)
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
    ap.set_defaults(func=cmd_bench, bench_parser=ap)
    # One part alone, with its own options (given after the part's name; the ones above do not apply).
    parts = ap.add_subparsers(dest="bench_part", title="one part alone", metavar="{scale,quality-fit}")

    sc = parts.add_parser("scale", help="how the engine scales on this machine (no-op re-runs, throughput, "
                          "memory, SIGKILL and resume)")
    sc.add_argument("--out", help="keep the data and stores here (default: a temporary folder)")
    sc.add_argument("--copies", type=int, default=10)
    sc.add_argument("--no-ray", action="store_true")
    sc.add_argument("--throughput-items", type=int, default=120,
                    help="`wild` items each executor's end-to-end rate is timed on")
    sc.add_argument("--kills", type=int, default=50, help="SIGKILLs for the crash/resume check (0: skip)")
    sc.add_argument("--results", default="bench-results", help="folder for scale.json and scale.md")
    sc.add_argument("--noop-items", type=int, default=10000, help="items of the cached store for the no-op re-run")
    sc.add_argument("--noop-only", action="store_true", help="only the no-op re-run of a large cached store")
    sc.set_defaults(func=cmd_bench_scale)

    qf = parts.add_parser("quality-fit", help="fit the quality calibration on synthetic ground truth "
                          "(its own seeds) and print it", description="Fit the quality calibration on synthetic "
                          "ground truth (egomine.bench.quality_fit): mine a calibration set for each of its own "
                          "seeds, fit the quality score on its samples' scored factors and print the calibration; "
                          "--write ships it. The quality stage's VERSION must be bumped with a new calibration.")
    qf.add_argument("--presets", default="easy,hard,wild")
    qf.add_argument("--videos", type=int, default=10, help="per preset and seed (10 x 4: about 5 minutes a seed on 2 cores)")
    qf.add_argument("--per-video", type=int, default=4)
    qf.add_argument("--seeds", default="11,7,13", help="comma list; never the benchmark's seed (1)")
    qf.add_argument("--form", choices=("geometric", "per-factor"), default="geometric",
                    help="a logistic of the scored factors' geometric mean (two parameters), or a weight per factor")
    qf.add_argument("--l2", type=float, default=None, help="L2 shrinkage (default 1 for geometric, 3 per factor)")
    qf.add_argument("--workers", type=int, default=2)
    qf.add_argument("--keep", type=float, default=0.9, help="share of right samples the default threshold keeps")
    qf.add_argument("--out", default=".egomine/quality-fit")
    qf.add_argument("--write", action="store_true", help=f"write {CALIBRATION_FILE}")
    qf.set_defaults(func=cmd_quality_fit)
