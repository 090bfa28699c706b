"""Content-addressed object store plus a key index of result records (DESIGN.md "Store").

Layout under the store root::

    objects/ab/abcdef...        immutable bytes named by their sha256
    records/<stage>/ab/<key>.json   one result record per stage key
    latest/<stage>/<item>.json      the key most recently written for (stage, item): "stale" detection
    index/records/seg-*.json        the record index: a cache of the records' status (engine.recindex)
    shards/                         what the shard stage's finalize writes (verified by ``scrub``)
    decisions/                      review decisions (records of their own, see egomine.qa)

Every file is written by ``egomine.fileio.atomic_write`` (a temporary file beside it, fsynced,
renamed into place; the umask's mode; ``StoreError`` naming the path when it fails, no partial
file left). A record is written only after every object it names exists. Unreadable records are
misses, not crashes.
"""

from __future__ import annotations

import json
import logging
import os
import time
from contextlib import AbstractContextManager
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from egomine.errors import EgomineError, StoreError
from egomine.fileio import (
    TMP_PREFIX,
    Token,
    atomic_write,
    canonical_json,
    deferred_sync,
    sha256_hex,
    token_of,
)

log = logging.getLogger(__name__)

STATUSES = ("ok", "skipped", "failed")


class CorruptObjectError(EgomineError, OSError):
    """A store object whose bytes do not match its name (it has been removed when this is raised)."""


@dataclass
class ResultRecord:
    key: str
    stage: str
    item: str
    status: str
    reason: str | None = None
    numbers: dict[str, Any] = field(default_factory=dict)
    outputs: dict[str, str] = field(default_factory=dict)  # name -> object hash
    message: str | None = None  # the exception text of a failed result
    seconds: float = 0.0
    material: dict[str, Any] = field(default_factory=dict)  # what the key was built from, for audits
    profile: dict[str, float] = field(default_factory=dict)  # CPU seconds, in all and per operation (egomine.timing)

    def to_json(self) -> bytes:
        return json.dumps(asdict(self), sort_keys=True, indent=1).encode()

    @classmethod
    def from_json(cls, data: bytes) -> ResultRecord:
        d = json.loads(data)
        if not isinstance(d, dict):
            raise ValueError(f"a record is a JSON object, not {type(d).__name__}")
        # A field this version does not know was written by a newer egomine (the key, which names
        # the stage's version, is the same): read what is known rather than recompute.
        known = {f.name for f in fields(cls)}
        rec = cls(**{k: v for k, v in d.items() if k in known})
        if rec.status not in STATUSES or not isinstance(rec.outputs, dict):
            raise ValueError(f"bad record status {rec.status!r}")
        return rec


class Store:
    def __init__(self, root: str | Path):
        self.root = Path(root)
        if self.root.exists() and not self.root.is_dir():
            raise StoreError(f"{self.root}: the store path is a file, not a folder (set `store:` in the manifest)")
        self.objects = self.root / "objects"
        self.records = self.root / "records"
        self.records_str = str(self.records)
        self.latest_dir = self.root / "latest"
        self.shards = self.root / "shards"
        self.index_dir = self.root / "index" / "records"

    def item_scope(self) -> AbstractContextManager[None]:
        """Where one item's results are written: made durable together when it ends
        (``egomine.fileio.deferred_sync``). If that fails, the records and pointers written in it are
        removed, so none of them reads as done; their objects stay (others may name them)."""
        return deferred_sync(self.root, on_failure=self._forget_records)

    def _forget_records(self, paths: list[Path]) -> None:
        for p in paths:
            if self.records in p.parents or self.latest_dir in p.parents:
                try:
                    p.unlink(missing_ok=True)
                except OSError:
                    pass  # the error being raised says what is wrong with the store

    # -- objects -------------------------------------------------------------------------
    def object_path(self, digest: str) -> Path:
        return self.objects / digest[:2] / digest

    def put_bytes(self, data: bytes) -> str:
        digest = sha256_hex(data)
        path = self.object_path(digest)
        # An existing file is trusted only if it holds these bytes: a damaged one is rewritten.
        if not path.is_file() or path.stat().st_size != len(data) or sha256_hex(path.read_bytes()) != digest:
            atomic_write(path, data)
        return digest

    def put_json(self, obj: Any) -> str:
        return self.put_bytes(canonical_json(obj))

    def has(self, digest: str) -> bool:
        return self.object_path(digest).is_file()

    def get_bytes(self, digest: str, *, verify: bool = True) -> bytes:
        path = self.object_path(digest)
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            self.invalidate_index()
            raise CorruptObjectError(f"store object {path} is missing; its stage recomputes it") from None
        if verify and sha256_hex(data) != digest:
            # Removed, so every record naming it reads as missing and its stage recomputes it.
            try:
                path.unlink(missing_ok=True)
            except OSError:  # a read-only store: the rewrite that follows fails with a clear error
                pass
            self.invalidate_index()
            raise CorruptObjectError(f"store object {path} was corrupt (content hash mismatch) and is removed; "
                                     "its stage recomputes it")
        return data

    def scrub(self, tmp_age_s: float = 3600.0) -> dict[str, int]:
        """Remove objects and shards whose bytes do not match their names (the next run recomputes
        or rewrites them) and temporary files of killed writers older than ``tmp_age_s`` (younger
        ones may be in flight). Anything removed also drops the record index (a cache)."""
        bad = tmp = checked = shards = bad_shards = 0
        for path in sorted(p for p in self.root.rglob("*") if p.is_file()):
            if path.name.startswith(TMP_PREFIX):
                if time.time() - path.stat().st_mtime > tmp_age_s:
                    path.unlink(missing_ok=True)
                    tmp += 1
            elif path.parent.parent == self.objects:
                checked += 1
                if sha256_hex(path.read_bytes()) != path.name:
                    log.warning("removing corrupt store object %s", path)
                    path.unlink(missing_ok=True)
                    bad += 1
            elif path.parent == self.shards and path.suffix == ".mcap":
                shards += 1
                if sha256_hex(path.read_bytes()) != path.stem:
                    log.warning("removing corrupt shard %s (the next `egomine run shard` rewrites it)", path)
                    path.unlink(missing_ok=True)
                    bad_shards += 1
        if bad or bad_shards:
            self.invalidate_index()
        return {"objects": checked, "corrupt_removed": bad, "shards": shards, "corrupt_shards_removed": bad_shards,
                "tmp_removed": tmp}

    # Folders the engine itself keeps; everything else under the root is what finalize hooks write.
    ENGINE_DIRS = frozenset({"objects", "records", "latest", "index", "runs", "decisions"})

    def output_listing(self) -> list[list]:
        """(path, size, mtime_ns) of every file finalize hooks wrote (``shards/``...): a changed,
        removed or added file makes the next run finalize again."""
        out = []
        try:
            tops = [e for e in os.scandir(self.root) if e.is_dir() and e.name not in self.ENGINE_DIRS]
        except OSError:
            return out
        for top in tops:
            for dirpath, _, files in os.walk(top.path):
                for f in files:
                    if f.startswith(TMP_PREFIX):
                        continue
                    p = os.path.join(dirpath, f)
                    try:
                        st = os.stat(p)
                    except OSError:
                        continue
                    out.append([os.path.relpath(p, self.root), st.st_size, st.st_mtime_ns])
        return sorted(out)

    def invalidate_index(self) -> None:
        """Drop the record index (a cache of the records): the next run reads the records themselves."""
        try:
            for p in self.index_dir.glob("seg-*"):
                p.unlink(missing_ok=True)
        except OSError as e:  # a read-only store: nothing was removed, so nothing can be stale either
            log.debug("record index not dropped: %s", e)

    def get_json(self, digest: str) -> Any:
        return json.loads(self.get_bytes(digest))

    # -- records -------------------------------------------------------------------------
    def record_path(self, stage: str, key: str) -> Path:
        return self.records / stage / key[:2] / f"{key}.json"

    def latest_path(self, stage: str, item: str) -> Path:
        return self.latest_dir / stage / f"{item}.json"

    def write_record(self, rec: ResultRecord) -> Token:
        """Write ``rec`` (after its objects) and point ``latest`` at it; returns the file's token."""
        missing = [n for n, h in rec.outputs.items() if not self.has(h)]
        if missing:
            raise RuntimeError(f"record {rec.stage}/{rec.key} names missing objects {missing}")
        token = atomic_write(self.record_path(rec.stage, rec.key), rec.to_json())
        self.point_latest(rec.stage, rec.item, rec.key)
        return token

    def point_latest(self, stage: str, item: str, key: str) -> None:
        """Make ``key`` the latest for (stage, item) if it is not: a run killed between a record and
        its pointer, or a cached result used again, leaves the pointer where the run went."""
        if self.latest_key(stage, item) != key:
            atomic_write(self.latest_path(stage, item), json.dumps({"key": key}).encode())

    def read_record(self, stage: str, key: str) -> ResultRecord | None:
        return self.read_record_token(stage, key)[0]

    def read_record_token(self, stage: str, key: str) -> tuple[ResultRecord | None, Token | None]:
        """The record (None when missing or corrupt) and the token of the file it was read from."""
        path = self.record_path(stage, key)
        try:
            with open(path, "rb") as fh:
                token = token_of(os.fstat(fh.fileno()))
                data = fh.read()
        except (FileNotFoundError, NotADirectoryError):
            return None, None
        try:
            rec = ResultRecord.from_json(data)
            if rec.key != key or any(not self.has(h) for h in rec.outputs.values()):
                raise ValueError("record does not match its key or lacks objects")
            return rec, token
        except (ValueError, TypeError, KeyError) as e:
            log.warning("corrupt record %s treated as missing: %s", path, e)
            return None, None

    def latest_key(self, stage: str, item: str) -> str | None:
        try:
            return json.loads(self.latest_path(stage, item).read_bytes())["key"]
        except (FileNotFoundError, ValueError, KeyError, TypeError):
            return None
