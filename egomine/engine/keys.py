"""The stage key (DESIGN.md "Stage identity"), built from canonical JSON (egomine.fileio)."""

from __future__ import annotations

import hashlib
import json
from typing import Any

from egomine.fileio import canonical_json, sha256_hex


def stage_key(
    stage: str,
    version: int,
    params: dict[str, Any],
    backends: dict[str, Any],
    item_id: str,
    upstream: dict[str, str],
) -> str:
    """The key of one stage result: hash of everything that determines it, and nothing else."""
    material = {
        "stage": stage,
        "version": version,
        "params": params,
        "backends": backends,
        "item": item_id,
        "upstream": upstream,
    }
    return sha256_hex(canonical_json(material))


class KeyTemplate:
    """``stage_key`` for one stage, with its fixed part (name, version, params, backends) serialised
    once: only the item id and the upstream keys vary per item. Gives exactly ``stage_key``'s value
    (the canonical JSON's keys are sorted: backends, item, params, stage, upstream, version)."""

    def __init__(self, stage: str, version: int, params: dict[str, Any], backends: dict[str, Any]):
        self._head = b'{"backends":' + canonical_json(backends) + b',"item":'
        self._mid = b',"params":' + canonical_json(params) + b',"stage":' + canonical_json(stage) + b',"upstream":'
        self._tail = b',"version":' + canonical_json(version) + b"}"
        # What the fixed part is, as text (a plan's identity is built from its stages').
        self.identity = sha256_hex(self._head + b"\0" + self._mid + b"\0" + self._tail)

    def key(self, item_id: str, upstream: dict[str, str]) -> str:
        up = json.dumps(upstream, sort_keys=True, separators=(",", ":"), ensure_ascii=False).encode("utf-8")
        return hashlib.sha256(self._head + canonical_json(item_id) + self._mid + up + self._tail).hexdigest()

    def key_plain(self, item_id: str, upstream: dict[str, str]) -> str:
        """``key`` for an item id and upstream names and values that JSON writes as they are
        (letters, digits, ``_ . : + -``: checked item ids, stage names, hex digests), built
        without the JSON encoder: the no-op check computes tens of thousands of keys."""
        up = ",".join([f'"{k}":"{upstream[k]}"' for k in sorted(upstream)])
        return hashlib.sha256(b"".join((self._head, f'"{item_id}"'.encode(), self._mid, b"{", up.encode(), b"}",
                                        self._tail))).hexdigest()
