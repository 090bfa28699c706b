"""``egomine run``, ``status``, ``synth``, ``check``, ``models``, ``scrub`` and ``clips``: mining a manifest."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from egomine.cli.common import load_manifest_arg
from egomine.errors import (
    EXIT_ITEMS_FAILED,
    EXIT_NOTHING_PRODUCED,
    EXIT_OK,
    EXIT_PROBLEMS,
    EXIT_REFUSED,
    EgomineError,
)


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


FIRST = 5  # how many failures / input problems a run prints


def _print_problems(problems: list[str], manifest_path: str) -> None:
    if not problems:
        return
    print(f"{len(problems)} problem(s) in the input files; those rows were left out:", file=sys.stderr)
    for p in problems[:FIRST]:
        print(f"  {p}", file=sys.stderr)
    if len(problems) > FIRST:
        print(f"  ... and {len(problems) - FIRST} more (`egomine check -m {manifest_path}` lists them all)",
              file=sys.stderr)


def run_exit_code(summary, store, manifest_path: str, selected: bool) -> int:
    """The exit code of a finished run (README "Exit codes"), printing why when it is not 0."""
    failed = summary.failed()
    if failed:
        items = sorted({i for _, i in failed if i})
        print(f"egomine: {len(items)} of {summary.items} item(s) failed" if items else "egomine: the run failed",
              file=sys.stderr)
        for stage, item in failed[:FIRST]:
            if item:
                rec = store.read_record(stage, summary.keys[(stage, item)])
                message = rec.message if rec is not None else "(record unreadable)"
            else:
                message = summary.dataset_record.message
            print(f"  {stage} {item or '(dataset)'}: {message}", file=sys.stderr)
        if len(failed) > FIRST:
            print(f"  ... and {len(failed) - FIRST} more failed result(s) (`egomine status -m {manifest_path}`)",
                  file=sys.stderr)
        print("fix the cause and run again: failed results are retried, finished ones are kept", file=sys.stderr)
        return EXIT_ITEMS_FAILED
    if summary.items == 0:
        rec = summary.dataset_record
        if selected:
            why = "no item matches --items"
        elif rec is not None and rec.status == "skipped":
            why = f"{rec.stage} skipped the dataset: {rec.reason} {rec.numbers}"
        else:
            why = (f"{rec.stage if rec else 'the dataset stage'} found no interaction item (a take of a tool "
                   "narration followed by its use)")
            if not summary.problems:
                why += f"; `egomine check -m {manifest_path}` shows what the files hold"
        print(f"egomine: nothing to mine: {why}", file=sys.stderr)
        return EXIT_NOTHING_PRODUCED
    if summary.produced() == 0:
        print(f"egomine: no item reached {', '.join(summary.targets)} (every one skipped for a reason of its data; "
              "the reasons are above)", file=sys.stderr)
        return EXIT_NOTHING_PRODUCED
    return EXIT_OK


def cmd_run(args) -> int:
    from egomine.engine.runner import RunAborted, run_pipeline
    from egomine.engine.store import Store

    m = load_manifest_arg(args)
    try:
        summary = run_pipeline(m, args.stage, items=args.items, force=args.force, fail_fast=args.fail_fast,
                               workers=args.workers, executor=args.executor, progress=not args.quiet)
    except RunAborted as e:
        print(f"egomine: stopped (--fail-fast): {e}", file=sys.stderr)
        return EXIT_ITEMS_FAILED
    _print_summary(summary)
    _print_problems(summary.problems, args.manifest)
    return run_exit_code(summary, Store(m.store_path), args.manifest, bool(args.items))


def cmd_status(args) -> int:
    from egomine.engine.status import format_status, pipeline_status
    from egomine.shards.index import damaged_shards, run_index_path

    m = load_manifest_arg(args)
    status, n = pipeline_status(m)
    damaged = damaged_shards(run_index_path(m.store_path, m.name))
    if args.json:
        doc = {k: v.as_dict() for k, v in status.items()}
        doc["_shard_files"] = {"damaged": [{"shard": s, "why": w} for s, w in damaged]}
        print(json.dumps(doc, indent=1))
    else:
        print(format_status(status, n, m))
        if damaged:
            print(f"\nshard files: {len(damaged)} DAMAGED (`egomine run shard -m {args.manifest}` rewrites them):")
            for name, why in damaged:
                print(f"  {m.store_path / 'shards' / name}: {why}")
    return EXIT_PROBLEMS if damaged else EXIT_OK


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
        m = load_manifest_arg(args)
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
    from egomine.engine.context import RunContext
    from egomine.engine.stage import discover
    from egomine.engine.validate import validate_stage_config
    from egomine.io.dataset import Dataset

    m = load_manifest_arg(args)
    # The stage parameters and backends `run` would refuse, refused here too (before any file is read).
    validate_stage_config(RunContext(m, discover()))
    dataset = Dataset(m.dataset, m.base_dir)
    problems = dataset.check()
    for p in problems:
        print(f"{p.path}:{p.line}: {p.reason}" if p.line else f"{p.path}: {p.reason}")
    if not problems and m.dataset.narrations:
        try:
            rows = len(dataset.narrations().rows)
        except EgomineError:
            rows = -1
        if rows == 0:
            names = ", ".join(str(m.dataset_root / f) for f in m.dataset.narrations)
            print(f"{names}: no narration rows (only a header?): nothing to mine")
            return EXIT_PROBLEMS
    print(f"{len(problems)} problem(s) found" if problems else "manifest and data look complete")
    return EXIT_PROBLEMS if problems else EXIT_OK


def cmd_models(args) -> int:
    from egomine.backends.catalog import list_backends

    backends = None
    if args.manifest:
        backends = {k: v.model_dump() for k, v in load_manifest_arg(args).backends.items()}
    print(f"{'capability':<11}{'backend':<16}{'weights':<9}{'chosen':<8}{'found':<7}description")
    for r in list_backends(backends):
        found = "" if r.get("weights") is None else ("yes" if r.get("weights_exists") else "NO")
        print(f"{r['capability']:<11}{r['name']:<16}{'needs' if r.get('needs_weights') else '-':<9}"
              f"{'yes' if r.get('selected') else '':<8}{found:<7}{r.get('description', '')}")
    return 0


def cmd_scrub(args) -> int:
    from egomine.engine.store import Store

    m = load_manifest_arg(args)
    res = Store(m.store_path).scrub(tmp_age_s=args.tmp_age_s)
    print(f"store {m.store_path}: " + ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in res.items()))
    if res["corrupt_removed"] or res["corrupt_shards_removed"]:
        print(f"the next `egomine run shard -m {args.manifest}` recomputes what was removed")
    return EXIT_OK


def cmd_clips(args) -> int:
    from fnmatch import fnmatch

    from egomine.engine.context import DATASET_ITEM
    from egomine.engine.runner import run_pipeline
    from egomine.engine.store import Store
    from egomine.mining.pairing import format_decisions, summarize

    m = load_manifest_arg(args)
    run_pipeline(m, "clips", progress=False)
    store = Store(m.store_path)
    rec = store.read_record("clips", store.latest_key("clips", DATASET_ITEM))
    if rec is None or rec.status != "ok":
        print(f"egomine: clips did not run: {rec.message if rec else 'no record'}", file=sys.stderr)
        return EXIT_REFUSED
    items = [it for it in store.get_json(rec.outputs["data"])["items"]
             if not args.items or any(fnmatch(it["id"], pat) for pat in args.items)]
    if args.explain:
        print(format_decisions(items))
    print(summarize(items))
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add the pipeline's sub-commands to the ``egomine`` parser's subparsers."""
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

    cl = sub.add_parser("clips", help="the takes of tools and what each was paired with (--explain: why)")
    cl.add_argument("-m", "--manifest", required=True)
    cl.add_argument("--items", nargs="+", help="take ids or glob patterns")
    cl.add_argument("--explain", action="store_true", help="one line per take: its decision and why")
    cl.set_defaults(func=cmd_clips)
