"""The shard index: one small JSON file per run listing samples and the shards that hold them.

Shard paths in the index are file names relative to the index file's folder, so a run folder
can be moved or copied as a whole.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from egomine.errors import InputError
from egomine.fileio import atomic_write, canonical_json
from egomine.shards.mcap_io import ShardInfo, ShardReader, write_shards
from egomine.shards.sample import Sample

INDEX_VERSION = 1


@dataclass(frozen=True)
class SampleEntry:
    sample_id: str
    noun: str
    affordances: list[str]
    quality: float
    shard: str  # file name of the shard, beside the index
    order: int  # message order (log time) inside the shard


@dataclass(frozen=True)
class ShardEntry:
    name: str
    sha256: str
    count: int


@dataclass
class ShardIndex:
    """Samples and shards of one run. ``root`` is the folder shard names are relative to."""

    samples: list[SampleEntry]
    shards: list[ShardEntry]
    root: Path = Path(".")
    _readers: dict[str, ShardReader] = field(default_factory=dict, repr=False, compare=False)
    _pid: int = field(default_factory=os.getpid, repr=False, compare=False)

    def __post_init__(self) -> None:
        self._by_id = {e.sample_id: e for e in self.samples}
        if len(self._by_id) != len(self.samples):
            raise ValueError("shard index lists a sample id twice")

    @classmethod
    def from_shards(cls, infos: Iterable[ShardInfo], metas: Mapping[str, dict[str, Any]], root: Path) -> ShardIndex:
        """Index of shards written by ``write_shards``; ``metas`` maps each sample id to its meta."""
        entries, shards = [], []
        for info in infos:
            name = Path(info.path).name
            shards.append(ShardEntry(name, info.sha256, len(info.sample_ids)))
            for order, sid in enumerate(info.sample_ids):
                meta = metas[sid]
                entries.append(SampleEntry(sid, str(meta.get("noun", "")), list(meta.get("affordances", [])),
                                           float(meta.get("quality", 0.0)), name, order))
        return cls(entries, shards, Path(root))

    def to_json(self) -> dict[str, Any]:
        return {"version": INDEX_VERSION, "samples": [asdict(e) for e in self.samples],
                "shards": [asdict(s) for s in self.shards]}

    def write(self, path: Path) -> None:
        """Write atomically (canonical JSON: same index, same bytes)."""
        atomic_write(Path(path), canonical_json(self.to_json()) + b"\n")

    @classmethod
    def load(cls, path: Path) -> ShardIndex:
        path = Path(path)
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except OSError as exc:
            raise InputError(path, f"cannot read shard index: {exc.strerror or exc}") from exc
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise InputError(path, f"shard index is not valid JSON: {exc}", getattr(exc, "lineno", None)) from exc
        try:
            if doc.get("version") != INDEX_VERSION:
                raise ValueError(f"unsupported index version {doc.get('version')!r}")
            samples = [SampleEntry(**e) for e in doc["samples"]]
            shards = [ShardEntry(**s) for s in doc["shards"]]
            return cls(samples, shards, path.parent)
        except (AttributeError, KeyError, TypeError, ValueError) as exc:
            raise InputError(path, f"malformed shard index: {exc}") from exc

    def __len__(self) -> int:
        return len(self.samples)

    def __iter__(self) -> Iterator[SampleEntry]:
        return iter(self.samples)

    def entry(self, sample_id: str) -> SampleEntry:
        try:
            return self._by_id[sample_id]
        except KeyError:
            raise KeyError(f"sample {sample_id!r} is not in the shard index") from None

    def open_sample(self, sample_id: str) -> Sample:
        """Read one sample, opening its shard lazily; readers are cached per process."""
        e = self.entry(sample_id)
        s = self._reader(e.shard).sample_at(e.order)
        if s.sample_id != sample_id:
            raise InputError(self.root / e.shard, f"position {e.order} holds {s.sample_id!r}, index says {sample_id!r}")
        return s

    def _reader(self, name: str) -> ShardReader:
        if self._pid != os.getpid():  # forked worker: the parent's file handles are not ours to use
            self._readers, self._pid = {}, os.getpid()
        if name not in self._readers:
            self._readers[name] = ShardReader(self.root / name)
        return self._readers[name]

    def close(self) -> None:
        for r in self._readers.values():
            r.close()
        self._readers.clear()

    def __getstate__(self) -> dict[str, Any]:
        # Open file handles never travel to DataLoader workers.
        state = self.__dict__.copy()
        state["_readers"] = {}
        return state


def write_indexed_shards(
    samples: Iterable[Sample], out_dir: Path, *, samples_per_shard: int = 256, index_name: str = "index.json"
) -> ShardIndex:
    """Write shards and their index ``out_dir/index_name`` in one streaming pass."""
    out_dir = Path(out_dir)
    metas: dict[str, dict[str, Any]] = {}

    def tap() -> Iterator[Sample]:
        for s in samples:
            metas[s.sample_id] = {k: s.meta.get(k) for k in ("noun", "affordances", "quality") if k in s.meta}
            yield s

    infos = write_shards(tap(), out_dir, samples_per_shard=samples_per_shard)
    index = ShardIndex.from_shards(infos, metas, out_dir)
    index.write(out_dir / index_name)
    return index


def run_index_path(store_root: Path, manifest_name: str) -> Path:
    """Where a manifest's runs keep their shards' index: ``<store>/shards/index-<name>.json``.
    A name with a separator or ``..`` is refused (it would write outside the store)."""
    from egomine.manifest import check_name

    return Path(store_root) / "shards" / f"index-{check_name(manifest_name)}.json"


def damaged_shards(index_path: Path) -> list[tuple[str, str]]:
    """(shard file name, why) for every shard the index at ``index_path`` lists that is missing or
    does not hold the bytes its name says; a missing index lists nothing."""
    from egomine.shards.mcap_io import shard_damage

    index_path = Path(index_path)
    if not index_path.is_file():
        return []
    try:
        index = ShardIndex.load(index_path)
    except InputError as e:
        return [(index_path.name, e.reason)]
    out = []
    for s in index.shards:
        why = shard_damage(index_path.parent / s.name)
        if why is None and s.sha256 != Path(s.name).stem:
            why = "named differently from its hash in the index"
        if why is not None:
            out.append((s.name, why))
    return out
