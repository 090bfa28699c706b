from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from egomine.errors import EgomineError
from egomine.export import AFFORDANCE_CLASSES, export_gat, export_locate, export_ooal
from egomine.shards import Sample, read_shard, write_shards
from tests.shards.helpers import make_sample, make_samples

PROV = {"review": {"rejected": ["s999"]}, "filters": {"min_quality": 0.0}}


@pytest.fixture(scope="module")
def sharded(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[Sample], set[str]]:
    """Samples as read back from shards (so they carry their shard hash)."""
    infos = write_shards(make_samples(12), tmp_path_factory.mktemp("shards"), samples_per_shard=5)
    return [s for i in infos for s in read_shard(i.path)], {i.sha256 for i in infos}


def _masks(s: Sample) -> dict[str, np.ndarray]:
    lab = s.label()
    return {a: lab == i + 1 for i, a in enumerate(s.affordances)}


def _read(path: Path, flags: int = cv2.IMREAD_UNCHANGED) -> np.ndarray:
    img = cv2.imread(str(path), flags)
    assert img is not None, path
    return img


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_gat_layout_labels_and_split(tmp_path: Path, sharded: tuple[list[Sample], set[str]]) -> None:
    samples, shard_hashes = sharded
    out = tmp_path / "gat"
    summary = export_gat(samples, out, eval_fraction=0.5, provenance=PROV)
    train = {p.name[: -len("-img.jpg")] for p in (out / "train").glob("*-img.jpg")}
    evals = {p.stem for p in (out / "eval" / "JPEGImages").glob("*.jpg")}
    assert train and evals and not train & evals and train | evals == {s.sample_id for s in samples}
    assert summary.counts["train"] == len(train) and summary.counts["eval"] == len(evals)
    for s in samples:
        sid, masks = s.sample_id, _masks(s)
        if sid in train:
            assert (out / "train" / f"{sid}-img.jpg").read_bytes() == s.image_jpeg
            label = _read(out / "train" / f"{sid}-label.png")
            assert label.dtype == np.uint8 and set(np.unique(label)) == {0, 128, 255}
            assert np.array_equal(label == 128, masks["grasp"])
            assert np.array_equal(label == 255, masks[s.affordances[1]])
            depth = out / "train" / "depth" / f"{sid}-img_graydepth.png"
        else:
            assert (out / "eval" / "JPEGImages" / f"{sid}.jpg").read_bytes() == s.image_jpeg
            classes = np.load(out / "eval" / "SegmentationClassNpy" / f"{sid}.npy")
            assert classes.shape == s.label().shape
            for name, mask in masks.items():
                assert np.array_equal(classes == AFFORDANCE_CLASSES.index(name), mask)
            assert np.array_equal(classes == 0, ~(masks["grasp"] | masks[s.affordances[1]]))
            depth = out / "eval" / "depth" / "depth_gray" / f"{sid}_graydepth.png"
        assert depth.exists() == (s.depth_png is not None)
        if depth.exists():
            gray = _read(depth)
            assert gray.ndim == 2 and np.abs(gray.astype(int) - s.depth() / 257.0).max() <= 0.5
    doc = json.loads((out / "export.json").read_text())
    assert doc["format"] == "gat" and doc["provenance"] == PROV
    assert doc["sample_ids"] == sorted(s.sample_id for s in samples)
    assert set(doc["source_shards"]) == shard_hashes


def test_exports_are_deterministic_whatever_the_order(tmp_path: Path, sharded: tuple[list[Sample], set[str]]) -> None:
    samples, _ = sharded
    for fn in (export_gat, export_ooal, export_locate):
        a, b = tmp_path / f"{fn.__name__}-a", tmp_path / f"{fn.__name__}-b"
        fn(samples, a, provenance=PROV)
        fn(list(reversed(samples)), b, provenance=PROV)
        ta = _tree(a)
        assert len(ta) > 3 and ta == _tree(b)


def test_refuses_a_different_export_and_overwrites_on_request(tmp_path: Path, sharded: tuple[list[Sample], set[str]]) -> None:
    samples, _ = sharded
    out = tmp_path / "gat"
    export_gat(samples, out, provenance=PROV)
    before = _tree(out)
    again = export_gat(samples, out, provenance=PROV)
    assert again.unchanged and _tree(out) == before
    with pytest.raises(EgomineError, match="different export"):
        export_gat(samples[:4], out, provenance=PROV)
    with pytest.raises(EgomineError, match="different export"):
        export_ooal(samples, out, provenance=PROV)
    assert _tree(out) == before  # a refused export leaves the old one untouched
    replaced = export_gat(samples[:4], out, provenance={"other": 1}, overwrite=True)
    assert not replaced.unchanged and len(json.loads((out / "export.json").read_text())["sample_ids"]) == 4
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    with pytest.raises(EgomineError, match="not empty"):
        export_gat(samples, foreign, provenance=PROV, overwrite=True)
    assert (foreign / "notes.txt").read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gat", "mine"]  # no staging folders left


def test_ooal_one_best_image_per_noun(tmp_path: Path, sharded: tuple[list[Sample], set[str]]) -> None:
    samples, _ = sharded
    tie = [make_sample(50, noun="knife", quality=1.0), make_sample(51, noun="knife", quality=1.0)]
    out = tmp_path / "ooal"
    export_ooal(samples + tie[::-1], out, provenance=PROV)
    order = json.loads((out / "affordances.json").read_text())
    assert order == list(AFFORDANCE_CLASSES[1:])
    doc = json.loads((out / "export.json").read_text())
    nouns = {s.meta["noun"] for s in samples}
    assert set(doc["objects"]) == nouns and doc["objects"]["knife"] == tie[0].sample_id
    by_id = {s.sample_id: s for s in samples + tie}
    for noun, sid in doc["objects"].items():
        s = by_id[sid]
        best = max(float(x.meta["quality"]) for x in samples + tie if x.meta["noun"] == noun)
        assert s.meta["quality"] == best
        assert (out / f"{noun}.jpg").read_bytes() == s.image_jpeg
        maps = np.load(out / f"{noun}.npy")
        assert maps.dtype == np.uint8 and maps.shape == (len(order), *s.label().shape)
        for name, mask in _masks(s).items():
            assert np.array_equal(maps[order.index(name)] == 255, mask)
        others = [i for i, a in enumerate(order) if a not in s.affordances]
        assert not maps[others].any()


def test_locate_agd20k_layout(tmp_path: Path, sharded: tuple[list[Sample], set[str]]) -> None:
    samples, _ = sharded
    out = tmp_path / "locate"
    summary = export_locate(samples, out, eval_fraction=0.5, provenance=PROV)
    assert summary.counts["train"] and summary.counts["test"]
    n_exo = 0
    for s in samples:
        obj, sid = s.meta["noun"], s.sample_id
        test = (out / "testset" / "egocentric" / "grasp" / obj / f"{sid}.jpg").exists()
        for aff, mask in _masks(s).items():
            if test:
                assert (out / "testset" / "egocentric" / aff / obj / f"{sid}.jpg").read_bytes() == s.image_jpeg
                gt = _read(out / "testset" / "GT" / aff / obj / f"{sid}.png")
                assert gt.shape == mask.shape and gt.max() == 255
                assert gt[mask].mean() > 3 * gt[~mask].mean()  # the heat sits on the mined part
                assert mask[np.unravel_index(np.argmax(gt), gt.shape)]
            else:
                assert (out / "trainset" / "egocentric" / aff / obj / f"{sid}.jpg").read_bytes() == s.image_jpeg
                exo = out / "trainset" / "exocentric" / aff / obj / f"{sid}.jpg"
                assert exo.exists() == ("contact_jpeg" in s.attachments)
                if exo.exists():
                    assert exo.read_bytes() == s.attachments["contact_jpeg"]
                    n_exo += aff == "grasp"
    assert summary.counts["exocentric"] == n_exo
    assert summary.counts["no_contact"] == summary.counts["train"] - n_exo > 0


def test_unknown_affordance_is_a_clear_error(tmp_path: Path) -> None:
    s = make_sample(0)
    s.meta["affordances"] = ["grasp", "juggle"]
    with pytest.raises(EgomineError, match="juggle"):
        export_gat([s], tmp_path / "g", eval_fraction=1.0, provenance=PROV)
    assert not (tmp_path / "g").exists() and not list(tmp_path.iterdir())
