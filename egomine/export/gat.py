"""GAT export: training pairs and an evaluation split in the affordance-evaluation (AED) layout.

::

    train/<id>-img.jpg                       the crop (the shard's JPEG bytes, unchanged)
    train/<id>-label.png                     0 background, 128 graspable, 255 functional
    train/depth/<id>-img_graydepth.png       8-bit gray depth, when the sample has depth
    eval/JPEGImages/<id>.jpg
    eval/depth/depth_gray/<id>_graydepth.png
    eval/SegmentationClassNpy/<id>.npy       uint8 HxW indices into AFFORDANCE_CLASSES

A sample goes to eval when the hash of its id falls below ``eval_fraction``.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from egomine.export import AFFORDANCE_CLASSES
from egomine.export.common import (
    ExportSummary,
    StagedExport,
    affordance_masks,
    class_map,
    gray_depth,
    in_eval,
    npy_bytes,
)
from egomine.shards.sample import Sample, encode_png

GRASP = "grasp"
GRASP_VALUE = 128
FUNCTIONAL_VALUE = 255


def gat_label(sample: Sample) -> np.ndarray:
    """GAT's two-part label: 128 on the grasp mask, 255 on every other (functional) affordance."""
    masks = affordance_masks(sample)
    out = np.zeros(sample.label().shape, np.uint8)
    for name, mask in masks.items():
        out[mask] = GRASP_VALUE if name == GRASP else FUNCTIONAL_VALUE
    return out


def export_gat(samples: Iterable[Sample], out_dir: Path, *, eval_fraction: float = 0.2,
               provenance: dict[str, Any], overwrite: bool = False) -> ExportSummary:
    """Write the GAT layout under ``out_dir`` (see the module doc)."""
    if not 0.0 <= eval_fraction <= 1.0:
        raise ValueError(f"eval_fraction must be in [0, 1], got {eval_fraction}")
    counts = {"train": 0, "train_depth": 0, "eval": 0, "eval_depth": 0}
    with StagedExport(out_dir, "gat", overwrite) as st:
        for s in samples:
            sid = st.add(s).sample_id
            depth = gray_depth(s)
            if in_eval(sid, eval_fraction):
                st.write(f"eval/JPEGImages/{sid}.jpg", s.image_jpeg)
                st.write(f"eval/SegmentationClassNpy/{sid}.npy", npy_bytes(class_map(s, AFFORDANCE_CLASSES)))
                if depth is not None:
                    st.write(f"eval/depth/depth_gray/{sid}_graydepth.png", encode_png(depth))
                    counts["eval_depth"] += 1
                counts["eval"] += 1
            else:
                st.write(f"train/{sid}-img.jpg", s.image_jpeg)
                st.write(f"train/{sid}-label.png", encode_png(gat_label(s)))
                if depth is not None:
                    st.write(f"train/depth/{sid}-img_graydepth.png", encode_png(depth))
                    counts["train_depth"] += 1
                counts["train"] += 1
        params = {"eval_fraction": eval_fraction, "label_values": {"background": 0, "graspable": GRASP_VALUE,
                                                                  "functional": FUNCTIONAL_VALUE}}
        return st.commit(provenance, params, counts, {"classes": list(AFFORDANCE_CLASSES)})
