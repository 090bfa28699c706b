"""What two stores must agree on: result keys, records, object hashes, shard files."""

from __future__ import annotations

import json
from pathlib import Path

import yaml


def _files(root: Path) -> list[Path]:
    # Leftover ``.tmp-*`` files of a killed writer are not part of the store's state.
    return sorted(p for p in root.rglob("*") if p.is_file() and not p.name.startswith(".tmp-"))


def snapshot(store: Path) -> dict:
    """The state of a store that no executor, worker count or kill may change.

    Records carry timings, so they are compared by what they mean (key, status, reason, outputs)."""
    latest = {str(p.relative_to(store / "latest")): json.loads(p.read_bytes())["key"]
              for p in _files(store / "latest")}
    records = {}
    for p in _files(store / "records"):
        r = json.loads(p.read_bytes())
        records[r["stage"], r["key"]] = (r["item"], r["status"], r["reason"], r["outputs"])
    shards = {p.name: p.read_bytes() for p in _files(store / "shards")}
    return {"latest": latest, "records": records, "objects": [p.name for p in _files(store / "objects")],
            "shards": shards}


def write_manifest(path: Path, root: Path, store: Path, **extra) -> Path:
    """A manifest file for ``egomine run`` on the synthetic dataset at ``root``."""
    data = {"name": "test", "store": str(store),
            "dataset": {"root": str(root), "narrations": ["EPIC_100_train.csv"],
                        "verb_classes": "EPIC_100_verb_classes.csv", "noun_classes": "EPIC_100_noun_classes.csv",
                        "video_info": "EPIC_100_video_info.csv", "frames": "rgb_frames"}}
    data.update(extra)
    path.write_text(yaml.safe_dump(data))
    return path
