"""What a stage's ``run`` sees: its item, parameters, upstream results, data and backends."""

from __future__ import annotations

import hashlib
import logging
import re
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

from egomine.backends import registry
from egomine.engine.keys import KeyTemplate
from egomine.engine.params import validate_params
from egomine.engine.stage import StageSpec
from egomine.engine.store import ResultRecord, Store
from egomine.errors import ManifestError, StoreError
from egomine.fileio import canonical_json, sha256_hex
from egomine.manifest import Manifest

DATASET_ITEM = "__dataset__"
_SAFE_ID = re.compile(r"^[A-Za-z0-9_.:+-]{1,200}$")


def check_item_id(item_id: str) -> str:
    """Item ids become file names in the store: no separators, no ``..``."""
    if not isinstance(item_id, str) or not _SAFE_ID.match(item_id) or ".." in item_id:
        raise ValueError(f"unsafe item id {item_id!r}: use letters, digits and _ . : + - only")
    return item_id


@dataclass(frozen=True)
class Item:
    id: str
    data: dict[str, Any]

    @cached_property
    def hash(self) -> str:
        return sha256_hex(canonical_json(self.data))


class Params(dict):
    """A dict of parameters that also reads as attributes (``ctx.params.window_frames``)."""

    def __getattr__(self, name: str) -> Any:
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name) from None


class StageResult:
    """A finished upstream result; its data and blobs load from the store on first use."""

    def __init__(self, store: Store, record: ResultRecord):
        self.store = store
        self.record = record

    @property
    def status(self) -> str:
        return self.record.status

    @property
    def ok(self) -> bool:
        return self.record.status == "ok"

    @cached_property
    def data(self) -> dict[str, Any]:
        h = self.record.outputs.get("data")
        return self.store.get_json(h) if h else {}

    def blob(self, name: str) -> bytes:
        return self.store.get_bytes(self.record.outputs[name])

    def has_blob(self, name: str) -> bool:
        return name in self.record.outputs

    @property
    def params(self) -> Params:
        """The parameters this result was computed with (what its key was built from): a stage
        that must follow how its input was made reads them here, not the manifest's."""
        return Params(self.record.material.get("params", {}))


class RunContext:
    """Per-process state of a run: manifest, store, dataset and backends, each created once."""

    def __init__(self, manifest: Manifest, specs: dict[str, StageSpec]):
        self.manifest = manifest
        self.specs = specs
        try:
            self.store = Store(manifest.store_path)
        except StoreError as e:
            raise ManifestError("store", str(e), manifest.path) from None
        self._params: dict[str, Params] = {}
        self._identities: dict[str, dict[str, Any]] = {}
        self._templates: dict[str, KeyTemplate] = {}
        self.data_hashes: dict[str, str] = {}  # video id -> hash of its data (egomine.engine.itemkeys)
        self.plan_ids: dict[tuple[str, ...], str] = {}  # plan -> hash of its stages' key templates

    @cached_property
    def dataset(self):
        from egomine.io.dataset import Dataset

        return Dataset(self.manifest.dataset, self.manifest.base_dir)

    def params(self, stage: str) -> Params:
        if stage not in self._params:
            spec = self.specs[stage]
            p = self.manifest.stage_params(stage, spec.params)
            validate_params(stage, p, spec, self.manifest.path)
            if spec.scope == "dataset":
                # The selection decides which items exist, so it is part of the dataset stage.
                p["select"] = self.manifest.select.model_dump()
            self._params[stage] = Params(p)
        return self._params[stage]

    def key_template(self, stage: str) -> KeyTemplate:
        """The stage's key with its fixed part (name, version, params, backends) serialised once."""
        if stage not in self._templates:
            spec = self.specs[stage]
            self._templates[stage] = KeyTemplate(spec.name, spec.version, dict(self.params(stage)),
                                                 self.backend_identities(stage))
        return self._templates[stage]

    def backend_spec(self, stage: str, capability: str):
        # A capability the manifest does not configure uses its classical (OpenCV) backend.
        return self.manifest.backend_spec(capability, "classical")

    def backend_identities(self, stage: str) -> dict[str, Any]:
        if stage not in self._identities:
            self._identities[stage] = {
                cap: registry.identity(cap, self.backend_spec(stage, cap)) for cap in self.specs[stage].backends
            }
        return self._identities[stage]

    def backend(self, stage: str, capability: str) -> Any:
        return registry.create(capability, self.backend_spec(stage, capability))


@dataclass
class StageContext:
    run: RunContext
    spec: StageSpec
    item: Item | None
    key: str
    params: Params
    inputs: dict[str, StageResult] = field(default_factory=dict)

    @property
    def dataset(self):
        return self.run.dataset

    @property
    def store(self) -> Store:
        return self.run.store

    def backend(self, capability: str) -> Any:
        if capability not in self.spec.backends:
            raise KeyError(f"stage {self.spec.name} did not declare backend {capability!r} in BACKENDS")
        return self.run.backend(self.spec.name, capability)

    @cached_property
    def seed(self) -> int:
        """A seed from the item id and stage: the same on every executor and worker count."""
        item = self.item.id if self.item else DATASET_ITEM
        return int.from_bytes(hashlib.sha256(f"{self.spec.name}/{item}".encode()).digest()[:4], "little") & 0x7FFFFFFF

    @property
    def log(self) -> logging.Logger:
        return logging.getLogger(f"egomine.stages.{self.spec.name}")
