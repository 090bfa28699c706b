"""``egomine status``: per stage, what is done (ok / skipped by reason / failed), stale or missing."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

from egomine.engine.context import DATASET_ITEM, Item, RunContext
from egomine.engine.item_run import items_from
from egomine.engine.itemkeys import dataset_key
from egomine.engine.results import item_keys
from egomine.engine.stage import StageSpec, dataset_stages, discover, item_order, topological_order
from egomine.manifest import Manifest


@dataclass
class StageStatus:
    ok: int = 0
    skipped: Counter = field(default_factory=Counter)
    failed: int = 0
    stale: int = 0
    missing: int = 0
    upstream_blocked: int = 0

    def as_dict(self) -> dict:
        return {"ok": self.ok, "skipped": dict(self.skipped), "failed": self.failed, "stale": self.stale,
                "missing": self.missing, "blocked_by_upstream": self.upstream_blocked}


def _classify(run: RunContext, st: StageStatus, name: str, item_id: str, key: str) -> None:
    rec = run.store.read_record(name, key)
    if rec is None:
        latest = run.store.latest_key(name, item_id)
        if latest is not None and latest != key:
            st.stale += 1
        else:
            st.missing += 1
    elif rec.status == "ok":
        st.ok += 1
    elif rec.status == "failed":
        st.failed += 1
    elif rec.reason == "upstream_not_ok":
        st.upstream_blocked += 1
    else:
        st.skipped[rec.reason or "unspecified"] += 1


def pipeline_status(manifest: Manifest, specs: dict[str, StageSpec] | None = None) -> tuple[dict[str, StageStatus], int]:
    """Status per stage in DAG order, and the number of items the dataset stage yields."""
    specs = specs or discover()
    run = RunContext(manifest, specs)
    order = topological_order(specs)
    out: dict[str, StageStatus] = {n: StageStatus() for n in order}
    items: list[Item] = []
    for name in dataset_stages(specs):
        key = dataset_key(run, specs[name])[0]
        _classify(run, out[name], name, DATASET_ITEM, key)
        rec = run.store.read_record(name, key)
        if rec is not None:
            items = items_from(run, rec)
    item_stages = item_order(specs)
    for item in items:
        for name, key in item_keys(run, item, item_stages).items():
            _classify(run, out[name], name, item.id, key)
    return out, len(items)


def format_status(status: dict[str, StageStatus], n_items: int, manifest: Manifest) -> str:
    lines = [f"manifest {manifest.name}: {n_items} interaction items; store {manifest.store_path}", ""]
    lines.append(f"{'stage':<12}{'ok':>6}{'skipped':>9}{'failed':>8}{'blocked':>9}{'stale':>7}{'missing':>9}")
    for name, st in status.items():
        lines.append(f"{name:<12}{st.ok:>6}{sum(st.skipped.values()):>9}{st.failed:>8}"
                     f"{st.upstream_blocked:>9}{st.stale:>7}{st.missing:>9}")
    reasons = [(n, r, c) for n, st in status.items() for r, c in sorted(st.skipped.items())]
    if reasons:
        lines += ["", "skipped, by reason:"]
        lines += [f"  {n:<12}{r:<34}{c:>5}" for n, r, c in reasons]
    lines += ["", "blocked = skipped because an upstream stage did not produce a result;",
              "stale = computed with other parameters/code/data than the manifest's now; missing = never run."]
    return "\n".join(lines)
