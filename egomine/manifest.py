"""Manifests: one YAML file says what data, which items, where the store is, and how to mine.

Validated with pydantic; every error names the field (``stages.contact.n_points``) and file.
Relative paths are relative to the manifest's folder.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from egomine.backends.registry import CAPABILITIES, BackendSpec
from egomine.errors import ManifestError
from egomine.io.dataset import DatasetConfig


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class BackendConfig(_Strict):
    name: str
    weights: str | None = None
    config: dict[str, Any] = Field(default_factory=dict)


class SynthConfig(_Strict):
    """When present, ``egomine synth``/``make demo`` generate the dataset root from this."""

    preset: str = "easy"
    seed: int = 0
    videos: int = Field(2, ge=1)
    interactions_per_video: int = Field(3, ge=1)
    write_video: bool = False


class Selection(_Strict):
    videos: list[str] | None = None
    participants: list[str] | None = None
    nouns: list[str] | None = None
    verbs: list[str] | None = None
    max_items: int | None = Field(None, ge=1)


class ExecutorConfig(_Strict):
    kind: Literal["local", "process", "ray"] = "local"
    workers: int = Field(1, ge=1)
    address: str | None = None


# A manifest name becomes a file name in the store (shards/index-<name>.json): no separators, no "..".
_SAFE_NAME = re.compile(r"^[A-Za-z0-9_.+-]{1,100}$")


class Manifest(_Strict):
    name: str
    store: str = ".egomine/store"
    dataset: DatasetConfig
    synth: SynthConfig | None = None
    select: Selection = Field(default_factory=Selection)
    stages: dict[str, dict[str, Any]] = Field(default_factory=dict)
    backends: dict[str, BackendConfig] = Field(default_factory=dict)
    executor: ExecutorConfig = Field(default_factory=ExecutorConfig)

    # Filled by load_manifest, not by the YAML.
    path: Path | None = Field(None, exclude=True)

    @property
    def base_dir(self) -> Path:
        return self.path.parent if self.path else Path.cwd()

    @property
    def store_path(self) -> Path:
        p = Path(self.store)
        return (p if p.is_absolute() else self.base_dir / p).resolve()

    @property
    def dataset_root(self) -> Path:
        p = Path(self.dataset.root)
        return (p if p.is_absolute() else self.base_dir / p).resolve()

    def backend_spec(self, capability: str, default: str) -> BackendSpec:
        cfg = self.backends.get(capability)
        if cfg is None:
            return BackendSpec(name=default, field_name=f"backends.{capability}")
        weights = cfg.weights
        if weights and not Path(weights).is_absolute():
            weights = str(self.base_dir / weights)
        return BackendSpec(cfg.name, weights, dict(cfg.config), f"backends.{capability}")

    def stage_params(self, stage: str, defaults: dict[str, Any]) -> dict[str, Any]:
        """Effective parameters: defaults overridden by the manifest, types checked."""
        overrides = self.stages.get(stage, {})
        params = dict(defaults)
        for k, v in overrides.items():
            fieldname = f"stages.{stage}.{k}"
            if k not in defaults:
                raise ManifestError(fieldname, f"unknown parameter; known: {', '.join(sorted(defaults))}",
                                    self.path)
            d = defaults[k]
            if isinstance(d, bool) != isinstance(v, bool) or (
                d is not None and not isinstance(d, bool) and not _same_kind(d, v)
            ):
                raise ManifestError(fieldname, f"expected {type(d).__name__}, got {v!r}", self.path)
            params[k] = float(v) if isinstance(d, float) else v
        return params


def _same_kind(default: Any, value: Any) -> bool:
    if isinstance(default, float):
        return isinstance(value, int | float) and not isinstance(value, bool)
    if isinstance(default, int):
        return isinstance(value, int) and not isinstance(value, bool)
    if isinstance(default, list | tuple):
        return isinstance(value, list | tuple)
    return isinstance(value, type(default))


def _non_finite(data: Any, where: str = "") -> str | None:
    """The dotted field of the first NaN or infinite number in ``data``, or None."""
    if isinstance(data, float) and not math.isfinite(data):
        return where or "(top level)"
    if isinstance(data, dict):
        for k, v in data.items():
            found = _non_finite(v, f"{where}.{k}" if where else str(k))
            if found:
                return found
    if isinstance(data, list):
        for i, v in enumerate(data):
            found = _non_finite(v, f"{where}.{i}")
            if found:
                return found
    return None


def check_name(name: str, field: str = "name", path: Path | None = None) -> str:
    """A name used as a file name: letters, digits and _ . + - only, no ``..``."""
    if not isinstance(name, str) or not _SAFE_NAME.match(name) or ".." in name:
        raise ManifestError(field, f"{name!r} is used as a file name in the store: use letters, digits and "
                            "_ . + - only (no '/', no '..')", path)
    return name


def _check_ranges(m: Manifest, path: Path | None) -> None:
    check_name(m.name, "name", path)
    d = m.dataset
    for f in ("hand_threshold", "object_threshold"):
        v = getattr(d, f)
        if not 0 <= v <= 1:
            raise ManifestError(f"dataset.{f}", f"{v!r} is out of range: [0, 1]", path)
    if any(int(x) < 1 for x in d.detection_size):
        raise ManifestError("dataset.detection_size", f"{list(d.detection_size)} must be two positive sizes", path)
    for name in m.stages:
        check_name(name, f"stages.{name}", path)


def parse_manifest(data: Any, path: Path | None = None) -> Manifest:
    if not isinstance(data, dict):
        raise ManifestError("(top level)", "a manifest is a YAML mapping", path)
    bad = _non_finite(data)
    if bad:
        raise ManifestError(bad, "is not a finite number (NaN and infinity are refused)", path)
    try:
        m = Manifest.model_validate(data)
    except ValidationError as e:
        err = e.errors()[0]
        loc = ".".join(str(p) for p in err["loc"]) or "(top level)"
        raise ManifestError(loc, err["msg"], path) from None
    for cap in m.backends:
        if cap not in CAPABILITIES:
            raise ManifestError(f"backends.{cap}", f"unknown capability; known: {', '.join(CAPABILITIES)}", path)
    _check_ranges(m, path)
    m.path = path
    return m


def load_manifest(path: str | Path) -> Manifest:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ManifestError("(file)", "manifest file not found", path) from None
    except IsADirectoryError:
        raise ManifestError("(file)", "is a folder, not a manifest file", path) from None
    except UnicodeDecodeError as e:
        raise ManifestError("(file)", f"not UTF-8 text (byte {e.start})", path) from None
    except OSError as e:
        raise ManifestError("(file)", f"cannot be read: {e.strerror or e}", path) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ManifestError("(yaml)", f"not valid YAML: {e}", path) from None
    return parse_manifest(data, path.resolve())
