"""LOCATE export in the AGD20K layout (weakly supervised affordance grounding).

::

    trainset/exocentric/{affordance}/{object}/<id>.jpg   the contact-frame crop (hand on the tool)
    trainset/egocentric/{affordance}/{object}/<id>.jpg   the pre-contact crop
    testset/egocentric/{affordance}/{object}/<id>.jpg
    testset/GT/{affordance}/{object}/<id>.png            heatmap from the mined mask

A sample is listed under every affordance whose mask is non-empty. Samples whose id hash falls
below ``eval_fraction`` go to the testset, the others to the trainset; a training sample without
a ``contact_jpeg`` attachment gets no exocentric image (counted as ``no_contact``).

Heatmaps (AGD20K's GT are Gaussian-blurred keypoints): the binary mask blurred with a Gaussian of
sigma = ``HEATMAP_SIGMA_FRACTION`` x the crop's longer side (kernel size from OpenCV's 3-sigma rule),
then scaled so its maximum is 255.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from egomine.errors import EgomineError
from egomine.export.common import ExportSummary, StagedExport, affordance_masks, in_eval, safe_name
from egomine.shards.sample import Sample, encode_png, image_format

HEATMAP_SIGMA_FRACTION = 0.03
CONTACT = "contact_jpeg"


def heatmap(mask: np.ndarray, sigma_fraction: float = HEATMAP_SIGMA_FRACTION) -> np.ndarray:
    """uint8 heatmap of a boolean mask (see the module doc); all zero for an empty mask."""
    sigma = max(1.0, sigma_fraction * max(mask.shape))
    blurred = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), sigmaX=sigma, sigmaY=sigma,
                               borderType=cv2.BORDER_REPLICATE)
    peak = float(blurred.max())
    if peak <= 0:
        return np.zeros(mask.shape, np.uint8)
    return np.round(blurred * (255.0 / peak)).astype(np.uint8)


def export_locate(samples: Iterable[Sample], out_dir: Path, *, eval_fraction: float = 0.2,
                  provenance: dict[str, Any], overwrite: bool = False) -> ExportSummary:
    """Write the AGD20K-style LOCATE layout under ``out_dir`` (see the module doc)."""
    if not 0.0 <= eval_fraction <= 1.0:
        raise ValueError(f"eval_fraction must be in [0, 1], got {eval_fraction}")
    counts = {"train": 0, "test": 0, "exocentric": 0, "no_contact": 0, "no_mask": 0}
    with StagedExport(out_dir, "locate", overwrite) as st:
        for s in samples:
            sid = st.add(s).sample_id
            obj = safe_name(str(s.meta.get("noun") or ""))
            masks = {a: m for a, m in affordance_masks(s).items() if m.any()}
            if not masks:
                counts["no_mask"] += 1
                continue
            test = in_eval(sid, eval_fraction)
            contact = s.attachments.get(CONTACT)
            if contact is not None and image_format(contact) != "jpeg":
                raise EgomineError(f"sample {sid}: {CONTACT} is not a JPEG")
            for aff, mask in sorted(masks.items()):
                rel = f"{safe_name(aff)}/{obj}/{sid}"
                if test:
                    st.write(f"testset/egocentric/{rel}.jpg", s.image_jpeg)
                    st.write(f"testset/GT/{rel}.png", encode_png(heatmap(mask)))
                else:
                    st.write(f"trainset/egocentric/{rel}.jpg", s.image_jpeg)
                    if contact is not None:
                        st.write(f"trainset/exocentric/{rel}.jpg", contact)
            if test:
                counts["test"] += 1
            else:
                counts["train"] += 1
                counts["exocentric" if contact is not None else "no_contact"] += 1
        params = {"eval_fraction": eval_fraction, "heatmap_sigma_fraction": HEATMAP_SIGMA_FRACTION}
        return st.commit(provenance, params, counts)
