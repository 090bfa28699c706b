"""One mined synthetic store shared by the QA tests (mining is the slow part)."""

from __future__ import annotations

import pytest

from egomine.engine import runner
from tests.conftest import make_manifest


@pytest.fixture(scope="package")
def mined(synth_root, tmp_path_factory):
    """A manifest whose store holds the whole pipeline, quality included, for the synthetic dataset."""
    m = make_manifest(synth_root, tmp_path_factory.mktemp("qa-store"))
    runner.run_pipeline(m, ["shard", "quality"], progress=False)
    return m
