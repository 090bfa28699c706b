"""OOAL export: one image per object category with its per-affordance maps (one-shot training).

::

    <noun>.jpg          the highest-quality sample of that noun (ties: smallest sample id)
    <noun>.npy          uint8 A x H x W, 255 inside the affordance's mask, 0 elsewhere
    affordances.json    the A affordance names, in the order of the .npy's first axis:
                        AFFORDANCE_CLASSES without background

Nouns become file names with ``safe_name`` (``board:chopping`` -> ``board_chopping``).
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from egomine.errors import EgomineError
from egomine.export import AFFORDANCE_CLASSES
from egomine.export.common import ExportSummary, StagedExport, class_map, npy_bytes, safe_name
from egomine.shards.sample import Sample

OOAL_AFFORDANCES: tuple[str, ...] = AFFORDANCE_CLASSES[1:]


def affordance_stack(sample: Sample) -> np.ndarray:
    """uint8 A x H x W maps over OOAL_AFFORDANCES."""
    classes = class_map(sample, AFFORDANCE_CLASSES)
    return np.stack([(classes == i + 1).astype(np.uint8) * 255 for i in range(len(OOAL_AFFORDANCES))])


def export_ooal(samples: Iterable[Sample], out_dir: Path, *, provenance: dict[str, Any],
                overwrite: bool = False) -> ExportSummary:
    """Write the OOAL layout under ``out_dir`` (see the module doc)."""
    best: dict[str, Sample] = {}
    with StagedExport(out_dir, "ooal", overwrite) as st:
        seen: set[str] = set()
        for s in samples:
            if s.sample_id in seen:
                raise EgomineError(f"sample {s.sample_id!r} given twice")
            seen.add(s.sample_id)
            noun = s.meta.get("noun")
            if not isinstance(noun, str) or not noun:
                raise EgomineError(f"sample {s.sample_id}: meta has no noun")
            cur = best.get(noun)
            if cur is None or (-_quality(s), s.sample_id) < (-_quality(cur), cur.sample_id):
                best[noun] = s
        chosen: dict[str, str] = {}
        for noun in sorted(best):
            s = st.add(best[noun])
            name = safe_name(noun)
            st.write(f"{name}.jpg", s.image_jpeg)
            st.write(f"{name}.npy", npy_bytes(affordance_stack(s)))
            chosen[name] = s.sample_id
        st.write("affordances.json", (json.dumps(list(OOAL_AFFORDANCES)) + "\n").encode("utf-8"))
        return st.commit(provenance, {"selection": "highest quality per noun, ties by sample id"},
                         {"objects": len(chosen), "considered": len(seen)}, {"objects": chosen, "affordances": list(OOAL_AFFORDANCES)})


def _quality(s: Sample) -> float:
    return float(s.meta.get("quality", 0.0))
