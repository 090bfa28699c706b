"""The record index: a cache of the result records' status, so that a run with everything cached
checks its keys in one pass in the parent process, starting no worker and loading no model.

Layout: ``<store>/index/records/seg-<time_ns>-<pid>-<random>.json``, each
``{"v": 2, "rows": {stage: {key: "inode:mtime_ns:size:status:reason"}}, "keys": {memo: "key,key,..."}}``;
``keys`` holds the stage keys of an item for a plan, under a hash of everything they derive from
(the plan's stages with their versions, parameters and backends, the item and its video's data). Segments are
immutable and written atomically; the parent of a run writes one with what it learned (records
its items wrote, and records it had to read from their files) when the run ends, and during a long
run every ``FLUSH_ROWS`` new rows. Later segments win; past ``MAX_SEGMENTS`` a run merges them.

A row is trusted only while its record file has the same token (inode, mtime, size), checked
with one ``stat``: a record rewritten (a retried failure, ``--force``) or damaged in place after its
row was written is read from its file again, never taken from the index. ``failed`` records have
no rows (every run retries them). The index is only a cache: a lost or garbled segment costs time,
never a wrong result, and ``scrub`` drops it whenever it removes a damaged object.
"""

from __future__ import annotations

import json
import logging
import os
import secrets
import time
from typing import Any

from egomine.engine.store import Store, Token, atomic_write
from egomine.errors import StoreError

log = logging.getLogger(__name__)

VERSION = 2
MAX_SEGMENTS = 8
FLUSH_ROWS = 20000


class RecordIndex:
    def __init__(self, store: Store):
        self.store = store
        self.rows: dict[str, dict[str, str]] = {}
        self.new: dict[str, dict[str, str]] = {}
        self.keys: dict[str, str] = {}
        self.new_keys: dict[str, str] = {}
        self.n_new = 0
        self.segments: list[str] = []  # the segment files this index was loaded from
        self._records = str(store.records)

    def load(self) -> RecordIndex:
        try:
            names = sorted(e.name for e in os.scandir(self.store.index_dir) if e.name.startswith("seg-"))
        except OSError:
            return self
        for name in names:
            try:
                with open(os.path.join(self.store.index_dir, name), "rb") as fh:
                    doc = json.loads(fh.read())
                if doc.get("v") != VERSION:
                    continue
                for stage, rows in doc["rows"].items():
                    self.rows.setdefault(stage, {}).update(rows)
                self.keys.update(doc.get("keys", {}))
                self.segments.append(name)
            except (OSError, ValueError, TypeError, KeyError, AttributeError) as e:
                log.debug("record index segment %s ignored: %s", name, e)  # a cache: read the records
        return self

    def lookup(self, stage: str, key: str) -> tuple[str, str | None, Token] | None:
        """(status, reason, file token) of the record ``stage/key`` if a row is trusted, else None
        (read the file)."""
        row = self.rows.get(stage, {}).get(key)
        if row is None:
            return None
        try:
            st = os.stat(f"{self._records}/{stage}/{key[:2]}/{key}.json")
        except OSError:
            return None
        token = f"{st.st_ino}:{st.st_mtime_ns}:{st.st_size}:"
        if not row.startswith(token):
            return None
        status, _, reason = row[len(token):].partition(":")
        return status, reason or None, (st.st_ino, st.st_mtime_ns, st.st_size)

    def learn(self, stage: str, key: str, status: str, reason: str | None, token: Token | None) -> None:
        """Remember what the record ``stage/key`` (whose file has ``token``) says."""
        if token is None or status == "failed":
            return
        row = f"{token[0]}:{token[1]}:{token[2]}:{status}:{reason or ''}"
        if self.rows.get(stage, {}).get(key) == row:
            return
        self.rows.setdefault(stage, {})[key] = row
        self.new.setdefault(stage, {})[key] = row
        self.n_new += 1
        if self.n_new >= FLUSH_ROWS:
            self.flush()

    def item_keys(self, memo: str) -> list[str] | None:
        row = self.keys.get(memo)
        return row.split(",") if row else None

    def learn_item_keys(self, memo: str, keys: list[str]) -> None:
        row = ",".join(keys)
        if self.keys.get(memo) != row:
            self.keys[memo] = self.new_keys[memo] = row
            self.n_new += 1

    def flush(self) -> None:
        """Write what was learned since the last flush as a segment; merge segments past MAX_SEGMENTS.
        A store that cannot be written (read-only) keeps its index as it is."""
        if not self.new and not self.new_keys:
            return
        try:
            self._write(self.new, self.new_keys)
            if len(self.segments) >= MAX_SEGMENTS:
                merged = self._write(self.rows, self.keys)
                for name in self.segments:
                    if name != merged:
                        (self.store.index_dir / name).unlink(missing_ok=True)
                self.segments = [merged]
        except (StoreError, OSError) as e:
            log.debug("record index not written: %s", e)
        self.new, self.new_keys, self.n_new = {}, {}, 0

    def _write(self, rows: dict[str, dict[str, str]], keys: dict[str, str]) -> str:
        name = f"seg-{time.time_ns():020d}-{os.getpid()}-{secrets.token_hex(4)}.json"
        doc: dict[str, Any] = {"v": VERSION, "rows": rows, "keys": keys}
        atomic_write(self.store.index_dir / name, json.dumps(doc, separators=(",", ":")).encode(), durable=False)
        self.segments.append(name)
        return name
