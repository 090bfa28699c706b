"""Train/test splits without leakage: whole videos or whole object classes go to one side.

``by="video"`` keeps every sample of a video on one side (no frame of a test video, and so no view
of the same object in the same scene, is trained on); ``by="object"`` keeps every sample of a noun
on one side (test objects are unseen in training, AGD20K's "Unseen" protocol). Groups are ordered
by the hash of ``seed:group`` and taken into the test side until it holds ``test_fraction`` of the
samples; with two or more groups and a fraction in (0, 1) both sides get at least one group. The
split depends only on the samples' ids, groups and the parameters, never on their order.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from egomine.errors import EgomineError
from egomine.fileio import sha256_hex

SPLIT_BY = ("video", "object")
DEFAULT_SPLIT_BY = "video"
DEFAULT_TEST_FRACTION = 0.2


@dataclass(frozen=True)
class Split:
    by: str
    test_fraction: float
    seed: int
    test_ids: frozenset[str]
    train_ids: frozenset[str]
    test_groups: tuple[str, ...]
    train_groups: tuple[str, ...]

    def is_test(self, sample_id: str) -> bool:
        if sample_id in self.test_ids:
            return True
        if sample_id in self.train_ids:
            return False
        raise EgomineError(f"sample {sample_id!r} is not part of the split")

    def to_json(self) -> dict[str, Any]:
        return {"by": self.by, "test_fraction": self.test_fraction, "seed": self.seed,
                "test_groups": list(self.test_groups), "train_groups": list(self.train_groups),
                "test_ids": sorted(self.test_ids), "train_ids": sorted(self.train_ids)}


def group_of(meta: Mapping[str, Any], by: str) -> str:
    """The group a sample's metadata puts it in (its video id or its noun)."""
    key = {"video": "video_id", "object": "noun"}.get(by)
    if key is None:
        raise EgomineError(f"split by {by!r}: choose one of {', '.join(SPLIT_BY)}")
    value = meta.get(key)
    if not isinstance(value, str) or not value:
        raise EgomineError(f"sample {meta.get('sample_id')!r}: no {key} in its metadata, cannot split by {by}")
    return value


def make_split(metas: Iterable[Mapping[str, Any]], by: str = DEFAULT_SPLIT_BY,
               test_fraction: float = DEFAULT_TEST_FRACTION, seed: int = 0) -> Split:
    """Split samples (their metadata dicts, each with ``sample_id``) by video or by object."""
    if not 0.0 <= test_fraction <= 1.0:
        raise EgomineError(f"test fraction must be in [0, 1], got {test_fraction}")
    groups: dict[str, list[str]] = {}
    seen: set[str] = set()
    for meta in metas:
        sid = str(meta["sample_id"])
        if sid in seen:
            raise EgomineError(f"sample {sid!r} given twice")
        seen.add(sid)
        groups.setdefault(group_of(meta, by), []).append(sid)
    order = sorted(groups, key=lambda g: (sha256_hex(f"{seed}:{g}".encode()), g))
    target = test_fraction * len(seen)
    test: list[str] = []
    count = 0
    for g in order:
        if count < target:
            test.append(g)
            count += len(groups[g])
    if test_fraction < 1.0 and len(test) == len(order) and len(order) > 1:
        test.pop()  # keep something to train on
    train = [g for g in order if g not in test]
    return Split(by, test_fraction, seed,
                 frozenset(s for g in test for s in groups[g]), frozenset(s for g in train for s in groups[g]),
                 tuple(sorted(test)), tuple(sorted(train)))


def split_from_json(doc: Mapping[str, Any], where: str) -> Split:
    """The split recorded in an export.json (``where`` names the file in errors)."""
    try:
        return Split(str(doc["by"]), float(doc["test_fraction"]), int(doc["seed"]),
                     frozenset(doc["test_ids"]), frozenset(doc["train_ids"]),
                     tuple(doc["test_groups"]), tuple(doc["train_groups"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise EgomineError(f"{where}: no readable split ({exc})") from exc
