"""Shared fixtures: one small synthetic dataset per session, in the EPIC-100 formats."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

# Tests never reach a model hub.
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")

SHARED_FORMATS = Path(__file__).resolve().parents[1].parent / "shared" / "formats"


@pytest.fixture(scope="session")
def synth_root(tmp_path_factory) -> Path:
    from egomine.synth import generate

    root = tmp_path_factory.mktemp("synth")
    generate(root, preset="easy", seed=3, n_videos=1, interactions_per_video=3)
    return root


def make_manifest(root: Path, store: Path, **extra):
    from egomine.manifest import parse_manifest

    data = {"name": "test", "store": str(store),
            "dataset": {"root": str(root), "narrations": ["EPIC_100_train.csv"],
                        "verb_classes": "EPIC_100_verb_classes.csv", "noun_classes": "EPIC_100_noun_classes.csv",
                        "video_info": "EPIC_100_video_info.csv", "frames": "rgb_frames"}}
    data.update(extra)
    return parse_manifest(data)
