"""The demo's store keys are pinned: a change that only moves code (a refactor) must not recompute a
user's store. A change of behaviour bumps a stage VERSION or a parameter, and updates the pin here
in the same commit, saying so."""

from __future__ import annotations

import hashlib
from pathlib import Path

import yaml

from egomine.engine.context import DATASET_ITEM
from egomine.engine.results import item_keys, manifest_items
from egomine.manifest import parse_manifest
from egomine.synth import generate

DEMO = Path(__file__).resolve().parents[2] / "manifests" / "synthetic.yaml"

# sha256 of the sorted "item stage key" lines below; update only with a VERSION or parameter change.
PINNED = "ac686e82d7300fee5be40ed14425ce66e62308b8bfead504b7e17f929b38e2a6"  # precontact v22 (the reach's sizes scale with the frame), v21 (the missed handle's bar joined), segment v10 (its record says whether the axis split cut and how many holes were filled) / quality v21 (refit on segment v9), segment v9 / clips v9 (a solid head's enclosed holes filled; items carry `head`), quality v20 (refit on segment v8), segment v8 / clips v8 (tools whose parts lie along them split by a cut across the axis; items carry `parts`), the verb table (a fork serves), clips v7 (a put of food or material names what is put, not a release of the held tool), clips v6 (a narration's first word as its verb where the verb column names none known), quality v19 (stored_transfer no longer scored; refit), precontact earliest_view (a new parameter, off), segment v7 / shard v5 (the functional point on the functional part shipped), quality v18 (stability check on the view the chosen one agreed with; refit) / precontact v19 (that view and its homography recorded), clips v5 (a spoon does not pour; a take naming the tool in another role is no retake; a knife opens packaging), quality v17 (refit on precontact v18), precontact v18 (grasp points never share a pixel) and hand_near_views (a new parameter, default as before), clips v4 (a use row may name what its verb acts on: scissors open a bag), quality v16 (calibration fitted on three seeds), segment v6 (no graspable pixel in a hole the object's colours enclose), quality v15 (its check finishes masks as segment does), contact v7 (the offset must point into its object) / v6 and precontact v17 (each view's object box a median over neighbouring frames; no grasp point in a handle's hole), quality VERSION 14 (refit), tooluse v3 / functional v4 / correspond v9 (the use point taken only where a correspondence carries it), detect v3, shard v4


def _demo_key_lines(tmp_path: Path) -> list[str]:
    data = yaml.safe_load(DEMO.read_text())
    data["store"] = str(tmp_path / "store")
    data["dataset"]["root"] = str(tmp_path / "data")
    manifest = parse_manifest(data)
    s = manifest.synth
    generate(manifest.dataset_root, preset=s.preset, seed=s.seed, n_videos=s.videos,
             interactions_per_video=s.interactions_per_video)
    run, items = manifest_items(manifest)
    lines = [f"{DATASET_ITEM} {name} {run.store.latest_key(name, DATASET_ITEM)}"
             for name, spec in run.specs.items() if spec.scope == "dataset"]
    for item in items:
        video = item.data.get("video_id")
        if video:
            # Frame fingerprints hold mtimes and encoder bytes (a fresh generation differs by
            # machine): the pin is of what the code puts into keys, so the video hash is fixed.
            run.data_hashes[video] = hashlib.sha256(f"video:{video}".encode()).hexdigest()
        lines += [f"{item.id} {stage} {key}" for stage, key in item_keys(run, item).items()]
    return sorted(lines)


def test_demo_store_keys_are_pinned(tmp_path: Path) -> None:
    lines = _demo_key_lines(tmp_path)
    assert len(lines) > 6 * 8  # every item stage of every demo interaction
    digest = hashlib.sha256("\n".join(lines).encode()).hexdigest()
    assert digest == PINNED, "\n".join(lines[:20])
