"""LOCATE export: AGD20K's layout as LOCATE's ``data/datatrain.py`` and ``data/datatest.py`` read it.

::

    Seen/trainset/exocentric/<aff>/<object>/<id>.jpg   the contact-frame crop (hand on the tool)
    Seen/trainset/egocentric/<aff>/<object>/<id>.jpg   the pre-contact crop
    Seen/testset/egocentric/<aff>/                     one folder for EVERY affordance of the list
    Seen/testset/egocentric/<aff>/<object>/<id>.jpg    (TestData lists each of them)
    Seen/testset/GT/<aff>/<object>/<id>.png            heatmap of the mined mask (egomine.export.agd)
    affordances.json                                   the list LOCATE's aff_list must be

Run: ``python train.py --data_root OUT --divide Seen`` after the edit in export.json's
``trainer_edit`` (none with ``vocab="agd20k"``). A sample is listed under every affordance whose
mask is non-empty; train samples without a ``contact_jpeg`` get no exocentric image. The split is
recorded in export.json; no image is in both sets.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from egomine.errors import EgomineError
from egomine.export.agd import (
    DIVIDE,
    HEATMAP_SIGMA_FRACTION,
    affordance_list,
    mapped_masks,
    object_name,
    trainer_edit,
    write_test_item,
)
from egomine.export.common import ExportSummary, StagedExport, materialise, safe_name, write_json
from egomine.export.split import Split
from egomine.shards.sample import Sample, image_format

CONTACT = "contact_jpeg"


def export_locate(samples: Iterable[Sample], out_dir: Path, *, provenance: dict[str, Any],
                  split: Split | None = None, vocab: str = "egomine", overwrite: bool = False) -> ExportSummary:
    """Write the LOCATE layout under ``out_dir`` (see the module doc)."""
    names = affordance_list(vocab)
    samples, split = materialise(samples, split)
    counts = {"train": 0, "test": 0, "exocentric": 0, "no_contact": 0, "no_mask": 0}
    unmapped: Counter = Counter()
    root = f"{DIVIDE}"
    with StagedExport(out_dir, "locate", overwrite) as st:
        for sub in ("trainset/exocentric", "trainset/egocentric", "testset/GT"):
            st.mkdir(f"{root}/{sub}")
        for aff in names:
            st.mkdir(f"{root}/testset/egocentric/{safe_name(aff)}")
        for s in samples:
            masks = mapped_masks(s, vocab, unmapped)
            if not masks:
                counts["no_mask"] += 1
                continue
            sid = st.add(s).sample_id
            if split.is_test(sid):
                st.record(sid, "test", write_test_item(st, f"{root}/testset", s, masks))
                counts["test"] += 1
                continue
            contact = s.attachments.get(CONTACT)
            if contact is not None and image_format(contact) != "jpeg":
                raise EgomineError(f"sample {sid}: {CONTACT} is not a JPEG")
            files = []
            for aff in sorted(masks):
                rel = f"{safe_name(aff)}/{object_name(s)}/{sid}.jpg"
                st.write(f"{root}/trainset/egocentric/{rel}", s.image_jpeg)
                files.append(f"{root}/trainset/egocentric/{rel}")
                if contact is not None:
                    st.write(f"{root}/trainset/exocentric/{rel}", contact)
                    files.append(f"{root}/trainset/exocentric/{rel}")
            st.record(sid, "train", files)
            counts["train"] += 1
            counts["exocentric" if contact is not None else "no_contact"] += 1
        write_json(st, "affordances.json", list(names))
        params = {"vocab": vocab, "divide": DIVIDE, "heatmap_sigma_fraction": HEATMAP_SIGMA_FRACTION}
        extra = {"split": split.to_json(), "affordances": list(names), "unmapped_affordances": dict(unmapped),
                 "trainer_edit": trainer_edit("locate", vocab),
                 "command": f"python train.py --data_root EXPORT_DIR --divide {DIVIDE}"}
        return st.commit(provenance, params, counts, extra)
