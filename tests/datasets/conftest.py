"""Tiny synthetic data (1 video, 2 interactions) in the Ego4D and generic layouts, made once per module."""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path

import pytest

from egomine.io.detections import write_detections_jsonl
from egomine.io.epic import frame_rate_for, read_narrations
from egomine.io.generic import write_generic_narrations_csv
from egomine.io.hoa import HOADetections
from egomine.synth.camera import HEIGHT, WIDTH

GENERIC_VIDEO = "kitchen-cam-1"  # not an EPIC id: its rate must come from the manifest


@pytest.fixture(scope="package")
def epic_synth(tmp_path_factory) -> Path:
    from egomine.synth import generate

    root = tmp_path_factory.mktemp("epic")
    generate(root, preset="easy", seed=3, n_videos=1, interactions_per_video=2)
    return root


@pytest.fixture(scope="package")
def ego4d_root(epic_synth, tmp_path_factory) -> Path:
    from egomine.synth.ego4d import write_ego4d

    root = tmp_path_factory.mktemp("ego4d")
    write_ego4d(epic_synth, root)
    return root


def write_generic(epic_root: Path, out: Path) -> float:
    """The synthetic EPIC data as 'any other video': a frames folder, a simple CSV, JSON-lines
    detections (pixels of the 456x256 frames). Returns the frames' rate."""
    rows = read_narrations(epic_root / "EPIC_100_train.csv").rows
    (vid, pid), = {(n.video_id, n.participant_id) for n in rows}
    shutil.copytree(epic_root / pid / "rgb_frames" / vid, out / "rgb_frames" / GENERIC_VIDEO)
    hoa = HOADetections(epic_root / "hand-objects" / pid / f"{vid}.pkl", WIDTH, HEIGHT, 0.0, 0.0)
    write_detections_jsonl(out / "detections" / f"{GENERIC_VIDEO}.jsonl", [hoa.get(k) for k in range(1, len(hoa) + 1)])
    rate = float(frame_rate_for(vid))
    # Times of the frames the EPIC rows name, on the generic clock (frame k shows (k - 1) / F).
    write_generic_narrations_csv(out / "narrations.csv", [
        replace(n, video_id=GENERIC_VIDEO, participant_id="", start_sec=(n.start_frame - 1) / rate,
                stop_sec=(n.stop_frame - 1) / rate) for n in rows])
    return rate


@pytest.fixture(scope="package")
def generic_root(epic_synth, tmp_path_factory) -> tuple[Path, float]:
    root = tmp_path_factory.mktemp("generic")
    return root, write_generic(epic_synth, root)


def ego4d_manifest(root: Path, store: Path, **dataset):
    from egomine.manifest import parse_manifest

    ds = {"format": "ego4d", "root": str(root), "narrations": ["v2/annotations/narration.json"],
          "fho": "v2/annotations/fho_main.json", "detections": "detections", **dataset}
    return parse_manifest({"name": "ego4d-test", "store": str(store), "dataset": ds})


def generic_manifest(root: Path, rate: float, store: Path, **dataset):
    from egomine.manifest import parse_manifest

    ds = {"format": "generic", "root": str(root), "narrations": ["narrations.csv"], "detections": "detections",
          "frame_rate": rate, **dataset}
    return parse_manifest({"name": "generic-test", "store": str(store), "dataset": ds})
