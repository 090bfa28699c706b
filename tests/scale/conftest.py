"""One uninterrupted in-process run of the synthetic dataset: the store every other run must equal."""

from __future__ import annotations

import pytest

from egomine.engine.runner import run_pipeline
from tests.conftest import make_manifest
from tests.scale.helpers import snapshot


@pytest.fixture(scope="session")
def reference(synth_root, tmp_path_factory) -> dict:
    m = make_manifest(synth_root, tmp_path_factory.mktemp("reference"))
    run_pipeline(m, "shard", progress=False)
    snap = snapshot(m.store_path)
    assert snap["shards"], "the reference run wrote no shard"
    return snap
