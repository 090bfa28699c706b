"""The keys of an item's stages: what each derives from, computed once per video and item.

A key is the hash of the stage's name, version, effective parameters, backend identities, the item
and the keys of its upstream results (DESIGN.md "Stage identity"); ``KeyTemplate`` serialises the
fixed part once per stage, and ``item_memo`` names everything an item's keys for a plan derive
from, so the record index can keep the keys themselves.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from egomine.engine.context import DATASET_ITEM, Item, RunContext
from egomine.engine.keys import stage_key
from egomine.engine.recindex import RecordIndex, Row
from egomine.engine.stage import StageSpec
from egomine.errors import EgomineError
from egomine.fileio import canonical_json, sha256_hex


def _file_fingerprint(path: Path) -> str:
    return sha256_hex(path.read_bytes()) if path.is_file() else "missing"


def dataset_fingerprint(run: RunContext) -> dict[str, str]:
    """Content hashes of the annotation files the dataset stage reads."""
    cfg = run.manifest.dataset
    root = run.manifest.dataset_root
    files = list(cfg.narrations) + [f for f in (cfg.verb_classes, cfg.noun_classes, cfg.video_info, cfg.fho) if f]
    return {f: _file_fingerprint(root / f) for f in files}


def key_material(run: RunContext, spec: StageSpec, item_id: str, upstream: dict[str, str]) -> dict[str, Any]:
    return {
        "stage": spec.name,
        "version": spec.version,
        "params": dict(run.params(spec.name)),
        "backends": run.backend_identities(spec.name),
        "item": item_id,
        "upstream": upstream,
    }


def key_of(m: dict[str, Any]) -> str:
    """The key of a ``key_material``."""
    return stage_key(m["stage"], m["version"], m["params"], m["backends"], m["item"], m["upstream"])


def dataset_key(run: RunContext, spec: StageSpec) -> tuple[str, dict[str, Any]]:
    """(key, material) of the dataset stage: its upstream is the hash of the annotation files it reads."""
    files = sha256_hex(repr(sorted(dataset_fingerprint(run).items())).encode())
    material = key_material(run, spec, DATASET_ITEM, {"files": files})
    return key_of(material), material


def video_data_hash(run: RunContext, video: str, participant: str | None = None) -> str:
    """The hash of a video's data and how the dataset reads it (thresholds, sources), not where it
    lies; computed once per video and run context."""
    if video not in run.data_hashes:
        if participant and hasattr(run.dataset, "know_participant"):
            # The item knows its participant folder: finding it needs no read of the narrations.
            run.dataset.know_participant(video, participant)
        cfg = run.manifest.dataset.model_dump(exclude={"root"})
        try:
            files = run.dataset.fingerprint(video)
        except EgomineError as e:
            # An unreadable video fails its items (the stage meets the same error), not the whole run.
            files = {"unreadable": type(e).__name__}
        run.data_hashes[video] = sha256_hex(canonical_json({"files": files, "config": cfg}))
    return run.data_hashes[video]


def item_upstream(run: RunContext, spec: StageSpec, item: Item, keys: dict[str, str]) -> dict[str, str]:
    up = {"item": item.hash}
    video = item.data.get("video_id")
    if video:
        up["data"] = video_data_hash(run, video, item.data.get("participant_id"))
    for name in spec.inputs:
        up[name] = keys[name]
    return up


def item_key(run: RunContext, spec: StageSpec, item: Item, keys: dict[str, str]) -> tuple[str, dict[str, str]]:
    """The key of ``spec`` for ``item`` given its upstream keys, and the upstream part of it."""
    up = item_upstream(run, spec, item, keys)
    # Item ids are checked (check_item_id), stage names are identifiers, the values hex digests.
    return run.key_template(spec.name).key_plain(item.id, up), up


def item_memo(run: RunContext, item: Item, plan: list[str]) -> str:
    """The hash of all the keys of ``plan`` derive from for ``item``: the plan's key templates,
    the item, its video's data. Equal memos, equal keys: the record index keeps them under it."""
    if tuple(plan) not in run.plan_ids:
        parts = [run.key_template(n).identity + "<" + ",".join(run.specs[n].inputs) for n in plan]
        run.plan_ids[tuple(plan)] = sha256_hex("|".join(parts).encode())
    video = item.data.get("video_id")
    data = video_data_hash(run, video, item.data.get("participant_id")) if video else ""
    return sha256_hex(f"{run.plan_ids[tuple(plan)]}:{item.id}:{item.hash}:{data}".encode())


def item_rows(run: RunContext, index: RecordIndex, item: Item, plan: list[str]) -> tuple[str, list[Row]]:
    """(memo, rows) of ``item`` for ``plan``: the index's rows when it has them (their tokens not
    yet checked), else the computed keys with nothing known about their records."""
    memo = item_memo(run, item, plan)
    rows = index.rows(memo)
    if rows is None or len(rows) != len(plan):
        keys: dict[str, str] = {}
        for name in plan:
            keys[name] = item_key(run, run.specs[name], item, keys)[0]
        rows = [(keys[n], None, None, None) for n in plan]
    return memo, rows
