"""The record index: a cache of the result records of each item, so that a run with everything
cached checks its keys in one pass in the parent process, starting no worker and loading no model.

Layout: ``<store>/index/records/seg-<time_ns>-<pid>-<random>.json``, each
``{"v": 3, "items": {memo: "key|token|status|reason;key|token|status|reason;..."}}``: per item and
plan, the key, record-file token (``inode:mtime_ns:size``), status and reason of each stage of the
plan, in plan order. ``memo`` is the hash of all the keys derive from (the plan's stages with their
versions, parameters and backends, the item, its video's data), so the keys themselves are not
recomputed either. Segments are immutable and written atomically; the parent of a run writes one
with what it learned when the run ends (and every ``FLUSH_ITEMS`` items during a long run). Later
segments win; past ``MAX_SEGMENTS`` a run merges them into one.

A row is trusted only while its record file has the same token, checked with one ``stat``: a
record rewritten (a retried failure, ``--force``) or damaged in place after its row was written is
read from its file again, never taken from the index. The index is only a cache: a lost or
garbled segment costs time, never a wrong result, and ``scrub`` drops it whenever it removes a
damaged object.
"""

from __future__ import annotations

import json
import logging
import os
import secrets
import time

from egomine.engine.store import Store
from egomine.errors import StoreError
from egomine.fileio import Token, atomic_write

log = logging.getLogger(__name__)

VERSION = 3
MAX_SEGMENTS = 8
FLUSH_ITEMS = 5000

Row = tuple[str, "str | None", "str | None", "str | None"]  # key, token, status, reason


def token_str(token: Token | None) -> str | None:
    return None if token is None else f"{token[0]}:{token[1]}:{token[2]}"


def stat_token(records: str, stage: str, key: str) -> str | None:
    """The current token of the record file ``stage/key`` (None: no such file)."""
    try:
        st = os.stat(f"{records}/{stage}/{key[:2]}/{key}.json")
    except OSError:
        return None
    return f"{st.st_ino}:{st.st_mtime_ns}:{st.st_size}"


class RecordIndex:
    def __init__(self, store: Store):
        self.store = store
        self.items: dict[str, str] = {}
        self.new: dict[str, str] = {}
        self.segments: list[str] = []  # the segment files this index was loaded from or wrote
        self.records = str(store.records)

    def load(self) -> RecordIndex:
        try:
            names = sorted(e.name for e in os.scandir(self.store.index_dir) if e.name.startswith("seg-"))
        except OSError:
            return self
        for name in names:
            try:
                with open(os.path.join(self.store.index_dir, name), "rb") as fh:
                    doc = json.loads(fh.read())
                if doc.get("v") != VERSION or not isinstance(doc.get("items"), dict):
                    continue
                self.items.update(doc["items"])
                self.segments.append(name)
            except (OSError, ValueError, TypeError, AttributeError) as e:
                log.debug("record index segment %s ignored: %s", name, e)  # a cache: read the records
        return self

    def rows(self, memo: str) -> list[Row] | None:
        """The rows stored for an item and plan (not yet checked against the record files)."""
        entry = self.items.get(memo)
        if not isinstance(entry, str):
            return None
        out: list[Row] = []
        for part in entry.split(";"):
            f = part.split("|")
            if len(f) != 4:
                return None
            out.append((f[0], f[1] or None, f[2] or None, f[3] or None))
        return out

    def learn(self, memo: str, rows: list[Row]) -> None:
        """Remember an item's rows (key, token, status, reason per plan stage)."""
        if any(r and ("|" in r or ";" in r) for _, _, _, r in rows):
            return  # a reason the format cannot hold: these records are read from their files
        entry = ";".join(f"{k}|{t or ''}|{s or ''}|{r or ''}" for k, t, s, r in rows)
        if self.items.get(memo) == entry:
            return
        self.items[memo] = self.new[memo] = entry
        if len(self.new) >= FLUSH_ITEMS:
            self.flush()

    def flush(self) -> None:
        """Write what was learned since the last flush as a segment; merge segments past MAX_SEGMENTS.
        A store that cannot be written (read-only) keeps its index as it is."""
        if not self.new:
            return
        try:
            self._write(self.new)
            if len(self.segments) >= MAX_SEGMENTS:
                merged = self._write(self.items)
                for name in self.segments:
                    if name != merged:
                        (self.store.index_dir / name).unlink(missing_ok=True)
                self.segments = [merged]
        except (StoreError, OSError) as e:
            log.debug("record index not written: %s", e)
        self.new = {}

    def _write(self, items: dict[str, str]) -> str:
        name = f"seg-{time.time_ns():020d}-{os.getpid()}-{secrets.token_hex(4)}.json"
        data = json.dumps({"v": VERSION, "items": items}, separators=(",", ":")).encode()
        atomic_write(self.store.index_dir / name, data, durable=False)
        self.segments.append(name)
        return name
