"""The GAT export against the layout contract of GAT's published loader.

Contract (facts read from Reagan1311/Aff-Grasp ``affordance-learning/data/ego_video_data.py``,
``train.py`` and ``test.py``; written here as data, the loader's path logic re-enacted):
TrainData(data_root) lists ``data_root/ego_train/*-img.jpg`` and keeps a file when
``dirname(data_root)/depth/<x>-img_graydepth.png`` and ``data_root/<x>-label.png`` exist; it reads
``data_root/ego_train/<x>-img.jpg``, ``data_root/depth/<x>-img_graydepth.png`` (any mode, converted
to RGB) and ``data_root/ego_train/<x>-label.png``; the noun is ``name.split('_')[0]`` then, if it
holds a '-', ``.split('-')[0]``; label 128 becomes grasp, 255 the affordance of the noun's
AFF2OBJ_dict entry; the result is one-hot over 9 classes. train.py/test.py build
TestData(data_root, test_dir='Affordance_Evaluation_Dataset'): ``JPEGImages/<n>.jpg``,
``depth/depth_gray/<n>_graydepth.png``, ``SegmentationClassNpy/<n>.npy`` (class indices, one-hot
over 9), ``obj_name = n.rsplit('_', 1)[0]``.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from egomine.export import export_gat, make_split
from egomine.shards.sample import Sample
from tests.shards.helpers import make_sample

CONTRACT = {
    "loader": "Reagan1311/Aff-Grasp affordance-learning/data/ego_video_data.py",
    "AFF_LIST": ["grasp", "cut", "scoop", "pound", "support", "screw", "contain", "stick"],
    "AFF2OBJ_dict": {"cut": ["knife", "scissors"], "scoop": ["spoon", "ladle"], "stick": ["fork"],
                     "pound": ["hammer"], "support": ["spatula", "shovel", "trowel"],
                     "screw": ["screwdriver"], "contain": ["pan", "cup"]},
    "train_dir": "ego_train", "img": "-img.jpg", "label": "-label.png", "depth": "-img_graydepth.png",
    "label_values": {0, 128, 255},
    "test_dir": "Affordance_Evaluation_Dataset",
    "test": {"images": "JPEGImages", "depth": "depth/depth_gray", "labels": "SegmentationClassNpy",
             "depth_suffix": "_graydepth.png"},
}
N_CLASS = len(CONTRACT["AFF_LIST"]) + 1
PROV = {"manifest": "test"}


def _noun(file_name: str) -> str:
    noun = file_name.split("_")[0]
    return noun.split("-")[0] if "-" in noun else noun


def load_train(data_root: str) -> list[dict]:
    """What TrainData yields for data_root (given as the user types it, trailing slash or not)."""
    c = CONTRACT
    train = os.path.join(data_root, c["train_dir"])
    listed = [f for f in sorted(os.listdir(train)) if f.endswith(c["img"])]
    kept = [f for f in listed
            if os.path.exists(os.path.join(os.path.dirname(data_root), "depth", f.replace(c["img"], c["depth"])))
            and os.path.exists(os.path.join(data_root, f.replace(c["img"], c["label"])))]
    items = []
    for f in kept:
        noun = _noun(f)
        img = cv2.imread(os.path.join(train, f), cv2.IMREAD_COLOR)
        depth = cv2.imread(os.path.join(os.path.dirname(train), "depth", f.replace(c["img"], c["depth"])),
                           cv2.IMREAD_UNCHANGED)
        raw = cv2.imread(os.path.join(train, f.replace(c["img"], c["label"])), cv2.IMREAD_UNCHANGED)
        assert img is not None and depth is not None and raw is not None, f
        ann = raw.copy()
        ann[raw == 128] = c["AFF_LIST"].index("grasp") + 1
        functional = [k for k, v in c["AFF2OBJ_dict"].items() if noun in v]
        for k in functional:
            ann[raw == 255] = c["AFF_LIST"].index(k) + 1
        items.append({"file": f, "noun": noun, "img": img, "depth": depth, "raw": raw, "ann": ann,
                      "functional": functional, "listed": len(listed)})
    return items


def load_test(data_root: str) -> list[dict]:
    c = CONTRACT["test"]
    root = os.path.join(data_root, CONTRACT["test_dir"])
    items = []
    for name in sorted(os.listdir(os.path.join(root, c["images"]))):
        img = cv2.imread(os.path.join(root, c["images"], name), cv2.IMREAD_COLOR)
        ann_file = os.path.join(root, c["labels"], name.replace("jpg", "npy"))
        assert os.path.exists(ann_file), ann_file  # else TestData yields zeros for it
        depth = cv2.imread(os.path.join(root, c["depth"], name.replace(".jpg", c["depth_suffix"])), cv2.IMREAD_UNCHANGED)
        assert img is not None and depth is not None, name
        items.append({"name": name, "img": img, "depth": depth, "ann": np.load(ann_file),
                      "obj_name": name.rsplit("_", 1)[0]})
    return items


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


@pytest.mark.parametrize("by", ["video", "object"])
def test_gat_loader_loads_every_exported_item_unchanged(tmp_path: Path, demo, by: str) -> None:
    _, samples = demo
    split = make_split(({**s.meta, "sample_id": s.sample_id} for s in samples), by, 0.3)
    out = tmp_path / "gat"
    summary = export_gat(samples, out, provenance=PROV, split=split)
    doc = json.loads((out / "export.json").read_text())
    by_id = {s.sample_id: s for s in samples}
    assert doc["split"]["by"] == by and summary.counts["train"] and summary.counts["eval"]
    train_ids = {sid for sid, it in doc["items"].items() if it["split"] == "train"}
    test_ids = {sid for sid, it in doc["items"].items() if it["split"] == "test"}
    assert train_ids | test_ids == set(by_id) and not train_ids & test_ids
    group = "video_id" if by == "video" else "noun"
    assert not {by_id[s].meta[group] for s in train_ids} & {by_id[s].meta[group] for s in test_ids}

    for root in (str(out / "ag_dataset"), str(out / "ag_dataset") + "/"):  # the loader's two path bases
        items = load_train(root)
        assert len(items) == items[0]["listed"] == len(train_ids)
    test_images = set()
    for it in items:
        sid = it["file"][len(it["noun"]) + 1: -len(CONTRACT["img"])]
        s = by_id[sid]
        assert it["noun"] == s.meta["noun"] and it["functional"] == [s.affordances[1]]
        assert it["raw"].dtype == np.uint8 and set(np.unique(it["raw"])) <= CONTRACT["label_values"]
        assert int(it["ann"].max()) < N_CLASS  # one_hot(num_classes=9) accepts it
        label = s.label()
        for k, name in enumerate(s.affordances, start=1):
            assert np.array_equal(it["ann"] == CONTRACT["AFF_LIST"].index(name) + 1, label == k)
        assert it["img"].shape[:2] == label.shape and it["depth"].shape == label.shape
        assert it["depth"].dtype == np.uint8
        assert (out / "ag_dataset" / "ego_train" / it["file"]).read_bytes() == s.image_jpeg
    for it in load_test(str(out / "ag_dataset")):
        sid = next(x for x in test_ids if it["name"] == f"{by_id[x].meta['noun']}_{x.replace('_', '-')}.jpg")
        s = by_id[sid]
        ann = it["ann"]
        assert ann.ndim == 2 and np.issubdtype(ann.dtype, np.integer) and ann.shape == s.label().shape
        assert 0 <= ann.min() and ann.max() < N_CLASS and it["obj_name"] == s.meta["noun"]
        for k, name in enumerate(s.affordances, start=1):
            assert np.array_equal(ann == CONTRACT["AFF_LIST"].index(name) + 1, s.label() == k)
        assert it["depth"].shape == ann.shape
        test_images.add(_sha((out / "ag_dataset" / "Affordance_Evaluation_Dataset" / "JPEGImages" / it["name"]).read_bytes()))
    assert len(test_images) == len(test_ids)
    train_images = {_sha(p.read_bytes()) for p in (out / "ag_dataset" / "ego_train").glob("*-img.jpg")}
    assert not train_images & test_images  # no image in two splits


def test_gat_gray_depth_is_near_bright(tmp_path: Path, demo) -> None:
    _, samples = demo
    s = samples[0]
    export_gat([s], tmp_path / "g", provenance=PROV, split=make_split([{**s.meta, "sample_id": s.sample_id}], "video", 0.0))
    name = f"{s.meta['noun']}-{s.sample_id}-img_graydepth.png"
    gray = cv2.imread(str(tmp_path / "g" / "ag_dataset" / "depth" / name), cv2.IMREAD_UNCHANGED)
    assert (tmp_path / "g" / "depth" / name).read_bytes() == (tmp_path / "g" / "ag_dataset" / "depth" / name).read_bytes()
    assert np.abs(gray.astype(int) - (255 - s.depth() / 257.0)).max() <= 0.5
    assert s.meta["depth_source"] == "classical"  # the demo has no depth model: the placeholder ramp
    assert gray[-1].mean() > gray[0].mean()  # ramp: bottom rows nearer, so brighter


def test_train_samples_gat_would_mislabel_are_left_out_and_listed(tmp_path: Path) -> None:
    shovel = make_sample(1, noun="shovel")
    shovel.meta["affordances"] = ["grasp", "scoop"]  # egomine: a shovel scoops; GAT: shovels support
    drill = make_sample(2, noun="drill")
    drill.meta["affordances"] = ["grasp", "screw"]
    knife = make_sample(3, noun="knife")
    samples: list[Sample] = [shovel, drill, knife]
    split = make_split(({**s.meta, "sample_id": s.sample_id} for s in samples), "video", 0.0)
    summary = export_gat(samples, tmp_path / "g", provenance=PROV, split=split)
    doc = json.loads((tmp_path / "g" / "export.json").read_text())
    assert summary.counts["train"] == 1 and summary.counts["train_noun_skipped"] == 2
    assert set(doc["skipped"]) == {shovel.sample_id, drill.sample_id} and "support" in doc["skipped"][shovel.sample_id]
    assert [it["noun"] for it in load_train(str(tmp_path / "g" / "ag_dataset"))] == ["knife"]
