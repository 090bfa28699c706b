"""ShardDataset with torch's default collate, resize, and the --min-quality default."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from torch.utils.data import DataLoader

from egomine.quality import DEFAULT_MIN_QUALITY
from egomine.shards.dataset import ShardDataset, collate_safe_meta
from egomine.shards.index import write_indexed_shards
from egomine.shards.sample import encode_sample, make_label_map
from tests.shards.helpers import make_sample, tool_arrays


def test_default_collate_batches_resized_items(tmp_path: Path) -> None:
    samples = []
    for k, (h, w) in enumerate(((64, 96), (60, 70), (70, 90))):  # crops of different sizes
        img, masks, depth = tool_arrays(k, h, w)
        meta = {"noun": "knife", "affordances": ["grasp", "cut"], "video_id": "V", "quality": 0.5,
                "narrations": {"take": f"n{k}", "use": None}}  # shards before v3 stored None here
        samples.append(encode_sample(f"s{k}", meta, img, make_label_map(img.shape[:2], masks), depth))
    index = write_indexed_shards(samples, tmp_path / "shards")
    ds = ShardDataset(index, resize=32, min_quality=None)
    batch = next(iter(DataLoader(ds, batch_size=3)))  # torch's default collate
    assert batch["image"].shape == (3, 3, 32, 32) and batch["label"].shape == (3, 32, 32)
    assert batch["label"].dtype == torch.int64 and batch["depth"].shape == (3, 1, 32, 32)
    assert batch["meta"]["sample_id"] == [s.sample_id for s in samples]
    assert [list(x) for x in zip(*batch["meta"]["affordances"], strict=True)] == [s.affordances for s in samples]
    with pytest.raises(ValueError, match="resize"):
        ShardDataset(index, resize=32, augment=True, min_quality=None)


def test_meta_has_no_none_and_full_metadata_stays_reachable(tmp_path: Path) -> None:
    s = make_sample(1)
    s.meta["narrations"] = {"take": "n1", "use": None}
    safe = collate_safe_meta(s.meta)
    assert safe["narrations"] == {"take": "n1", "use": ""} and "points" not in safe
    assert safe["depth_source"] == "" and safe["frames"] == {"contact": 101, "precontact": 91}
    index = write_indexed_shards([s, make_sample(2)], tmp_path / "shards")
    ds = ShardDataset(index, augment=True, min_quality=None)  # augmented items are one size already
    batch = next(iter(DataLoader(ds, batch_size=2)))
    assert batch["meta"]["frames"]["contact"].tolist() == [101, 102]
    assert ds.metadata(0)["points"] == s.meta["points"]


def test_min_quality_default_comes_from_quality_module(tmp_path: Path) -> None:
    samples = [make_sample(k, quality=q) for k, q in enumerate((0.0, 0.3, 0.9))]
    index = write_indexed_shards(samples, tmp_path / "shards")
    assert len(ShardDataset(index)) == sum(s.meta["quality"] >= DEFAULT_MIN_QUALITY for s in samples)
    assert ShardDataset(index, min_quality=0.5).sample_ids == [samples[2].sample_id]
    assert len(ShardDataset(index, min_quality=None)) == 3
