"""``egomine bench``: the benchmark against synthetic ground truth (egomine.bench, its own options)."""

from __future__ import annotations

import argparse


def cmd_bench(args) -> int:
    from egomine.bench import main as bench_main

    return bench_main(args.rest)


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``bench`` to the ``egomine`` parser's subparsers."""
    b = sub.add_parser("bench", help="accuracy and speed against synthetic ground truth")
    b.add_argument("rest", nargs=argparse.REMAINDER)
    b.set_defaults(func=cmd_bench)
