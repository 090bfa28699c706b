"""Executors: in-process and a local process pool behind one interface (Ray in egomine.engine.ray_exec;
the runner picks one).

Each worker builds its own RunContext once (dataset handles and models load once per worker);
results are the same bytes on every executor because each item depends only on its inputs.
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from tqdm import tqdm

from egomine.engine.context import Item, RunContext
from egomine.engine.item_run import process_item
from egomine.engine.stage import discover
from egomine.fileio import ensure_dir, write_error

_WORKER: dict[str, Any] = {}
IN_FLIGHT_PER_WORKER = 2  # one running, one queued: a worker never waits on the driver


def progress_bar(total: int, enabled: bool) -> tqdm:
    return tqdm(total=total, desc="items", unit="item", disable=not enabled, leave=False)


class LocalExecutor:
    def map_items(self, run: RunContext, items: list[Item], plan: list[str], force: set[str],
                  fail_fast: bool, progress: bool) -> Iterator[list]:
        with progress_bar(len(items), progress) as bar:
            for item in items:
                yield item.id, process_item(run, item, plan, force, fail_fast)
                bar.update(1)


def _init_worker(manifest, package: str) -> None:
    _WORKER["run"] = RunContext(manifest, discover(package))


def _work(item: Item, plan: list[str], force: set[str], fail_fast: bool) -> tuple[str, list]:
    return item.id, process_item(_WORKER["run"], item, plan, force, fail_fast)


def stage_package(run: RunContext) -> str:
    return next(iter(run.specs.values())).module.__name__.rsplit(".", 1)[0]


class ProcessExecutor:
    def __init__(self, workers: int):
        self.workers = workers

    def map_items(self, run: RunContext, items: list[Item], plan: list[str], force: set[str],
                  fail_fast: bool, progress: bool) -> Iterator[list]:
        import multiprocessing as mp

        # spawn: no forked copies of OpenCV/torch thread pools or open file handles.
        with ProcessPoolExecutor(self.workers, mp_context=mp.get_context("spawn"), initializer=_init_worker,
                                 initargs=(run.manifest, stage_package(run))) as pool, progress_bar(len(items), progress) as bar:
            # A bounded number of items in flight: memory does not grow with the number of items.
            queue, pending = iter(items), set()

            def submit() -> None:
                it = next(queue, None)
                if it is not None:
                    pending.add(pool.submit(_work, it, plan, force, fail_fast))

            for _ in range(IN_FLIGHT_PER_WORKER * self.workers):
                submit()
            try:
                while pending:
                    done, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in done:
                        pending.discard(fut)
                        result = fut.result()
                        submit()
                        yield result
                        bar.update(1)
            except BaseException:
                for f in pending:
                    f.cancel()
                raise


# -- concurrent runs on one store ---------------------------------------------------------------
def _alive(entry: Path) -> bool:
    """Whether the run that registered ``entry`` (``<host>-<pid>``) still runs; stale entries go."""
    host, _, pid = entry.name.rpartition("-")
    if host != socket.gethostname():
        return True  # another machine's run: it removes its own entry
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        entry.unlink(missing_ok=True)  # a killed run's entry
        return False
    except PermissionError:
        return True  # exists, owned by another user
    except ValueError:
        return False  # not a run entry
    return True


@contextmanager
def registered_run(store_root: Path) -> Iterator[tuple[int, int]]:
    """Register this run in ``<store>/runs/`` while it lasts; yields (rank, live runs), ranked by
    start time, so concurrent runs on one store can start on different items."""
    runs = Path(store_root) / "runs"
    ensure_dir(runs)
    me = runs / f"{socket.gethostname()}-{os.getpid()}"
    try:
        me.write_text(f"{time.time():.6f}")
    except OSError as e:
        raise write_error(me, e) from None
    try:
        live = []
        for e in runs.iterdir():
            if not e.name.startswith(".") and _alive(e):
                try:
                    live.append((float(e.read_text() or 0), e.name))
                except (OSError, ValueError):
                    continue  # an entry being written or removed right now
        names = [n for _, n in sorted(live)]
        yield (names.index(me.name) if me.name in names else 0), max(len(names), 1)
    finally:
        me.unlink(missing_ok=True)


def spread(items: list[Item], rank: int, runs: int) -> list[Item]:
    """The items rotated to start at this run's share: runs started on one store work on different
    items first and meet only where another has finished, which the store's lookup then skips.
    The order of items never changes a result, only which run computes it."""
    if runs <= 1 or not items:
        return items
    k = (rank % runs) * len(items) // runs
    return items[k:] + items[:k]
