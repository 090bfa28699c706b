"""Depth in shard samples: what the shard stage stores and how it says which backend made it."""

from __future__ import annotations

import numpy as np
import pytest

from egomine.backends.depth.classical import ClassicalDepth
from egomine.mining.crop import crop_depth
from stages.shard import DEPTH_NOTES


def test_classical_depth_is_the_declared_ramp_and_says_so() -> None:
    est = ClassicalDepth()
    crop = np.random.default_rng(0).integers(0, 255, (40, 30, 3), dtype=np.uint8)
    d = crop_depth(est, crop)
    assert d.dtype == np.uint16 and d.shape == (40, 30)
    assert d[0].min() == 65535 and d[-1].max() == 0  # top far, bottom near, whatever the image shows
    assert np.array_equal(d, crop_depth(est, np.zeros_like(crop)))  # it ignores the content
    assert est.source == "classical" and "not an estimate" in DEPTH_NOTES[est.source]


def test_depth_anything_source_and_range(tmp_path) -> None:
    pytest.importorskip("transformers")
    from egomine.backends.depth.hf import DepthAnythingEstimator
    from egomine.testing.random_models import build_depth_anything

    est = DepthAnythingEstimator(str(build_depth_anything(tmp_path / "da")), device="cpu", input_size=56)
    crop = np.random.default_rng(1).integers(0, 255, (50, 64, 3), dtype=np.uint8)
    d = crop_depth(est, crop)
    assert est.source == "depth-anything" and est.source in DEPTH_NOTES
    assert d.dtype == np.uint16 and d.shape == (50, 64) and d.min() == 0 and d.max() == 65535
