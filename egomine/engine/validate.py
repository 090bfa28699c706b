"""Checks of a manifest's stage configuration before any work (``egomine run`` and ``egomine check``)."""

from __future__ import annotations

import inspect
from typing import Any

from egomine.backends import registry
from egomine.backends.registry import BackendError
from egomine.engine.context import RunContext
from egomine.errors import ManifestError


def validate_stage_config(run: RunContext) -> None:
    """Every ``stages.<name>.<param>`` of the manifest names a real stage and parameter of the right
    type, and every backend can be created: checked before any work, not after an hour of it."""
    for name in run.manifest.stages:
        if name not in run.specs:
            raise ManifestError(f"stages.{name}", f"unknown stage; known: {', '.join(sorted(run.specs))}",
                                run.manifest.path)
    for name in run.specs:
        run.params(name)  # types and ranges (egomine.engine.params)
        try:
            run.backend_identities(name)
            for cap in run.specs[name].backends:
                check_backend_config(cap, run.backend_spec(name, cap))
        except BackendError as e:
            if run.manifest.path is None:
                raise
            raise BackendError(f"{run.manifest.path}: {e}") from None  # the file as well as the field


def check_backend_config(capability: str, spec: Any) -> None:
    """A backend's ``config`` is refused before any work: a backend without weights (the classical
    ones, cheap) is created; a learned one's factory signature is bound (no model is loaded)."""
    entry = registry.available(capability)[spec.name]
    if not entry.needs_weights:
        registry.create(capability, spec)
        return
    sig = inspect.signature(entry.factory)
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in sig.parameters.values()):
        return
    try:
        sig.bind(spec.weights, **spec.config)
    except TypeError as e:
        raise BackendError(f"backends.{capability}.config: {e}") from None
