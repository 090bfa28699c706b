"""The stage contract, stage discovery and DAG resolution.

A stage is a module in the ``stages`` package that declares::

    NAME = "contact"            # unique
    VERSION = 1                 # bump when the code's output changes for the same inputs
    INPUTS = ("detect",)        # upstream stages whose results it reads
    OPTIONAL_INPUTS = ()        # of those, the ones whose skip does not block this stage
    PARAMS = {"window_frames": 30}   # defaults; units in the names or the docstring
    BACKENDS = ("segment",)     # capabilities it uses (optional)
    SCOPE = "item"              # or "dataset": runs once per manifest and yields the items
    def run(ctx) -> Outcome     # one item (or the dataset)

and optionally ``finalize(run_ctx, items)`` called after all items of a run finished it.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

_REQUIRED = ("NAME", "VERSION", "INPUTS", "PARAMS", "run")


@dataclass(frozen=True)
class StageSpec:
    name: str
    version: int
    inputs: tuple[str, ...]
    optional: tuple[str, ...]
    params: dict[str, Any]
    backends: tuple[str, ...]
    scope: str
    run: Callable[..., Any]
    finalize: Callable[..., Any] | None
    module: ModuleType = field(repr=False, compare=False)
    doc: str = ""


def spec_from_module(mod: ModuleType) -> StageSpec:
    missing = [a for a in _REQUIRED if not hasattr(mod, a)]
    if missing:
        raise TypeError(f"stage module {mod.__name__} lacks {', '.join(missing)}")
    scope = getattr(mod, "SCOPE", "item")
    if scope not in ("item", "dataset"):
        raise TypeError(f"stage {mod.NAME}: SCOPE must be 'item' or 'dataset'")
    return StageSpec(
        name=mod.NAME,
        version=int(mod.VERSION),
        inputs=tuple(mod.INPUTS),
        optional=tuple(getattr(mod, "OPTIONAL_INPUTS", ())),
        params=dict(mod.PARAMS),
        backends=tuple(getattr(mod, "BACKENDS", ())),
        scope=scope,
        run=mod.run,
        finalize=getattr(mod, "finalize", None),
        module=mod,
        doc=(mod.__doc__ or "").strip().splitlines()[0] if mod.__doc__ else "",
    )


_CACHE: dict[str, dict[str, StageSpec]] = {}


def discover(package: str = "stages") -> dict[str, StageSpec]:
    """All stages of a package by name, validated as a DAG."""
    if package in _CACHE:
        return _CACHE[package]
    pkg = importlib.import_module(package)
    specs: dict[str, StageSpec] = {}
    for info in sorted(pkgutil.iter_modules(pkg.__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"{package}.{info.name}")
        if not hasattr(mod, "NAME"):
            continue
        spec = spec_from_module(mod)
        if spec.name in specs:
            raise TypeError(f"two stages named {spec.name!r}")
        specs[spec.name] = spec
    topological_order(specs)  # raises on unknown inputs or cycles
    _CACHE[package] = specs
    return specs


def topological_order(specs: dict[str, StageSpec], targets: list[str] | None = None) -> list[str]:
    """Stages needed for ``targets`` (all when None), each after its inputs; name order breaks ties."""
    order: list[str] = []
    state: dict[str, int] = {}

    def visit(name: str, chain: tuple[str, ...]) -> None:
        if name not in specs:
            via = f" (needed by {chain[-1]})" if chain else ""
            raise KeyError(f"unknown stage {name!r}{via}; known: {', '.join(sorted(specs))}")
        if state.get(name) == 2:
            return
        if state.get(name) == 1:
            raise ValueError(f"stage cycle: {' -> '.join(chain + (name,))}")
        state[name] = 1
        for dep in specs[name].inputs:
            visit(dep, chain + (name,))
        state[name] = 2
        order.append(name)

    for name in targets if targets is not None else sorted(specs):
        visit(name, ())
    return order


def dataset_stages(specs: dict[str, StageSpec]) -> list[str]:
    """The dataset-scope stages (a pipeline has exactly one: it yields the items), by name."""
    return [s for s in sorted(specs) if specs[s].scope == "dataset"]


def item_order(specs: dict[str, StageSpec], targets: list[str] | None = None) -> list[str]:
    """The item-scope stages needed for ``targets`` (all when None), in DAG order."""
    return [n for n in topological_order(specs, targets) if specs[n].scope == "item"]
