"""Data for the GAT trainer: the exported GAT evaluation split and batch collation.

Dataset items are dicts: ``image`` float32 (3,H,W) RGB in [0,1], ``label`` int64 (H,W) with
0 background, i+1 = ``affordances[i]`` and 255 ignored, optionally ``depth`` float32 (1,H,W)
in [0,1]. ``egomine.shards.ShardDataset`` items (labels over each sample's own
``meta["affordances"]``) are remapped onto the model's list by :func:`collate`.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from egomine.errors import InputError
from egomine.train.gat import IGNORE_INDEX
from egomine.vocab import AFFORDANCES

# Class order of the GAT evaluation layout (index 0 = background), as the exporter writes it.
AED_CLASSES = ("background", *AFFORDANCES)


def _lookup(source: Sequence[str], target: Sequence[str]) -> np.ndarray:
    """Label value lookup: 0 -> 0, i+1 (``source[i]``) -> j+1 (``target[j]``), else 255 (ignored).

    Affordances the model lacks are ignored rather than called background, so a model is not
    penalised for classes it was never given.
    """
    lut = np.full(256, IGNORE_INDEX, dtype=np.int64)
    lut[0] = 0
    for k, name in enumerate(source, start=1):
        if name in target:
            lut[k] = list(target).index(name) + 1
    return lut


# Where the evaluation folder may sit below the folder given: a GAT export, its data root, or a legacy eval/.
_EVAL_PLACES = ("ag_dataset/Affordance_Evaluation_Dataset", "Affordance_Evaluation_Dataset", "eval")


class GatEvalSplit(Dataset):
    """The GAT evaluation layout ``<folder>/{JPEGImages,SegmentationClassNpy,depth/depth_gray}``.

    ``folder`` is that folder, a GAT export (``ag_dataset/Affordance_Evaluation_Dataset`` inside)
    or its data root. Samples are the ``.npy`` label files in sorted order; their 9-class indices
    (:data:`AED_CLASSES`) are mapped onto ``affordances`` (default: the 8 AED affordances in
    order); classes outside it become 255. ``size`` resizes image and depth (bilinear) and the
    label (nearest, as torch's ``F.interpolate``) to size x size, as GAT's test.py does with 448.
    Depth is read as egomine's convention (1 = farthest):
    a gray depth from an egomine GAT export (255 nearest, its export.json says so) is inverted.
    """

    def __init__(self, folder: str | Path, affordances: Sequence[str] | None = None, size: int | None = None):
        self.size = size
        root = Path(folder)
        given = root
        if not (root / "JPEGImages").is_dir():
            root = next((root / p for p in _EVAL_PLACES if (root / p / "JPEGImages").is_dir()), root)
        self.near_bright = _near_bright(given, root)
        for sub in ("JPEGImages", "SegmentationClassNpy"):
            if not (root / sub).is_dir():
                raise InputError(root / sub, "missing folder of the GAT evaluation layout")
        self.root = root
        self.affordances = list(affordances) if affordances is not None else list(AED_CLASSES[1:])
        unknown = [a for a in self.affordances if a not in AED_CLASSES[1:]]
        if unknown:
            raise InputError(
                root, f"affordances {unknown} are not among the layout's classes {AED_CLASSES[1:]}"
            )
        self.ids = sorted(p.stem for p in (root / "SegmentationClassNpy").glob("*.npy"))
        if not self.ids:
            raise InputError(root / "SegmentationClassNpy", "no .npy label files")
        self._lut = _lookup(AED_CLASSES[1:], self.affordances)

    def __len__(self) -> int:
        return len(self.ids)

    def __getitem__(self, index: int) -> dict:
        sid = self.ids[index]
        img_path = self.root / "JPEGImages" / f"{sid}.jpg"
        bgr = cv2.imread(str(img_path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise InputError(img_path, "missing or unreadable image")
        label = self._read_label(self.root / "SegmentationClassNpy" / f"{sid}.npy", bgr.shape[:2])
        shape = bgr.shape[:2]
        if self.size is not None:
            bgr = cv2.resize(bgr, (self.size, self.size), interpolation=cv2.INTER_LINEAR)
            lab = torch.from_numpy(label)[None, None].float()
            label = torch.nn.functional.interpolate(lab, size=(self.size, self.size), mode="nearest")[0, 0]
            label = label.numpy().astype(np.int64)
        item = {
            "id": sid,
            "image": torch.from_numpy(
                np.ascontiguousarray(bgr[:, :, ::-1].transpose(2, 0, 1)) / np.float32(255)
            ),
            "label": torch.from_numpy(self._lut[label]),
        }
        depth_path = self.root / "depth" / "depth_gray" / f"{sid}_graydepth.png"
        if depth_path.exists():
            depth = _read_depth(depth_path, shape)
            if self.size is not None:
                depth = cv2.resize(depth, (self.size, self.size), interpolation=cv2.INTER_LINEAR)
            item["depth"] = torch.from_numpy(1.0 - depth if self.near_bright else depth)[None]
        return item

    def _read_label(self, path: Path, shape: tuple[int, int]) -> np.ndarray:
        try:
            label = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as e:
            raise InputError(path, f"unreadable label array: {e}") from None
        if label.ndim != 2 or not np.issubdtype(label.dtype, np.integer):
            raise InputError(path, f"label must be a 2-D integer array, got {label.dtype} {label.shape}")
        if label.shape != shape:
            raise InputError(path, f"label shape {label.shape} differs from its image {shape}")
        bad = (label != IGNORE_INDEX) & ((label < 0) | (label >= len(AED_CLASSES)))
        if bad.any():
            raise InputError(
                path, f"class indices outside 0..{len(AED_CLASSES) - 1}: {np.unique(label[bad])[:5]}"
            )
        return label.astype(np.int64)


def _near_bright(*folders: Path) -> bool:
    """Whether an egomine GAT export around these folders wrote gray depth with 255 nearest."""
    for f in folders:
        for d in (f, *f.parents[:3]):
            doc = d / "export.json"
            if doc.is_file():
                try:
                    params = json.loads(doc.read_text(encoding="utf-8")).get("params", {})
                except (OSError, ValueError):
                    return False
                return str(params.get("depth_gray", "")).startswith("255 nearest")
    return False


def _read_depth(path: Path, shape: tuple[int, int]) -> np.ndarray:
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise InputError(path, "unreadable depth image")
    if raw.ndim == 3:
        raw = cv2.cvtColor(raw[:, :, :3], cv2.COLOR_BGR2GRAY)
    if raw.shape != shape:
        raise InputError(path, f"depth shape {raw.shape} differs from its image {shape}")
    scale = np.iinfo(raw.dtype).max if np.issubdtype(raw.dtype, np.integer) else 1.0
    return (raw.astype(np.float32) / np.float32(scale)).clip(0, 1)


def collate(items: list[dict], affordances: Sequence[str] | None = None) -> dict:
    """Stack items of one size into a batch; ``depth`` only when every item has it.

    Items whose ``meta`` names their own ``affordances`` (shard samples: i+1 = meta's i-th) get
    their labels remapped onto ``affordances``, the model's list; ``meta`` itself is dropped.
    """
    shapes = {tuple(it["image"].shape) for it in items}
    if len(shapes) != 1:
        raise ValueError(
            f"a batch needs items of one size, got {sorted(shapes)}; resize or crop the data set"
        )
    labels = []
    for it in items:
        label = it["label"].long()
        if tuple(label.shape) != tuple(it["image"].shape[1:]):
            raise ValueError(f"label {tuple(label.shape)} does not match image {tuple(it['image'].shape)}")
        own = (it.get("meta") or {}).get("affordances")
        if own is not None and affordances is not None and list(own) != list(affordances):
            lut = torch.from_numpy(_lookup(own, affordances))
            label = torch.where(label == IGNORE_INDEX, label, lut[label.clamp(0, 255)])
        if affordances is not None:
            bad = (label != IGNORE_INDEX) & ((label < 0) | (label > len(affordances)))
            if bad.any():
                raise ValueError(
                    f"label values {label[bad].unique()[:5].tolist()} outside 0..{len(affordances)}"
                )
        labels.append(label)
    batch = {"image": torch.stack([it["image"].float() for it in items]), "label": torch.stack(labels)}
    if all("depth" in it for it in items):
        batch["depth"] = torch.stack([it["depth"].float() for it in items])
    return batch
