"""The OOAL and LOCATE exports against the layout contracts of their published loaders.

OOAL (Reagan1311/OOAL ``data/agd20k_ego.py``): TrainData(data_root, divide) lists
``data_root/one-shot-<divide.lower()>/*.jpg`` with ``file.replace('jpg', 'npy')`` beside it, an
A x H x W array (A = len(SEEN_AFF)) that train.py feeds to BCE as ``ann / 255``; it asserts 50
images for 'Seen' (hence ``python -O``). TestData lists
``data_root/<divide>/testset/egocentric/<aff>/<obj>/<img>`` whose
``testset/GT/<aff>/<obj>/<img[:-3]>png`` exists and labels it ``SEEN_AFF.index(aff)``; the GT is
read with ``cv2.IMREAD_GRAYSCALE`` and divided by 255.

LOCATE (Reagan1311/LOCATE ``data/datatrain.py``, ``data/datatest.py``, ``train.py``): TrainData
lists ``<divide>/trainset/exocentric/<aff>/<obj>/<img>``, labels it ``aff_list.index(aff)`` and
draws an egocentric image from ``trainset/egocentric/<aff>/<obj>/`` (which must hold one);
TestData lists ``testset/egocentric`` like OOAL's and then calls ``os.listdir`` on
``testset/egocentric/<aff>`` for EVERY affordance of its list.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from egomine.export import export_locate, export_ooal, make_split
from egomine.vocab import AFFORDANCES

# SEEN_AFF (OOAL data/agd20k_ego.py) == self.aff_list, divide "Seen" (LOCATE data/datatrain.py, datatest.py).
AGD20K_SEEN = ["beat", "boxing", "brush_with", "carry", "catch", "cut", "cut_with", "drag", "drink_with",
               "eat", "hit", "hold", "jump", "kick", "lie_on", "lift", "look_out", "open", "pack", "peel",
               "pick_up", "pour", "push", "ride", "sip", "sit_on", "stick", "stir", "swing", "take_photo",
               "talk_on", "text_on", "throw", "type_on", "wash", "write"]
CONTRACT = {"divide": "Seen", "one_shot": "one-shot-seen", "npy_dtype": np.uint8, "npy_values": {0, 255},
            "test": "testset", "ego": "egocentric", "exo": "exocentric", "gt": "GT"}
PROV = {"manifest": "test"}


def _split(samples, by="video", fraction=0.3):
    return make_split(({**s.meta, "sample_id": s.sample_id} for s in samples), by, fraction)


def load_agd_test(data_root: Path, aff_list: list[str], every_folder: bool) -> list[dict]:
    """TestData of OOAL (every_folder=False) or LOCATE (True, which lists each aff_list folder)."""
    root = data_root / CONTRACT["divide"] / CONTRACT["test"]
    ego, gt = str(root / CONTRACT["ego"]), str(root / CONTRACT["gt"])
    items = []
    for aff in os.listdir(ego):
        for obj in os.listdir(os.path.join(ego, aff)):
            for img in os.listdir(os.path.join(ego, aff, obj)):
                mask = os.path.join(gt, aff, obj, img[:-3] + "png")
                if os.path.exists(mask):
                    g = cv2.imread(mask, cv2.IMREAD_GRAYSCALE)
                    items.append({"aff": aff, "obj": obj, "img": img, "label": aff_list.index(aff), "gt": g,
                                  "image": cv2.imread(os.path.join(ego, aff, obj, img))})
    if every_folder:
        for aff in aff_list:
            os.listdir(os.path.join(ego, aff))  # FileNotFoundError if a folder is missing
    return items


def _images(folder: Path) -> set[str]:
    return {hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.rglob("*.jpg")}


@pytest.mark.parametrize("vocab", ["egomine", "agd20k"])
def test_ooal_loader_loads_every_item_after_the_list_edit(tmp_path: Path, demo, vocab: str) -> None:
    _, samples = demo
    out = tmp_path / "ooal"
    export_ooal(samples, out, provenance=PROV, split=_split(samples), vocab=vocab)
    doc = json.loads((out / "export.json").read_text())
    aff_list = json.loads((out / "affordances.json").read_text())  # what SEEN_AFF becomes
    assert aff_list == (list(AFFORDANCES) if vocab == "egomine" else AGD20K_SEEN)
    assert doc["trainer_edit"].startswith("replace SEEN_AFF") == (vocab == "egomine")
    by_id = {s.sample_id: s for s in samples}
    train = set(doc["split"]["train_ids"])
    one_shot = out / CONTRACT["one_shot"]
    files = [f for f in os.listdir(one_shot) if f.endswith(".jpg")]
    assert len(files) == len({by_id[s].meta["noun"] for s in train}) == len(doc["objects"])
    for f in files:
        ann = np.load(one_shot / f.replace("jpg", "npy"))
        img = cv2.imread(str(one_shot / f))
        assert ann.dtype == CONTRACT["npy_dtype"] and ann.ndim == 3 and ann.shape[0] == len(aff_list)
        assert ann.shape[1:] == img.shape[:2] and set(np.unique(ann)) <= CONTRACT["npy_values"]
        s = by_id[doc["objects"][f[:-4]]]
        assert s.sample_id in train and ann.any()
        if vocab == "agd20k":  # grasp -> hold; the functional part only where AGD20K has its name
            assert np.array_equal(ann[aff_list.index("hold")] == 255, s.label() == 1)
    tests = load_agd_test(out, aff_list, every_folder=False)
    test_ids = set(doc["split"]["test_ids"])
    assert {it["img"][:-4] for it in tests} == {s for s in test_ids if s in doc["items"]}
    assert all(it["gt"].dtype == np.uint8 and it["gt"].max() == 255 for it in tests)
    assert not _images(one_shot) & _images(out / "Seen" / "testset")  # one-shot images are not test images
    if vocab == "agd20k":
        assert set(doc["unmapped_affordances"]) <= {"scoop", "support", "screw", "contain"}
        assert doc["unmapped_affordances"]  # the demo's spoon, spatula and cup


@pytest.mark.parametrize("vocab", ["egomine", "agd20k"])
def test_locate_loader_loads_every_item_after_the_list_edit(tmp_path: Path, demo, vocab: str) -> None:
    _, samples = demo
    out = tmp_path / "locate"
    summary = export_locate(samples, out, provenance=PROV, split=_split(samples, "object"), vocab=vocab)
    doc = json.loads((out / "export.json").read_text())
    aff_list = json.loads((out / "affordances.json").read_text())
    assert aff_list == (list(AFFORDANCES) if vocab == "egomine" else AGD20K_SEEN)
    assert ("datatrain.py" in doc["trainer_edit"]) == (vocab == "egomine")
    train_root = out / "Seen" / "trainset"
    exo = str(train_root / CONTRACT["exo"])
    n = 0
    for aff in os.listdir(exo):
        for obj in os.listdir(os.path.join(exo, aff)):
            for _ in os.listdir(os.path.join(exo, aff, obj)):
                assert 0 <= aff_list.index(aff)
                assert os.listdir(train_root / CONTRACT["ego"] / aff / obj)  # an egocentric image to draw
                n += 1
    assert n and summary.counts["train"] and summary.counts["test"]
    tests = load_agd_test(out, aff_list, every_folder=True)
    assert tests and all(it["image"] is not None and it["gt"].shape == it["image"].shape[:2] for it in tests)
    by_id = {s.sample_id: s for s in samples}
    train_nouns = {by_id[s].meta["noun"] for s in doc["split"]["train_ids"]}
    assert not train_nouns & {it["obj"] for it in tests}  # object-disjoint
    assert not _images(train_root) & _images(out / "Seen" / "testset")
