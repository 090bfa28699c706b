"""A map-style torch Dataset over a shard index.

Items are dicts: ``image`` float32 3xHxW RGB in [0, 1], ``label`` int64 HxW (0 background,
i+1 = ``meta["affordances"][i]``), ``depth`` float32 1xHxW in [0, 1] (16-bit value / 65535;
present only when the sample has depth) and ``meta``: a fixed schema of the sample's metadata
(:func:`collate_safe_meta`: no None, no variable-length lists but ``affordances``, which has one
length per egomine run) so torch's default collate batches it. ``dataset.metadata(i)`` is the
sample's full metadata (points, boxes, scores, stage keys).
With ``resize=N`` (and no augmentation) every item is resized to NxN, so batches stack.

Shards are opened lazily in whichever process reads them, so the dataset pickles to DataLoader
workers without file handles. With ``augment=True`` each item is resized to 476x476, randomly
cropped to 448x448 and flipped horizontally and vertically (each with probability 1/2), the same
way for image, label (nearest) and depth, as in the seed's GAT training (appendix C.2). The random
draw depends only on (seed, epoch, index): call ``set_epoch`` before each epoch (workers that are
not persistent see the new epoch).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from egomine.quality import DEFAULT_MIN_QUALITY
from egomine.shards.index import SampleEntry, ShardIndex

RESIZE = 476
CROP = 448
# The metadata an item carries: one fixed schema, so torch's default collate batches any samples.
STRING_META = ("sample_id", "noun", "video_id", "depth_source")
NESTED_META = {"narrations": ("take", "use"), "frames": ("contact", "precontact")}


def collate_safe_meta(meta: dict[str, Any]) -> dict[str, Any]:
    """Fixed-schema metadata for an item: strings ("" when absent or None), ``affordances`` (list of
    str), ``quality`` (float, 0.0 when absent), ``narrations`` {take, use} (str) and ``frames``
    {contact, precontact} (int, -1 when absent)."""
    out: dict[str, Any] = {k: "" if meta.get(k) is None else str(meta[k]) for k in STRING_META}
    out["affordances"] = [str(a) for a in meta.get("affordances", [])]
    q = meta.get("quality")
    out["quality"] = float(q) if isinstance(q, int | float) else 0.0
    narr, frames = meta.get("narrations") or {}, meta.get("frames") or {}
    out["narrations"] = {k: "" if narr.get(k) is None else str(narr[k]) for k in NESTED_META["narrations"]}
    out["frames"] = {k: int(frames[k]) if isinstance(frames.get(k), int) else -1 for k in NESTED_META["frames"]}
    return out


def select(
    index: ShardIndex,
    *,
    nouns: set[str] | None = None,
    affordances: set[str] | None = None,
    min_quality: float | None = None,
    exclude: set[str] | None = None,
    include: set[str] | None = None,
) -> list[SampleEntry]:
    """Index entries passing every filter given (affordances: the sample has at least one of them)."""
    nouns, affordances, exclude, include = (set(v) if v is not None else None
                                            for v in (nouns, affordances, exclude, include))
    out = []
    for e in index:
        if include is not None and e.sample_id not in include:
            continue
        if exclude and e.sample_id in exclude:
            continue
        if nouns is not None and e.noun not in nouns:
            continue
        if affordances is not None and not affordances.intersection(e.affordances):
            continue
        if min_quality is not None and e.quality < min_quality:
            continue
        out.append(e)
    return out


def augment_arrays(
    image: np.ndarray, label: np.ndarray, depth: np.ndarray | None, rng: np.random.Generator,
    resize: int = RESIZE, crop: int = CROP,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Resize, random-crop and flip image (HxWxC), label (HxW, nearest) and depth (HxW) alike."""
    size = (resize, resize)
    image = cv2.resize(image, size, interpolation=cv2.INTER_LINEAR)
    label = cv2.resize(label, size, interpolation=cv2.INTER_NEAREST)
    if depth is not None:
        depth = cv2.resize(depth, size, interpolation=cv2.INTER_LINEAR)
    y0, x0 = (int(v) for v in rng.integers(0, resize - crop + 1, size=2))
    hflip, vflip = (bool(v) for v in rng.integers(0, 2, size=2))
    arrays = [a[y0:y0 + crop, x0:x0 + crop] if a is not None else None for a in (image, label, depth)]
    if hflip:
        arrays = [a[:, ::-1] if a is not None else None for a in arrays]
    if vflip:
        arrays = [a[::-1] if a is not None else None for a in arrays]
    image, label, depth = (np.ascontiguousarray(a) if a is not None else None for a in arrays)
    return image, label, depth


class ShardDataset(Dataset):
    """Samples of a shard index, filtered; ``size`` repeats (or truncates) them to a fixed length.

    ``min_quality`` drops samples whose quality is below it (default
    :data:`egomine.quality.DEFAULT_MIN_QUALITY`; None keeps all). ``resize`` (not with ``augment``)
    resizes every item to ``resize`` x ``resize``.
    """

    def __init__(
        self,
        index: Path | str | ShardIndex,
        *,
        nouns: set[str] | None = None,
        affordances: set[str] | None = None,
        min_quality: float | None = DEFAULT_MIN_QUALITY,
        exclude: set[str] | None = None,
        include: set[str] | None = None,
        augment: bool = False,
        seed: int = 0,
        size: int | None = None,
        resize: int | None = None,
    ):
        self.index = index if isinstance(index, ShardIndex) else ShardIndex.load(Path(index))
        self.entries = select(self.index, nouns=nouns, affordances=affordances, min_quality=min_quality,
                              exclude=exclude, include=include)
        if size is not None and size > 0 and not self.entries:
            raise ValueError("no sample passes the filters, cannot fill a dataset of size > 0")
        self.size = len(self.entries) if size is None else size
        if augment and resize is not None:
            raise ValueError("resize is for items without augmentation (augment resizes and crops itself)")
        self.augment = augment
        self.resize = resize
        self.seed = seed
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __len__(self) -> int:
        return self.size

    @property
    def sample_ids(self) -> list[str]:
        return [e.sample_id for e in self.entries]

    def metadata(self, i: int) -> dict[str, Any]:
        """The full metadata of item ``i`` (points, boxes, scores, stage keys included)."""
        return self.index.open_sample(self.entries[i % len(self.entries)].sample_id).meta

    def __getitem__(self, i: int) -> dict[str, Any]:
        if not 0 <= i < self.size:
            raise IndexError(f"index {i} out of range for a dataset of {self.size}")
        sample = self.index.open_sample(self.entries[i % len(self.entries)].sample_id)
        image = cv2.cvtColor(sample.image(), cv2.COLOR_BGR2RGB)
        label = sample.label()
        depth = sample.depth()
        if depth is not None:
            depth = depth.astype(np.float32) / 65535.0
        if self.augment:
            rng = np.random.default_rng([self.seed, self.epoch, i])
            image, label, depth = augment_arrays(image, label, depth, rng)
        elif self.resize is not None:
            size = (self.resize, self.resize)
            image = cv2.resize(image, size, interpolation=cv2.INTER_LINEAR)
            label = cv2.resize(label, size, interpolation=cv2.INTER_NEAREST)
            if depth is not None:
                depth = cv2.resize(depth, size, interpolation=cv2.INTER_LINEAR)
        item: dict[str, Any] = {
            # numpy, not torch ops: no intra-op thread pool contention inside DataLoader workers
            "image": torch.from_numpy(np.ascontiguousarray(image.transpose(2, 0, 1), np.float32) / np.float32(255)),
            "label": torch.from_numpy(label.astype(np.int64)),
            "meta": collate_safe_meta(sample.meta),
        }
        if depth is not None:
            item["depth"] = torch.from_numpy(depth[None].astype(np.float32))
        return item


def collate(batch: list[dict[str, Any]]) -> dict[str, Any]:
    """Stack same-size items (e.g. augmented ones); ``meta`` stays a list; depth only if all have it."""
    out: dict[str, Any] = {
        "image": torch.stack([b["image"] for b in batch]),
        "label": torch.stack([b["label"] for b in batch]),
        "meta": [b["meta"] for b in batch],
    }
    if all("depth" in b for b in batch):
        out["depth"] = torch.stack([b["depth"] for b in batch])
    return out
