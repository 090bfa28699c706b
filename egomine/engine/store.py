"""Content-addressed object store plus a key index of result records (DESIGN.md "Store").

Layout under the store root::

    objects/ab/abcdef...        immutable bytes named by their sha256
    records/<stage>/ab/<key>.json   one result record per stage key
    latest/<stage>/<item>.json      the key most recently written for (stage, item): "stale" detection
    decisions/                      review decisions (records of their own, see egomine.qa)

Every write goes to a unique temporary file in the destination folder, is flushed and fsynced,
then renamed into place, so a reader sees either nothing or the whole file. A record is written
only after every object it names exists. Unreadable records are misses, not crashes.
"""

from __future__ import annotations

import json
import logging
import os
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from egomine.engine.keys import canonical_json, sha256_hex
from egomine.errors import EgomineError

log = logging.getLogger(__name__)

STATUSES = ("ok", "skipped", "failed")


class CorruptObjectError(EgomineError, OSError):
    """A store object whose bytes do not match its name (it has been removed when this is raised)."""


def atomic_write(path: Path, data: bytes, *, durable: bool = True) -> None:
    """Write ``data`` to ``path`` so that no reader ever sees a partial file; ``durable`` also
    fsyncs it, so that it survives a power loss, not only a killed process."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            if durable:
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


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

    def to_json(self) -> bytes:
        return json.dumps(asdict(self), sort_keys=True, indent=1).encode()

    @classmethod
    def from_json(cls, data: bytes) -> ResultRecord:
        d = json.loads(data)
        rec = cls(**d)
        if rec.status not in STATUSES or not isinstance(rec.outputs, dict):
            raise ValueError(f"bad record status {rec.status!r}")
        return rec


class Store:
    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.objects = self.root / "objects"
        self.records = self.root / "records"
        self.latest_dir = self.root / "latest"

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
        data = path.read_bytes()
        if verify and sha256_hex(data) != digest:
            # Removed, so every record naming it reads as missing and its stage recomputes it.
            path.unlink(missing_ok=True)
            raise CorruptObjectError(f"store object {path} was corrupt (content hash mismatch) and is removed; "
                                     "its stage recomputes it")
        return data

    def scrub(self, tmp_age_s: float = 3600.0) -> dict[str, int]:
        """Remove objects whose bytes do not match their names (the next run recomputes them) and
        temporary files of killed writers older than ``tmp_age_s`` (younger ones may be in flight)."""
        import time

        bad = tmp = checked = 0
        for path in sorted(p for p in self.root.rglob("*") if p.is_file()):
            if path.name.startswith(".tmp-"):
                if time.time() - path.stat().st_mtime > tmp_age_s:
                    path.unlink(missing_ok=True)
                    tmp += 1
            elif path.parent.parent == self.objects:
                checked += 1
                if sha256_hex(path.read_bytes()) != path.name:
                    log.warning("removing corrupt store object %s", path)
                    path.unlink(missing_ok=True)
                    bad += 1
        return {"objects": checked, "corrupt_removed": bad, "tmp_removed": tmp}

    def get_json(self, digest: str) -> Any:
        return json.loads(self.get_bytes(digest))

    # -- records -------------------------------------------------------------------------
    def record_path(self, stage: str, key: str) -> Path:
        return self.records / stage / key[:2] / f"{key}.json"

    def latest_path(self, stage: str, item: str) -> Path:
        return self.latest_dir / stage / f"{item}.json"

    def write_record(self, rec: ResultRecord) -> None:
        missing = [n for n, h in rec.outputs.items() if not self.has(h)]
        if missing:
            raise RuntimeError(f"record {rec.stage}/{rec.key} names missing objects {missing}")
        atomic_write(self.record_path(rec.stage, rec.key), rec.to_json())
        self.point_latest(rec.stage, rec.item, rec.key)

    def point_latest(self, stage: str, item: str, key: str) -> None:
        """Make ``key`` the latest for (stage, item) if it is not: a run killed between a record and
        its pointer, or a cached result used again, leaves the pointer where the run went."""
        if self.latest_key(stage, item) != key:
            atomic_write(self.latest_path(stage, item), json.dumps({"key": key}).encode())

    def read_record(self, stage: str, key: str) -> ResultRecord | None:
        path = self.record_path(stage, key)
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            return None
        try:
            rec = ResultRecord.from_json(data)
            if rec.key != key or any(not self.has(h) for h in rec.outputs.values()):
                raise ValueError("record does not match its key or lacks objects")
            return rec
        except (ValueError, TypeError, KeyError) as e:
            log.warning("corrupt record %s treated as missing: %s", path, e)
            return None

    def latest_key(self, stage: str, item: str) -> str | None:
        try:
            return json.loads(self.latest_path(stage, item).read_bytes())["key"]
        except (FileNotFoundError, ValueError, KeyError, TypeError):
            return None
