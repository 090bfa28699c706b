"""GAT export: the layout Aff-Grasp's ``affordance-learning/data/ego_video_data.py`` reads.

::

    ag_dataset/                                the data root: python train.py --data_root OUT/ag_dataset
      ego_train/<noun>-<id>-img.jpg            the crop (the shard's JPEG bytes, unchanged)
      ego_train/<noun>-<id>-label.png          0 background, 128 graspable, 255 functional
      <noun>-<id>-label.png                    copy: TrainData checks the label at data_root/
      depth/<noun>-<id>-img_graydepth.png      8-bit gray depth (read at data_root/depth/)
      Affordance_Evaluation_Dataset/JPEGImages/<noun>_<id'>.jpg
      Affordance_Evaluation_Dataset/depth/depth_gray/<noun>_<id'>_graydepth.png
      Affordance_Evaluation_Dataset/SegmentationClassNpy/<noun>_<id'>.npy   uint8 class indices
    depth/<noun>-<id>-img_graydepth.png        copy: TrainData checks depth at dirname(data_root)/depth/

Facts from the loader: ``TrainData`` lists ``*-img.jpg`` in ``ego_train`` and keeps those whose
depth exists at ``dirname(data_root)/depth`` and label at ``data_root/`` (it then reads them from
``data_root/depth`` and ``data_root/ego_train``, hence the two copies, so the root works with or
without a trailing slash); the noun is the name up to the first ``_`` and then the first ``-``, and
255 becomes the affordance whose ``AFF2OBJ_dict`` list holds that noun (:data:`GAT_NOUN_AFFORDANCE`).
A train sample whose noun is not there, or is there with another affordance than the sample's
(egomine's shovel scoops, GAT's supports), would be mislabelled or crash the one-hot, so it is left
out and listed in export.json ``skipped``. ``TestData`` reads ``<noun>_<id'>`` names (``id'`` is the
sample id with ``_`` as ``-``, so ``rsplit('_', 1)[0]`` is the noun) and class indices over
:data:`AFFORDANCE_CLASSES` (GAT's ``['bg'] + AFF_LIST``). Depth gray is 255 nearest, 0 farthest
(``255 - depth16 / 257``), as Depth Anything's grayscale output, which the release's
``_graydepth`` names follow (an assumption: the release does not say). Samples without depth are
left out (both loaders need it).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from egomine.export.common import (
    ExportSummary,
    StagedExport,
    affordance_masks,
    class_map,
    materialise,
    npy_bytes,
    safe_name,
)
from egomine.export.split import Split
from egomine.shards.sample import Sample, encode_png

# Affordance classes of GAT's evaluation layout (['bg'] + AFF_LIST of Aff-Grasp's loader); index 0 is background.
AFFORDANCE_CLASSES: tuple[str, ...] = (
    "background", "grasp", "cut", "scoop", "pound", "support", "screw", "contain", "stick",
)

GRASP = "grasp"
GRASP_VALUE = 128
FUNCTIONAL_VALUE = 255
ROOT = "ag_dataset"
EVAL = f"{ROOT}/Affordance_Evaluation_Dataset"
# AFF2OBJ_dict of ego_video_data.py, inverted: the affordance GAT gives a noun's 255 pixels.
GAT_NOUN_AFFORDANCE: dict[str, str] = {
    "knife": "cut", "scissors": "cut", "spoon": "scoop", "ladle": "scoop", "fork": "stick",
    "hammer": "pound", "spatula": "support", "shovel": "support", "trowel": "support",
    "screwdriver": "screw", "pan": "contain", "cup": "contain",
}


def gat_label(sample: Sample) -> np.ndarray:
    """GAT's two-part label: 128 on the grasp mask, 255 on every other (functional) affordance."""
    out = np.zeros(sample.label().shape, np.uint8)
    for name, mask in affordance_masks(sample).items():
        out[mask] = GRASP_VALUE if name == GRASP else FUNCTIONAL_VALUE
    return out


def gat_gray_depth(depth16: np.ndarray) -> np.ndarray:
    """8-bit gray depth, 255 nearest: ``255 - round(depth16 / 257)`` (egomine stores 65535 farthest)."""
    return (255 - np.round(depth16.astype(np.float32) / 257.0)).astype(np.uint8)


def train_noun_problem(sample: Sample) -> str | None:
    """Why GAT's TrainData would mislabel the sample (None: it labels it right)."""
    noun = str(sample.meta.get("noun") or "")
    functional = [a for a in sample.affordances if a != GRASP]
    if noun not in GAT_NOUN_AFFORDANCE:
        return f"noun {noun!r} is not in GAT's AFF2OBJ_dict"
    if any(a != GAT_NOUN_AFFORDANCE[noun] for a in functional):
        return f"GAT labels {noun} {GAT_NOUN_AFFORDANCE[noun]!r}, the sample is {functional}"
    return None


def export_gat(samples: Iterable[Sample], out_dir: Path, *, provenance: dict[str, Any],
               split: Split | None = None, overwrite: bool = False) -> ExportSummary:
    """Write the GAT layout under ``out_dir`` (see the module doc)."""
    samples, split = materialise(samples, split)
    counts = {"train": 0, "eval": 0, "no_depth": 0, "train_noun_skipped": 0}
    skipped: dict[str, str] = {}
    with StagedExport(out_dir, "gat", overwrite) as st:
        for sub in (f"{ROOT}/ego_train", f"{ROOT}/depth", "depth", f"{EVAL}/JPEGImages",
                    f"{EVAL}/depth/depth_gray", f"{EVAL}/SegmentationClassNpy"):
            st.mkdir(sub)
        for s in samples:
            sid, depth = s.sample_id, s.depth()
            if depth is None:
                skipped[sid] = "no depth"
                counts["no_depth"] += 1
                continue
            noun = str(s.meta.get("noun") or "")
            gray = encode_png(gat_gray_depth(depth))
            if split.is_test(sid):
                classes = class_map(s, AFFORDANCE_CLASSES)
                name = f"{safe_name(noun)}_{sid.replace('_', '-')}"
                files = {f"{EVAL}/JPEGImages/{name}.jpg": s.image_jpeg,
                         f"{EVAL}/depth/depth_gray/{name}_graydepth.png": gray,
                         f"{EVAL}/SegmentationClassNpy/{name}.npy": npy_bytes(classes)}
                part = "test"
                counts["eval"] += 1
            else:
                problem = train_noun_problem(s)
                if problem is not None:
                    skipped[sid] = problem
                    counts["train_noun_skipped"] += 1
                    continue
                class_map(s, AFFORDANCE_CLASSES)  # unknown affordance names are an error here too
                name, label = f"{noun}-{sid}", encode_png(gat_label(s))
                files = {f"{ROOT}/ego_train/{name}-img.jpg": s.image_jpeg,
                         f"{ROOT}/ego_train/{name}-label.png": label, f"{ROOT}/{name}-label.png": label,
                         f"{ROOT}/depth/{name}-img_graydepth.png": gray, f"depth/{name}-img_graydepth.png": gray}
                part = "train"
                counts["train"] += 1
            st.add(s)
            for rel, data in files.items():
                st.write(rel, data)
            st.record(sid, part, list(files))
        params = {"label_values": {"background": 0, "graspable": GRASP_VALUE, "functional": FUNCTIONAL_VALUE},
                  "depth_gray": "255 nearest, 0 farthest"}
        extra = {"split": split.to_json(), "classes": list(AFFORDANCE_CLASSES), "skipped": skipped,
                 "command": f"python train.py --data_root EXPORT_DIR/{ROOT}  (test.py: same --data_root)"}
        return st.commit(provenance, params, counts, extra)
