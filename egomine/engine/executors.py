"""Executors: in-process and a local process pool behind one interface (Ray in egomine.engine.ray_exec).

Each worker builds its own RunContext once (dataset handles and models load once per worker);
results are the same bytes on every executor because each item depends only on its inputs.
"""

from __future__ import annotations

from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

from tqdm import tqdm

from egomine.engine.context import Item, RunContext
from egomine.engine.stage import discover

_WORKER: dict[str, Any] = {}


def _progress(total: int, enabled: bool) -> tqdm:
    return tqdm(total=total, desc="items", unit="item", disable=not enabled, leave=False)


class LocalExecutor:
    def map_items(self, run: RunContext, items: list[Item], plan: list[str], force: set[str],
                  fail_fast: bool, progress: bool) -> Iterator[list]:
        from egomine.engine.runner import process_item

        with _progress(len(items), progress) as bar:
            for item in items:
                yield item.id, process_item(run, item, plan, force, fail_fast)
                bar.update(1)


def _init_worker(manifest, package: str) -> None:
    _WORKER["run"] = RunContext(manifest, discover(package))


def _work(item: Item, plan: list[str], force: set[str], fail_fast: bool) -> tuple[str, list]:
    from egomine.engine.runner import process_item

    return item.id, process_item(_WORKER["run"], item, plan, force, fail_fast)


def _package(run: RunContext) -> str:
    return next(iter(run.specs.values())).module.__name__.rsplit(".", 1)[0]


class ProcessExecutor:
    def __init__(self, workers: int):
        self.workers = workers

    def map_items(self, run: RunContext, items: list[Item], plan: list[str], force: set[str],
                  fail_fast: bool, progress: bool) -> Iterator[list]:
        import multiprocessing as mp

        # spawn: no forked copies of OpenCV/torch thread pools or open file handles.
        with ProcessPoolExecutor(self.workers, mp_context=mp.get_context("spawn"), initializer=_init_worker,
                                 initargs=(run.manifest, _package(run))) as pool, _progress(len(items), progress) as bar:
            futures = [pool.submit(_work, it, plan, force, fail_fast) for it in items]
            try:
                for fut in as_completed(futures):
                    yield fut.result()
                    bar.update(1)
            except BaseException:
                for f in futures:
                    f.cancel()
                raise


def make_executor(kind: str, workers: int, address: str | None = None):
    if kind == "ray":
        from egomine.engine.ray_exec import RayExecutor

        return RayExecutor(workers, address)
    if kind == "process" or workers > 1:
        return ProcessExecutor(workers)
    return LocalExecutor()
