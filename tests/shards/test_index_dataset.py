from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from egomine.errors import InputError
from egomine.shards import ShardIndex, write_indexed_shards
from egomine.shards.dataset import CROP, ShardDataset, collate, collate_safe_meta
from tests.shards.helpers import make_samples


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list]:
    out = tmp_path_factory.mktemp("run")
    samples = make_samples(9)
    write_indexed_shards(samples, out, samples_per_shard=4)
    return out / "index.json", samples


def test_index_round_trip_and_open_sample(run: tuple[Path, list]) -> None:
    path, samples = run
    index = ShardIndex.load(path)
    assert [e.sample_id for e in index] == [s.sample_id for s in samples]
    assert sum(s.count for s in index.shards) == len(samples) and len(index.shards) == 3
    for s in reversed(samples):  # any order: each sample found by its message order
        got = index.open_sample(s.sample_id)
        assert got.meta == s.meta and got.label_png == s.label_png and got.depth_png == s.depth_png
    with pytest.raises(KeyError):
        index.open_sample("nope")
    clone = pickle.loads(pickle.dumps(index))
    assert clone._readers == {} and clone.open_sample(samples[0].sample_id).sample_id == samples[0].sample_id


def test_bad_index_file_is_an_input_error(tmp_path: Path) -> None:
    bad = tmp_path / "index.json"
    bad.write_text('{"version": 1, "samples": [')
    with pytest.raises(InputError, match="index.json"):
        ShardIndex.load(bad)
    bad.write_text('{"version": 1, "samples": [{"x": 1}], "shards": []}')
    with pytest.raises(InputError, match="malformed"):
        ShardIndex.load(bad)


def test_dataset_yields_what_the_shards_hold(run: tuple[Path, list]) -> None:
    path, samples = run
    ds = ShardDataset(path, min_quality=None)
    assert len(ds) == len(samples)
    for i, s in enumerate(samples):
        item = ds[i]
        img = s.image()
        assert item["image"].dtype == torch.float32 and item["image"].shape == (3, *img.shape[:2])
        # RGB order: channel 0 of the item is the red channel (BGR index 2) of the crop
        assert np.allclose(item["image"][0].numpy() * 255, img[:, :, 2], atol=0.5)
        assert item["label"].dtype == torch.int64 and np.array_equal(item["label"].numpy(), s.label())
        assert ("depth" in item) == (s.depth_png is not None)
        if "depth" in item:
            assert np.allclose(item["depth"][0].numpy() * 65535, s.depth(), atol=0.5)
        assert item["meta"] == collate_safe_meta(s.meta) and ds.metadata(i) == s.meta


def test_filters(run: tuple[Path, list]) -> None:
    path, samples = run
    knives = ShardDataset(path, nouns={"knife"}, min_quality=None)
    assert knives.sample_ids == [s.sample_id for s in samples if s.meta["noun"] == "knife"]
    scoop = ShardDataset(path, affordances={"scoop"}, min_quality=None)
    assert scoop.sample_ids == [s.sample_id for s in samples if "scoop" in s.meta["affordances"]]
    good = ShardDataset(path, min_quality=0.5)
    assert good.sample_ids == [s.sample_id for s in samples if s.meta["quality"] >= 0.5]
    assert 0 < len(good) < len(samples)
    some = {samples[0].sample_id, samples[3].sample_id}
    assert ShardDataset(path, include=some, exclude={samples[3].sample_id}, min_quality=None).sample_ids == [samples[0].sample_id]
    sized = ShardDataset(path, nouns={"spoon"}, size=7, min_quality=None)
    assert len(sized) == 7 and {sized[i]["meta"]["noun"] for i in range(7)} == {"spoon"}


def _marked_agreement(item: dict) -> tuple[float, float]:
    """Fraction of handle pixels (label 1) that are red, and of blade pixels (label 2) that are blue."""
    img, lab = item["image"].numpy(), item["label"].numpy()
    red = (img[0] > 0.6) & (img[2] < 0.4)
    blue = (img[2] > 0.6) & (img[0] < 0.4)
    return float(red[lab == 1].mean()), float(blue[lab == 2].mean())


def test_augmentation_keeps_image_label_and_depth_aligned(run: tuple[Path, list]) -> None:
    path, _ = run
    ds = ShardDataset(path, augment=True, seed=3, min_quality=None)
    flips = set()
    for i in range(len(ds)):
        item = ds[i]
        assert item["image"].shape == (3, CROP, CROP) and item["label"].shape == (CROP, CROP)
        if "depth" in item:
            assert item["depth"].shape == (1, CROP, CROP)
            d, lab = item["depth"][0].numpy() * 65535, item["label"].numpy()
            for value, part in ((10000, 0), (20000, 1), (30000, 2)):
                assert abs(np.median(d[lab == part]) - value) < 200
        r, b = _marked_agreement(item)
        assert r > 0.95 and b > 0.95
        lab = item["label"].numpy()
        ys, xs = np.nonzero(lab == 1)
        yb, xb = np.nonzero(lab == 2)
        flips.add((xs.mean() > xb.mean(), ys.mean() > yb.mean()))  # handle right of / below blade
    assert len(flips) > 1  # the draws actually flip
    # deterministic per (seed, epoch, index), and the epoch changes the draw
    assert torch.equal(ds[2]["label"], ShardDataset(path, augment=True, seed=3, min_quality=None)[2]["label"])
    labels0 = [ds[i]["label"] for i in range(len(ds))]
    ds.set_epoch(1)
    assert any(not torch.equal(a, ds[i]["label"]) for i, a in enumerate(labels0))


def test_dataloader_with_two_workers(run: tuple[Path, list]) -> None:
    path, samples = run
    ds = ShardDataset(path, augment=True, seed=1, min_quality=None)
    ds.index.open_sample(samples[0].sample_id)  # an open reader in the parent must not break workers
    loader = DataLoader(ds, batch_size=3, num_workers=2, collate_fn=collate)
    seen = []
    for batch in loader:
        assert batch["image"].shape[1:] == (3, CROP, CROP) and batch["label"].dtype == torch.int64
        seen += [m["sample_id"] for m in batch["meta"]]
    assert seen == [s.sample_id for s in samples]
