"""The ``egomine`` command."""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from pathlib import Path

from egomine.errors import EgomineError

log = logging.getLogger("egomine")


def _manifest(args):
    from egomine.manifest import load_manifest

    return load_manifest(args.manifest)


def _print_summary(summary) -> None:
    print(f"{summary.items} items, {summary.executed} stage results computed, {summary.seconds:.1f} s")
    print(f"{'stage':<12}{'ok':>6}{'skipped':>9}{'failed':>8}{'cached':>8}")
    for name, t in summary.stages.items():
        print(f"{name:<12}{t.ok:>6}{t.skipped:>9}{t.failed:>8}{t.cached:>8}")
    reasons = [(n, r, c) for n, t in summary.stages.items() for r, c in sorted(t.reasons.items())]
    if reasons:
        print("skipped/failed, by reason:")
        for n, r, c in reasons:
            print(f"  {n:<12}{r:<34}{c:>5}")


def cmd_run(args) -> int:
    from egomine.engine.runner import run_pipeline

    m = _manifest(args)
    summary = run_pipeline(m, args.stage, items=args.items, force=args.force, fail_fast=args.fail_fast,
                           workers=args.workers, executor=args.executor, progress=not args.quiet)
    _print_summary(summary)
    if summary.items == 0:
        print("egomine: no items to mine (see the error above, or `egomine check -m MANIFEST`)", file=sys.stderr)
        return 1
    return 0


def cmd_status(args) -> int:
    from egomine.engine.status import format_status, pipeline_status

    m = _manifest(args)
    status, n = pipeline_status(m)
    if args.json:
        print(json.dumps({k: v.as_dict() for k, v in status.items()}, indent=1))
    else:
        print(format_status(status, n, m))
    return 0


def ensure_synthetic(m, *, force: bool = False) -> Path | None:
    """Generate the manifest's synthetic dataset when it has a ``synth`` section and none exists."""
    if m.synth is None:
        return None
    root = m.dataset_root
    if (root / "EPIC_100_train.csv").exists() and not force:
        return root
    from egomine.synth import generate

    s = m.synth
    generate(root, preset=s.preset, seed=s.seed, n_videos=s.videos,
             interactions_per_video=s.interactions_per_video, write_video=s.write_video)
    return root


def cmd_synth(args) -> int:
    if args.manifest:
        m = _manifest(args)
        if m.synth is None:
            raise EgomineError(f"{args.manifest}: no 'synth' section; pass --out instead")
        root = ensure_synthetic(m, force=args.force)
        print(f"synthetic dataset at {root}")
        return 0
    if not args.out:
        raise EgomineError("egomine synth: give -m MANIFEST or --out DIR")
    from egomine.synth import generate

    summary = generate(Path(args.out), preset=args.preset, seed=args.seed, n_videos=args.videos,
                       interactions_per_video=args.interactions, write_video=args.video)
    print(summary)
    return 0


def cmd_check(args) -> int:
    from egomine.io.dataset import Dataset

    m = _manifest(args)
    problems = Dataset(m.dataset, m.base_dir).check()
    for p in problems:
        print(f"{p.path}:{p.line}: {p.reason}" if p.line else f"{p.path}: {p.reason}")
    print(f"{len(problems)} problem(s) found" if problems else "manifest and data look complete")
    return 1 if problems else 0


def cmd_models(args) -> int:
    from egomine.backends.catalog import list_backends

    backends = None
    if args.manifest:
        backends = {k: v.model_dump() for k, v in _manifest(args).backends.items()}
    print(f"{'capability':<11}{'backend':<16}{'weights':<9}{'chosen':<8}{'found':<7}description")
    for r in list_backends(backends):
        found = "" if r.get("weights") is None else ("yes" if r.get("weights_exists") else "NO")
        print(f"{r['capability']:<11}{r['name']:<16}{'needs' if r.get('needs_weights') else '-':<9}"
              f"{'yes' if r.get('selected') else '':<8}{found:<7}{r.get('description', '')}")
    return 0


def cmd_scrub(args) -> int:
    from egomine.engine.store import Store

    m = _manifest(args)
    res = Store(m.store_path).scrub(tmp_age_s=args.tmp_age_s)
    print(f"store {m.store_path}: " + ", ".join(f"{k} {v}" for k, v in res.items()))
    return 0


def cmd_bench(args) -> int:
    from egomine.bench import main as bench_main

    return bench_main(args.rest)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="egomine", description=__doc__)
    p.add_argument("-v", "--verbose", action="count", default=0, help="-v: info (each skip), -vv: debug")
    sub = p.add_subparsers(dest="cmd", required=True)

    r = sub.add_parser("run", help="run a stage and whatever it needs that is missing or stale")
    r.add_argument("stage", help="stage name (e.g. shard for the whole pipeline)")
    r.add_argument("-m", "--manifest", required=True)
    r.add_argument("--items", nargs="+", help="item ids or glob patterns")
    r.add_argument("--force", action="store_true", help="recompute the named stage even if cached")
    r.add_argument("--fail-fast", action="store_true", help="stop at the first failed item")
    r.add_argument("--workers", type=int, help="worker processes (default: manifest executor.workers)")
    r.add_argument("--executor", choices=["local", "process", "ray"])
    r.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=cmd_run)

    s = sub.add_parser("status", help="per stage: ok / skipped by reason / failed / stale / missing")
    s.add_argument("-m", "--manifest", required=True)
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_status)

    y = sub.add_parser("synth", help="generate synthetic egocentric clips with ground truth")
    y.add_argument("-m", "--manifest", help="generate the manifest's dataset from its synth section")
    y.add_argument("--out")
    y.add_argument("--preset", default="easy")
    y.add_argument("--seed", type=int, default=0)
    y.add_argument("--videos", type=int, default=2)
    y.add_argument("--interactions", type=int, default=3)
    y.add_argument("--video", action="store_true", help="also write MP4 videos")
    y.add_argument("--force", action="store_true", help="regenerate even if present")
    y.set_defaults(func=cmd_synth)

    c = sub.add_parser("check", help="validate a manifest against the files on disk")
    c.add_argument("-m", "--manifest", required=True)
    c.set_defaults(func=cmd_check)

    mo = sub.add_parser("models", help="list backends and whether their weights are found")
    mo.add_argument("-m", "--manifest")
    mo.set_defaults(func=cmd_models)

    sc = sub.add_parser("scrub", help="verify every store object; remove corrupt ones and stale temp files")
    sc.add_argument("-m", "--manifest", required=True)
    sc.add_argument("--tmp-age-s", type=float, default=3600.0, help="temp files older than this are removed")
    sc.set_defaults(func=cmd_scrub)

    b = sub.add_parser("bench", help="accuracy and speed against synthetic ground truth")
    b.add_argument("rest", nargs=argparse.REMAINDER)
    b.set_defaults(func=cmd_bench)

    for extra in _extra_commands():
        extra(sub)
    return p


def _extra_commands() -> list:
    from egomine.consumers_cli import add_commands as consumers
    from egomine.qa.cli import add_commands as qa

    return [consumers, qa]


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["bench"]:  # the benchmark has its own options
        from egomine.bench import main as bench_main

        return bench_main(argv[1:])
    args = build_parser().parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.func(args)
    except EgomineError as e:
        print(f"egomine: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # `egomine status | head`: the reader left, nothing is wrong
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - keep interpreter shutdown quiet
        return 0
    except KeyboardInterrupt:
        print("egomine: interrupted; finished results are kept in the store", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
