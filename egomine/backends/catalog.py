"""What backends exist, per capability, and whether the manifest's weights are where it says (``egomine models``)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from egomine.backends.registry import CAPABILITIES, BackendSpec, available


def _spec_fields(spec: Any) -> tuple[str | None, str | None]:
    """``(name, weights)`` of a BackendSpec or of a manifest mapping ``{name, weights, config}``."""
    if isinstance(spec, BackendSpec):
        return spec.name, spec.weights
    if isinstance(spec, Mapping):
        return spec.get("name"), spec.get("weights")
    if isinstance(spec, str):  # shorthand ``segment: grabcut``
        return spec, None
    return None, None


def list_backends(manifest_backends: Mapping[str, Any] | None = None) -> list[dict[str, Any]]:
    """One row per registered backend: capability, name, needs_weights, description, module, and for
    the one the manifest selects ``selected``, its ``weights`` and ``weights_exists``.

    A manifest entry naming a backend that is not registered gets a row with ``registered: False``
    so the listing shows the typo instead of hiding it.
    """
    chosen = {cap: _spec_fields(spec) for cap, spec in (manifest_backends or {}).items()}
    rows: list[dict[str, Any]] = []
    for cap in CAPABILITIES:
        entries = available(cap)
        sel_name, sel_weights = chosen.get(cap, (None, None))
        for name in sorted(entries):
            e = entries[name]
            row: dict[str, Any] = {
                "capability": cap,
                "name": name,
                "registered": True,
                "needs_weights": e.needs_weights,
                "description": e.description,
                "module": e.module,
                "selected": name == sel_name,
                "weights": None,
                "weights_exists": None,
            }
            if name == sel_name:
                row["weights"] = sel_weights
                row["weights_exists"] = bool(sel_weights) and Path(sel_weights).expanduser().exists()
            rows.append(row)
        if sel_name and sel_name not in entries:
            rows.append(
                {
                    "capability": cap,
                    "name": sel_name,
                    "registered": False,
                    "needs_weights": None,
                    "description": f"not a known {cap} backend",
                    "module": None,
                    "selected": True,
                    "weights": sel_weights,
                    "weights_exists": bool(sel_weights) and Path(sel_weights).expanduser().exists(),
                }
            )
    return rows
