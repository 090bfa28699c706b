"""Ray executor: items run on a pool of ``workers`` actors, each holding one RunContext.

An actor builds its RunContext once, so dataset handles and model-backed backends load once per
actor, not once per item. The store must be a path every actor sees (one machine, or a shared
filesystem on a cluster); results are the same bytes as in-process because each item depends
only on its inputs. At most ``2 * workers`` items are in flight, so the driver holds a bounded
number of pending results however many items there are.

``address`` names a running cluster (``ray://...``, ``auto`` or ``host:port``) whose nodes have
egomine installed and see the store and dataset paths; without it a local instance with
``num_cpus=workers`` is started and shut down again when the run ends. An already initialised Ray
(a test, a notebook) is used as it is and left running.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from egomine.engine.context import Item, RunContext
from egomine.engine.executors import IN_FLIGHT_PER_WORKER, progress_bar, stage_package
from egomine.engine.item_run import process_item
from egomine.engine.stage import discover


def _ray():
    try:
        import ray
    except ImportError as e:  # the [ray] extra is optional
        raise RuntimeError("executor 'ray' needs the ray package: pip install 'egomine[ray]'") from e
    return ray


class _ItemWorker:
    """One actor: a RunContext built once, then items one after another."""

    def __init__(self, manifest, package: str):
        self.run = RunContext(manifest, discover(package))

    def process(self, item: Item, plan: list[str], force: set[str], fail_fast: bool) -> tuple[str, list]:
        return item.id, process_item(self.run, item, plan, force, fail_fast)


class RayExecutor:
    def __init__(self, workers: int, address: str | None = None):
        if workers < 1:
            raise ValueError("ray executor needs at least one worker")
        self.workers = workers
        self.address = address

    def _init(self) -> bool:
        """Connect or start Ray; True when this executor started it (and so shuts it down)."""
        ray = _ray()
        if ray.is_initialized():
            return False
        if self.address:
            ray.init(address=self.address, log_to_driver=True)
        else:
            ray.init(num_cpus=self.workers, include_dashboard=False, log_to_driver=True)
        return True

    def map_items(self, run: RunContext, items: list[Item], plan: list[str], force: set[str],
                  fail_fast: bool, progress: bool) -> Iterator[tuple[str, list]]:
        ray = _ray()
        owned = self._init()
        worker_cls = ray.remote(num_cpus=1)(_ItemWorker)
        # No more actors than CPUs: an actor that cannot be placed would hold its items forever.
        cpus = int(ray.cluster_resources().get("CPU", self.workers))
        n = max(1, min(self.workers, len(items), cpus))
        actors = [worker_cls.remote(run.manifest, stage_package(run)) for _ in range(n)]
        pending: dict[Any, Any] = {}  # object ref -> the actor running it
        queue = iter(items)

        def submit(actor) -> None:
            item = next(queue, None)
            if item is not None:
                pending[actor.process.remote(item, plan, set(force), fail_fast)] = actor

        try:
            for _ in range(IN_FLIGHT_PER_WORKER):
                for a in actors:
                    submit(a)
            with progress_bar(len(items), progress) as bar:
                while pending:
                    [ref], _ = ray.wait(list(pending), num_returns=1)
                    actor = pending.pop(ref)
                    try:
                        result = ray.get(ref)
                    except ray.exceptions.RayTaskError as e:
                        raise e.as_instanceof_cause() from None  # e.g. RunAborted, as in-process
                    submit(actor)
                    bar.update(1)
                    yield result
        finally:
            for a in actors:  # also drops their queued items (force-cancel is not for actor tasks)
                ray.kill(a)
            if owned:
                ray.shutdown()
