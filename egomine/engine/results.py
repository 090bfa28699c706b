"""Every item's current results for a manifest, as the runner would key them now (read-only)."""

from __future__ import annotations

from egomine.engine.context import Item, RunContext, StageResult
from egomine.engine.item_run import items_from, run_dataset_stage
from egomine.engine.itemkeys import item_key
from egomine.engine.stage import StageSpec, dataset_stages, discover, item_order
from egomine.manifest import Manifest


def item_keys(run: RunContext, item: Item, order: list[str] | None = None) -> dict[str, str]:
    """The key each item stage of ``order`` has for ``item`` under the manifest now (nothing is run)."""
    keys: dict[str, str] = {}
    for name in order or item_order(run.specs):
        keys[name] = item_key(run, run.specs[name], item, keys)[0]
    return keys


def item_results(run: RunContext, item: Item, order: list[str] | None = None) -> dict[str, StageResult]:
    """The results in the store under the keys the manifest gives ``item`` now; absent stages are missing."""
    out: dict[str, StageResult] = {}
    for name, key in item_keys(run, item, order).items():
        rec = run.store.read_record(name, key)
        if rec is not None:
            out[name] = StageResult(run.store, rec)
    return out


def manifest_items(manifest: Manifest, specs: dict[str, StageSpec] | None = None) -> tuple[RunContext, list[Item]]:
    """A run context and the items of the manifest's dataset stage (computing it if it is missing)."""
    specs = specs or discover()
    run = RunContext(manifest, specs)
    items: list[Item] = []
    for name in dataset_stages(specs):
        rec, _ = run_dataset_stage(run, specs[name])
        items = items_from(run, rec)
    return run, items
