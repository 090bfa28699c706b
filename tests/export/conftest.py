"""The synthetic demo (2 videos x 3 interactions, as manifests/synthetic.yaml) mined to shards once."""

from __future__ import annotations

from pathlib import Path

import pytest

from egomine.shards.index import ShardIndex
from egomine.shards.sample import Sample
from tests.conftest import make_manifest


@pytest.fixture(scope="session")
def demo(tmp_path_factory: pytest.TempPathFactory) -> tuple[ShardIndex, list[Sample]]:
    from egomine.engine import runner
    from egomine.synth import generate

    root = tmp_path_factory.mktemp("demo")
    generate(root, preset="easy", seed=0, n_videos=2, interactions_per_video=3)
    m = make_manifest(root, tmp_path_factory.mktemp("demo-store"))
    runner.run_pipeline(m, "shard", progress=False)
    index = ShardIndex.load(Path(m.store_path) / "shards" / "index-test.json")
    return index, [index.open_sample(e.sample_id) for e in index]
