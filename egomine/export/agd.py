"""What the OOAL and LOCATE exports share: AGD20K's vocabulary, GT heatmaps, the test layout.

Both trainers read AGD20K's test layout (``<divide>/testset/egocentric/<affordance>/<object>/<img>.jpg``
with ``<divide>/testset/GT/<affordance>/<object>/<img>.png``) and index their affordance list by the
``<affordance>`` folder name. Facts from the published loaders: OOAL ``data/agd20k_ego.py``
(``SEEN_AFF``), LOCATE ``data/datatrain.py`` / ``data/datatest.py`` (``self.aff_list`` of the
``divide == "Seen"`` branch); the two lists are the same 36 names in the same order.

Vocabularies: ``egomine`` writes egomine's own affordance names (the trainer's list is replaced by
the export's ``affordances.json``); ``agd20k`` writes AGD20K's names where a faithful one exists
(:data:`TO_AGD20K`) and drops, and reports, the masks of the others.

Heatmaps (AGD20K's GT are blurred fixation maps): the binary mask blurred with a Gaussian of sigma
= ``HEATMAP_SIGMA_FRACTION`` x the crop's longer side, scaled so its maximum is 255 (uint8 PNG).
"""

from __future__ import annotations

from collections import Counter

import cv2
import numpy as np

from egomine.errors import EgomineError
from egomine.export.common import StagedExport, affordance_masks, safe_name
from egomine.shards.sample import Sample, encode_png
from egomine.vocab import AFFORDANCES

AGD20K_SEEN: tuple[str, ...] = (
    "beat", "boxing", "brush_with", "carry", "catch", "cut", "cut_with", "drag", "drink_with", "eat",
    "hit", "hold", "jump", "kick", "lie_on", "lift", "look_out", "open", "pack", "peel", "pick_up",
    "pour", "push", "ride", "sip", "sit_on", "stick", "stir", "swing", "take_photo", "talk_on",
    "text_on", "throw", "type_on", "wash", "write",
)
# egomine name -> AGD20K name, only where AGD20K's name means the same part of a tool: the part a
# hand holds; the part that cuts (AGD20K's "cut" is the thing being cut); a fork's tines; a
# hammer's head. scoop, support, screw and contain have no faithful AGD20K name.
TO_AGD20K: dict[str, str] = {"grasp": "hold", "cut": "cut_with", "stick": "stick", "pound": "hit"}
VOCABS = ("egomine", "agd20k")
HEATMAP_SIGMA_FRACTION = 0.03
DIVIDE = "Seen"


def affordance_list(vocab: str) -> tuple[str, ...]:
    """The trainer-side affordance list of a vocabulary (the order of OOAL's maps)."""
    if vocab == "egomine":
        return AFFORDANCES
    if vocab == "agd20k":
        return AGD20K_SEEN
    raise EgomineError(f"vocabulary {vocab!r}: choose one of {', '.join(VOCABS)}")


def mapped_masks(sample: Sample, vocab: str, unmapped: Counter) -> dict[str, np.ndarray]:
    """Non-empty masks of the sample under the vocabulary's names; unmappable names are counted."""
    out: dict[str, np.ndarray] = {}
    for name, mask in affordance_masks(sample).items():
        if name not in AFFORDANCES:
            raise EgomineError(f"sample {sample.sample_id}: affordance {name!r} is not one of {list(AFFORDANCES)}")
        target = name if vocab == "egomine" else TO_AGD20K.get(name)
        if target is None:
            unmapped[name] += 1
            continue
        if mask.any():
            out[target] = out[target] | mask if target in out else mask
    return out


def heatmap(mask: np.ndarray, sigma_fraction: float = HEATMAP_SIGMA_FRACTION) -> np.ndarray:
    """uint8 heatmap of a boolean mask (see the module doc); all zero for an empty mask."""
    sigma = max(1.0, sigma_fraction * max(mask.shape))
    blurred = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), sigmaX=sigma, sigmaY=sigma,
                               borderType=cv2.BORDER_REPLICATE)
    peak = float(blurred.max())
    if peak <= 0:
        return np.zeros(mask.shape, np.uint8)
    return np.round(blurred * (255.0 / peak)).astype(np.uint8)


def object_name(sample: Sample) -> str:
    return safe_name(str(sample.meta.get("noun") or ""))


def write_test_item(st: StagedExport, root: str, sample: Sample, masks: dict[str, np.ndarray]) -> list[str]:
    """The sample's crop and GT heatmap under every affordance it has, in AGD20K's test layout."""
    files = []
    for aff, mask in sorted(masks.items()):
        rel = f"{safe_name(aff)}/{object_name(sample)}/{sample.sample_id}"
        for path, data in ((f"{root}/egocentric/{rel}.jpg", sample.image_jpeg),
                           (f"{root}/GT/{rel}.png", encode_png(heatmap(mask)))):
            st.write(path, data)
            files.append(path)
    return files


def trainer_edit(trainer: str, vocab: str) -> str:
    """The one change the trainer needs to read the export (or that it needs none)."""
    if vocab == "agd20k":
        return "none: the export uses AGD20K's own affordance names and order"
    where = {"ooal": "SEEN_AFF in data/agd20k_ego.py",
             "locate": 'self.aff_list of the divide == "Seen" branch in data/datatrain.py and in data/datatest.py'}
    return f"replace {where[trainer]} with the list in affordances.json"
