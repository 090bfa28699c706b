"""What every trainer export shares: a staged output folder, export.json, the split, name checks.

An export is built in a hidden temporary folder beside ``out_dir`` and renamed into place, so a
crashed export leaves nothing that looks finished. ``export.json`` records the format, the sample
ids, the source shard hashes, the caller's provenance, the parameters and the sha256 of every file;
two exports are "the same" when their export.json bytes are equal.
"""

from __future__ import annotations

import io
import json
import re
import shutil
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from egomine.errors import EgomineError
from egomine.export.split import Split, make_split
from egomine.fileio import canonical_json, sha256_hex
from egomine.shards.sample import Sample

EXPORT_FILE = "export.json"
_SAFE_ID = re.compile(r"^[A-Za-z0-9_.:+-]{1,200}$")


@dataclass(frozen=True)
class ExportSummary:
    format: str
    out_dir: Path
    sample_ids: list[str]
    counts: dict[str, int]
    unchanged: bool = False  # True when out_dir already held this very export


def safe_name(name: str) -> str:
    """A folder/file name for a noun: EPIC's ``board:chopping`` becomes ``board_chopping``."""
    out = re.sub(r"[^A-Za-z0-9_.-]+", "_", name.strip()).strip("._")
    if not out:
        raise EgomineError(f"name {name!r} gives an empty file name")
    return out


def check_sample_id(sample_id: str) -> str:
    if not _SAFE_ID.match(sample_id) or ".." in sample_id:
        raise EgomineError(f"sample id {sample_id!r} cannot be a file name: use letters, digits and _ . : + - only")
    return sample_id


def npy_bytes(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, array, allow_pickle=False)
    return buf.getvalue()


@dataclass
class StagedExport:
    """Collects the files of one export in a temporary folder, then commits it to ``out_dir``."""

    out_dir: Path
    format: str
    overwrite: bool = False
    files: dict[str, str] = field(default_factory=dict)
    folders: set[str] = field(default_factory=set)
    items: dict[str, dict[str, Any]] = field(default_factory=dict)
    sample_ids: set[str] = field(default_factory=set)
    shards: set[str] = field(default_factory=set)

    def __post_init__(self) -> None:
        self.out_dir = Path(self.out_dir)
        if self.out_dir.exists() and not self.out_dir.is_dir():
            raise EgomineError(f"{self.out_dir}: export target exists and is not a folder")
        if _non_empty(self.out_dir) and not (self.out_dir / EXPORT_FILE).is_file():
            # Never delete a folder we did not write, even with overwrite=True.
            raise EgomineError(f"{self.out_dir}: folder is not empty and holds no {EXPORT_FILE}; "
                               "refusing to export into it")
        self.out_dir.parent.mkdir(parents=True, exist_ok=True)
        self.stage = Path(tempfile.mkdtemp(prefix=f".{self.out_dir.name}.tmp-", dir=self.out_dir.parent))

    def __enter__(self) -> StagedExport:
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        if exc_type is not None:
            self.abort()  # a failed export leaves no half-built folder behind

    def add(self, sample: Sample) -> Sample:
        """Record a sample as part of the export (checks its id; refuses duplicates)."""
        check_sample_id(sample.sample_id)
        if sample.sample_id in self.sample_ids:
            raise EgomineError(f"sample {sample.sample_id!r} given twice")
        self.sample_ids.add(sample.sample_id)
        if sample.shard:
            self.shards.add(sample.shard)
        return sample

    def write(self, rel: str, data: bytes) -> None:
        if rel in self.files:
            raise EgomineError(f"{self.format} export: two samples map to the same file {rel}")
        path = self.stage / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
        self.files[rel] = sha256_hex(data)

    def mkdir(self, rel: str) -> None:
        """A folder the trainer lists even when it stays empty (recorded in export.json)."""
        (self.stage / rel).mkdir(parents=True, exist_ok=True)
        self.folders.add(rel)

    def record(self, sample_id: str, split: str, files: list[str]) -> None:
        """Which split a sample went to and which files it became (export.json ``items``)."""
        self.items[sample_id] = {"split": split, "files": sorted(files)}

    def abort(self) -> None:
        shutil.rmtree(self.stage, ignore_errors=True)

    def commit(self, provenance: dict[str, Any], params: dict[str, Any], counts: dict[str, int],
               extra: dict[str, Any] | None = None) -> ExportSummary:
        """Write export.json and put the folder in place (or find the same export already there)."""
        ids = sorted(self.sample_ids)
        doc = {
            "format": self.format,
            "sample_ids": ids,
            "source_shards": sorted(self.shards),
            "provenance": provenance,
            "params": params,
            "counts": counts,
            "files": dict(sorted(self.files.items())),
            "folders": sorted(self.folders),
            "items": dict(sorted(self.items.items())),
            **(extra or {}),
        }
        try:
            canonical_json(doc)
        except (TypeError, ValueError) as exc:
            raise EgomineError(f"{self.format} export: provenance is not JSON-serialisable: {exc}") from exc
        data = (json.dumps(doc, sort_keys=True, indent=1, ensure_ascii=False) + "\n").encode("utf-8")
        (self.stage / EXPORT_FILE).write_bytes(data)
        summary = ExportSummary(self.format, self.out_dir, ids, counts)
        old = self.out_dir / EXPORT_FILE
        if old.is_file():
            if old.read_bytes() == data:
                self.abort()
                return ExportSummary(self.format, self.out_dir, ids, counts, unchanged=True)
            if not self.overwrite:
                raise EgomineError(f"{self.out_dir} holds a different export ({_describe(old)}); "
                                   "pass overwrite=True to replace it")
            trash = Path(tempfile.mkdtemp(prefix=f".{self.out_dir.name}.old-", dir=self.out_dir.parent))
            self.out_dir.rename(trash / "old")
            self.stage.rename(self.out_dir)
            shutil.rmtree(trash, ignore_errors=True)
            return summary
        if self.out_dir.exists():
            self.out_dir.rmdir()  # empty, checked above
        self.stage.rename(self.out_dir)
        return summary


def _non_empty(path: Path) -> bool:
    return path.is_dir() and any(path.iterdir())


def _describe(export_json: Path) -> str:
    try:
        doc = json.loads(export_json.read_text(encoding="utf-8"))
        return f"format {doc.get('format')!r}, {len(doc.get('sample_ids', []))} samples"
    except (OSError, ValueError):
        return "unreadable export.json"


def affordance_masks(sample: Sample) -> dict[str, np.ndarray]:
    """Boolean mask per affordance name of the sample (label value i+1 is affordances[i])."""
    label = sample.label()
    return {name: label == i + 1 for i, name in enumerate(sample.affordances)}


def class_map(sample: Sample, classes: tuple[str, ...]) -> np.ndarray:
    """The label map re-indexed to ``classes`` (index 0 background); unknown names are an error."""
    label = sample.label()
    lut = np.zeros(256, np.uint8)
    for i, name in enumerate(sample.affordances):
        if name not in classes:
            raise EgomineError(f"sample {sample.sample_id}: affordance {name!r} is not one of {list(classes[1:])}")
        lut[i + 1] = classes.index(name)
    return lut[label]


def materialise(samples: Iterable[Sample], split: Split | None) -> tuple[Iterable[Sample], Split]:
    """The samples and their split: ``split`` if given, else the default video split of them all."""
    if split is not None:
        return samples, split
    listed = list(samples)
    return listed, make_split(s.meta | {"sample_id": s.sample_id} for s in listed)


def write_json(st: StagedExport, rel: str, doc: Any) -> None:
    st.write(rel, (json.dumps(doc, indent=1, sort_keys=True, ensure_ascii=False) + "\n").encode("utf-8"))
