"""The Ray executor gives the same store as the in-process run."""

from __future__ import annotations

import pytest

from egomine.engine.runner import run_pipeline
from tests.conftest import make_manifest
from tests.scale.helpers import snapshot

ray = pytest.importorskip("ray")


@pytest.fixture
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_ray_results_are_byte_identical_to_in_process(synth_root, tmp_path, local_ray, reference):
    m = make_manifest(synth_root, tmp_path / "ray")
    summary = run_pipeline(m, "shard", executor="ray", workers=2, progress=False)
    assert summary.items == 3 and summary.executed > 0
    assert snapshot(m.store_path) == reference
    # A second Ray run finds everything done and computes nothing.
    again = run_pipeline(m, "shard", executor="ray", workers=2, progress=False)
    assert again.executed == 0
    assert ray.is_initialized()  # a Ray the caller started is left to the caller
