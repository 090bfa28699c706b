"""What the command modules share: the manifest named by ``-m``, the run's shard index, and how an
error becomes an exit code (README "Exit codes")."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable
from typing import TYPE_CHECKING

from egomine.errors import EXIT_INTERRUPTED, EXIT_OK, EXIT_REFUSED, EgomineError

if TYPE_CHECKING:
    from egomine.manifest import Manifest
    from egomine.shards.index import ShardIndex


def load_manifest_arg(args: argparse.Namespace) -> Manifest:
    """The manifest of ``-m/--manifest``."""
    # Imported here: pydantic and the manifest schema are not needed for ``egomine --help``.
    from egomine.manifest import load_manifest

    return load_manifest(args.manifest)


def open_shard_index(m: Manifest) -> ShardIndex:
    """The run's shard index; an EgomineError saying how to make one when no run wrote it."""
    from egomine.shards.index import ShardIndex, run_index_path

    path = run_index_path(m.store_path, m.name)
    if not path.exists():
        raise EgomineError(f"{path}: no shards yet; run `egomine run shard -m {m.path}` first")
    return ShardIndex.load(path)


def call(func: Callable[[argparse.Namespace], int], args: argparse.Namespace) -> int:
    """``func(args)``'s exit code; errors egomine reports (and the machine's) print one line, no traceback."""
    try:
        return func(args)
    except EgomineError as e:
        print(f"egomine: error: {e}", file=sys.stderr)
        return EXIT_REFUSED
    except BrokenPipeError:  # `egomine status | head`: the reader left, nothing is wrong
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - keep interpreter shutdown quiet
        return EXIT_OK
    except OSError as e:  # the machine's, not egomine's: a file that cannot be read or written
        print(f"egomine: error: {e}", file=sys.stderr)
        return EXIT_REFUSED
    except KeyboardInterrupt:
        print("egomine: interrupted; finished results are kept in the store", file=sys.stderr)
        return EXIT_INTERRUPTED
