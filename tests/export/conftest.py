"""The synthetic demo (2 videos x 3 interactions, as manifests/synthetic.yaml) mined to shards once."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from egomine.shards.index import ShardIndex
from egomine.shards.sample import Sample


@pytest.fixture(scope="session")
def demo_manifest(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A manifest file of the mined demo (its store holds the shards)."""
    from egomine.engine import runner
    from egomine.manifest import load_manifest
    from egomine.synth import generate

    root = tmp_path_factory.mktemp("demo")
    generate(root / "data", preset="easy", seed=0, n_videos=2, interactions_per_video=3)
    doc = {"name": "test", "store": str(root / "store"),
           "dataset": {"root": str(root / "data"), "narrations": ["EPIC_100_train.csv"],
                       "verb_classes": "EPIC_100_verb_classes.csv", "noun_classes": "EPIC_100_noun_classes.csv",
                       "video_info": "EPIC_100_video_info.csv", "frames": "rgb_frames"}}
    path = root / "manifest.yaml"
    path.write_text(yaml.safe_dump(doc))
    runner.run_pipeline(load_manifest(path), "shard", progress=False)
    return path


@pytest.fixture(scope="session")
def demo(demo_manifest: Path) -> tuple[ShardIndex, list[Sample]]:
    index = ShardIndex.load(demo_manifest.parent / "store" / "shards" / "index-test.json")
    return index, [index.open_sample(e.sample_id) for e in index]
