"""``egomine qa``, ``egomine report`` and ``egomine review``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from egomine.cli.common import load_manifest_arg, open_shard_index
from egomine.errors import EXIT_ITEMS_FAILED


def cmd_qa(args) -> int:
    from egomine.qa.recording import write_recording

    m = load_manifest_arg(args)
    problems: list[tuple[str, str]] = []
    out = write_recording(m, Path(args.out or m.store_path / f"qa-{m.name}.rrd"), items=args.items,
                          spawn=args.spawn, serve=args.serve, stride=args.stride, problems=problems)
    print(f"rerun recording written to {out}  (open it with: rerun {out}; one recording per item, worst first)")
    if args.screenshot:
        from egomine.qa.screenshot import screenshot

        print(f"screenshot of the first item written to {screenshot(out, Path(args.screenshot))}")
    if problems:
        print(f"qa: {len(problems)} item(s) could not be recorded (listed above; their recordings say why)",
              file=sys.stderr)
    if args.serve:
        import time

        print("serving over gRPC (see the URL above); Ctrl-C to stop")
        while True:
            time.sleep(3600)
    return EXIT_ITEMS_FAILED if problems else 0


def cmd_report(args) -> int:
    from egomine.qa.report import write_report

    m = load_manifest_arg(args)
    problems: list[tuple[str, str]] = []
    out = write_report(m, Path(args.out or m.store_path / f"report-{m.name}.html"), seed=args.seed, problems=problems)
    print(f"report written to {out}")
    if problems:
        print(f"report: {len(problems)} item(s) or sample(s) could not be read (listed above and in the report)",
              file=sys.stderr)
    return EXIT_ITEMS_FAILED if problems else 0


def _qualities(m) -> dict[str, float]:
    return {e.sample_id: e.quality for e in open_shard_index(m)}


def cmd_review(args) -> int:
    from egomine.qa.review import decisions, review, summary

    m = load_manifest_arg(args)
    qualities = _qualities(m)
    made = review(m.store_path, accept=args.accept or (), reject=args.reject or (), threshold=args.reject_below,
                  undo=args.undo or (), qualities=qualities)
    for d in made:
        print(f"{d.action:<7} {d.sample_id}  ({d.reason})")
    if args.list:
        dec = decisions(m.store_path)
        for sid, q in sorted(qualities.items()):
            print(f"{sid:<24} quality {q:.4f}  {dec.get(sid, 'unreviewed')}")
    s = summary(m.store_path, qualities)
    print(f"{len(qualities)} samples: {s['accepted']} accepted, {s['rejected']} rejected, {s['unreviewed']} unreviewed")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add the ``qa``, ``report`` and ``review`` subcommands to an argparse subparsers object."""
    q = sub.add_parser("qa", help="write a rerun recording (.rrd) of every mining decision")
    q.add_argument("-m", "--manifest", required=True)
    q.add_argument("--items", nargs="+", help="item ids or glob patterns (default: all)")
    q.add_argument("-o", "--out", help="the .rrd file (default: <store>/qa-<manifest name>.rrd)")
    q.add_argument("--spawn", action="store_true", help="also stream to a newly spawned rerun viewer")
    q.add_argument("--serve", action="store_true", help="also serve the recording over gRPC for a viewer")
    q.add_argument("--stride", type=int, default=1, help="log every n-th window frame (key frames always)")
    q.add_argument("--screenshot", metavar="PNG", help="also save a screenshot of the first (worst) item in the "
                   "viewer, run headless (needs a Vulkan driver, e.g. Mesa's lavapipe: mesa-vulkan-drivers)")
    q.set_defaults(func=cmd_qa)

    r = sub.add_parser("report", help="write a self-contained HTML report of a run")
    r.add_argument("-m", "--manifest", required=True)
    r.add_argument("-o", "--out", help="the .html file (default: <store>/report-<manifest name>.html)")
    r.add_argument("--seed", type=int, default=0, help="seed of the random gallery")
    r.set_defaults(func=cmd_report)

    v = sub.add_parser("review", help="accept / reject samples (kept as decisions; shards are never deleted)")
    v.add_argument("-m", "--manifest", required=True)
    v.add_argument("--accept", nargs="+", metavar="ID")
    v.add_argument("--reject", nargs="+", metavar="ID")
    v.add_argument("--reject-below", type=float, metavar="Q", help="reject unreviewed samples with quality < Q")
    v.add_argument("--undo", nargs="+", metavar="ID", help="take back the latest decision of these samples")
    v.add_argument("--list", action="store_true", help="list every sample with its quality and decision")
    v.set_defaults(func=cmd_review)
