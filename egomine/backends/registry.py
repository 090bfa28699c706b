"""Registry of backends per capability, and their identity for stage keys."""

from __future__ import annotations

import hashlib
import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from egomine.errors import EgomineError

CAPABILITIES = ("segment", "correspond", "detect", "depth", "text")


class BackendError(EgomineError, ValueError):
    """A backend cannot be created: unknown name, missing weights, bad config."""


@dataclass(frozen=True)
class BackendSpec:
    """What the manifest says about one capability: a backend name, its config, its weights."""

    name: str
    weights: str | None = None
    config: dict[str, Any] = field(default_factory=dict)
    # The manifest field this spec came from, named in errors (e.g. "backends.segment.weights").
    field_name: str = ""


@dataclass(frozen=True)
class _Entry:
    factory: Callable[..., Any]
    needs_weights: bool
    description: str
    module: str
    version: int = 1


_REGISTRY: dict[str, dict[str, _Entry]] = {c: {} for c in CAPABILITIES}
# Modules that register backends when imported; imported lazily so that the heavy learned
# backends (transformers) load only when asked for.
_PROVIDERS: dict[str, list[str]] = {
    "segment": ["egomine.backends.segment.classical", "egomine.backends.segment.hf"],
    "correspond": ["egomine.backends.correspond.classical", "egomine.backends.correspond.hf"],
    "detect": ["egomine.backends.detect.hf"],
    "depth": ["egomine.backends.depth.classical", "egomine.backends.depth.hf"],
    "text": ["egomine.backends.text.hf"],
}


def register(capability: str, name: str, *, needs_weights: bool = False, description: str = "",
             version: int = 1):
    """Decorator: ``@register("segment", "grabcut")`` on a factory ``f(weights, **config)``.

    ``version`` enters the stage keys: bump it when the backend's output changes for the same
    inputs and config (new defaults included), so stores recompute what depends on it."""
    if capability not in CAPABILITIES:
        raise ValueError(f"unknown capability {capability!r}")

    def deco(factory: Callable[..., Any]) -> Callable[..., Any]:
        _REGISTRY[capability][name] = _Entry(factory, needs_weights, description, factory.__module__, version)
        return factory

    return deco


def _load_providers(capability: str) -> None:
    for mod in _PROVIDERS.get(capability, []):
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as e:
            # A provider module that does not exist yet, or whose optional extra is missing.
            if e.name and (e.name == mod or not e.name.startswith("egomine")):
                continue
            raise


def available(capability: str) -> dict[str, _Entry]:
    if capability not in CAPABILITIES:
        raise BackendError(f"unknown capability {capability!r}; known: {', '.join(CAPABILITIES)}")
    _load_providers(capability)
    return dict(_REGISTRY[capability])


def weights_hash(path: str | Path) -> str:
    """sha256 over a weights file, or over every file of a weights folder (names and bytes)."""
    p = Path(path)
    h = hashlib.sha256()
    files = [p] if p.is_file() else sorted(q for q in p.rglob("*") if q.is_file())
    for f in files:
        h.update(str(f.relative_to(p) if p.is_dir() else f.name).encode())
        with open(f, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
    return h.hexdigest()


_WEIGHTS_CACHE: dict[tuple[str, int, int], str] = {}


def _cached_weights_hash(path: str) -> str:
    p = Path(path)
    st = p.stat()
    k = (str(p.resolve()), st.st_size, st.st_mtime_ns)
    if k not in _WEIGHTS_CACHE:
        _WEIGHTS_CACHE[k] = weights_hash(p)
    return _WEIGHTS_CACHE[k]


def _check_weights(spec: BackendSpec, entry: _Entry, capability: str) -> None:
    where = f"{spec.field_name or 'backends.' + capability}.weights"
    if entry.needs_weights and not spec.weights:
        raise BackendError(f"{where}: backend {spec.name!r} needs a local weights path, none given")
    if spec.weights and not Path(spec.weights).exists():
        raise BackendError(f"{where}: weights path {spec.weights!r} does not exist")


def identity(capability: str, spec: BackendSpec) -> dict[str, Any]:
    """What enters a stage key: name, config and the hash of the weights (if any)."""
    entries = available(capability)
    if spec.name not in entries:
        raise BackendError(
            f"{spec.field_name or 'backends.' + capability}.name: unknown {capability} backend "
            f"{spec.name!r}; known: {', '.join(sorted(entries))}"
        )
    _check_weights(spec, entries[spec.name], capability)
    return {
        "name": spec.name,
        "version": entries[spec.name].version,
        "config": spec.config,
        "weights_sha256": _cached_weights_hash(spec.weights) if spec.weights else None,
    }


_INSTANCES: dict[tuple, Any] = {}


def create(capability: str, spec: BackendSpec) -> Any:
    """The backend instance for a spec, created once per process (models load once per worker)."""
    import json

    cache_key = (capability, spec.name, spec.weights, json.dumps(spec.config, sort_keys=True))
    if cache_key in _INSTANCES:
        return _INSTANCES[cache_key]
    entries = available(capability)
    if spec.name not in entries:
        raise BackendError(
            f"{spec.field_name or 'backends.' + capability}.name: unknown {capability} backend "
            f"{spec.name!r}; known: {', '.join(sorted(entries))}"
        )
    entry = entries[spec.name]
    _check_weights(spec, entry, capability)
    try:
        inst = entry.factory(spec.weights, **spec.config)
    except TypeError as e:
        raise BackendError(f"backends.{capability}.config: {e}") from e
    _INSTANCES[cache_key] = inst
    return inst
