"""egomine: mine graspable and functional affordance masks of tools from egocentric video (see README.md)."""

# The single entry (``egomine`` and ``python -m egomine.cli`` both call ``main``). One module per
# group of commands, each adding its sub-commands: pipeline (run, status, synth, check, models,
# scrub, clips), bench (bench and its scale / quality-fit parts), consumers (export, train, eval,
# grasp-sim), qa (qa, report, review); common holds what they share.

from __future__ import annotations

import argparse
import logging
import sys

from egomine.cli import bench, consumers, pipeline, qa
from egomine.cli.common import call


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="egomine", description=__doc__)
    p.add_argument("-v", "--verbose", action="count", default=0, help="-v: info (each skip), -vv: debug")
    sub = p.add_subparsers(dest="cmd", required=True)
    for group in (pipeline, bench, consumers, qa):
        group.add_commands(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    return call(args.func, args)
