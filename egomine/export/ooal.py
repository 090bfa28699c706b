"""OOAL export: the layout OOAL's ``data/agd20k_ego.py`` reads (``divide="Seen"``).

::

    one-shot-seen/<noun>.jpg          one TRAIN image per object category: its highest-quality
                                      train sample (ties: smallest sample id)
    one-shot-seen/<noun>.npy          uint8 A x H x W, 255 inside the affordance's mask, 0 elsewhere,
                                      A = len(affordances.json) (OOAL trains BCE on npy / 255)
    Seen/testset/egocentric/<aff>/<noun>/<id>.jpg   the test split (egomine.export.agd)
    Seen/testset/GT/<aff>/<noun>/<id>.png
    affordances.json                  the list SEEN_AFF must be (the maps' first axis)

Run: ``python -O train.py --data_root OUT --divide Seen`` after the edit in export.json's
``trainer_edit``. ``-O`` because ``TrainData`` asserts exactly 50 one-shot images (AGD20K's 50
seen objects); an export has one per mined noun. Delete a ``Seen_gt.t7`` left in the working
folder by another data set: OOAL caches the test GT there and does not notice a new one. One-shot
images come from the train side of the split only, so none is a test image.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from egomine.errors import EgomineError
from egomine.export.agd import DIVIDE, affordance_list, mapped_masks, trainer_edit, write_test_item
from egomine.export.common import ExportSummary, StagedExport, materialise, npy_bytes, safe_name, write_json
from egomine.export.split import Split
from egomine.shards.sample import Sample

ONE_SHOT = f"one-shot-{DIVIDE.lower()}"


def affordance_stack(masks: dict[str, np.ndarray], names: tuple[str, ...], shape: tuple[int, int]) -> np.ndarray:
    """uint8 A x H x W maps over ``names`` (255 inside each mask)."""
    out = np.zeros((len(names), *shape), np.uint8)
    for name, mask in masks.items():
        out[names.index(name)][mask] = 255
    return out


def export_ooal(samples: Iterable[Sample], out_dir: Path, *, provenance: dict[str, Any],
                split: Split | None = None, vocab: str = "egomine", overwrite: bool = False) -> ExportSummary:
    """Write the OOAL layout under ``out_dir`` (see the module doc)."""
    names = affordance_list(vocab)
    samples, split = materialise(samples, split)
    best: dict[str, tuple[Sample, dict[str, np.ndarray]]] = {}
    unmapped: Counter = Counter()
    counts = {"objects": 0, "test": 0, "train_considered": 0, "no_mask": 0}
    with StagedExport(out_dir, "ooal", overwrite) as st:
        seen: set[str] = set()
        for s in samples:
            if s.sample_id in seen:
                raise EgomineError(f"sample {s.sample_id!r} given twice")
            seen.add(s.sample_id)
            masks = mapped_masks(s, vocab, unmapped)
            if not masks:
                counts["no_mask"] += 1
                continue
            if split.is_test(s.sample_id):
                st.record(st.add(s).sample_id, "test", write_test_item(st, f"{DIVIDE}/testset", s, masks))
                counts["test"] += 1
                continue
            counts["train_considered"] += 1
            noun = s.meta.get("noun")
            if not isinstance(noun, str) or not noun:
                raise EgomineError(f"sample {s.sample_id}: meta has no noun")
            cur = best.get(noun)
            if cur is None or (-_quality(s), s.sample_id) < (-_quality(cur[0]), cur[0].sample_id):
                best[noun] = (s, masks)
        chosen: dict[str, str] = {}
        for noun in sorted(best):
            s, masks = best[noun]
            name = safe_name(noun)
            files = [f"{ONE_SHOT}/{name}.jpg", f"{ONE_SHOT}/{name}.npy"]
            st.write(files[0], st.add(s).image_jpeg)
            st.write(files[1], npy_bytes(affordance_stack(masks, names, s.label().shape)))
            st.record(s.sample_id, "one-shot", files)
            chosen[name] = s.sample_id
        counts["objects"] = len(chosen)
        st.mkdir(f"{DIVIDE}/testset/egocentric")
        st.mkdir(f"{DIVIDE}/testset/GT")
        write_json(st, "affordances.json", list(names))
        extra = {"split": split.to_json(), "objects": chosen, "affordances": list(names),
                 "unmapped_affordances": dict(unmapped), "trainer_edit": trainer_edit("ooal", vocab),
                 "command": f"python -O train.py --data_root EXPORT_DIR --divide {DIVIDE}"}
        params = {"vocab": vocab, "divide": DIVIDE, "selection": "highest quality train sample per noun, ties by id"}
        return st.commit(provenance, params, counts, extra)


def _quality(s: Sample) -> float:
    return float(s.meta.get("quality", 0.0))
