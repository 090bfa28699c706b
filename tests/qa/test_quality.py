"""Quality ranks samples whose stored evidence was corrupted below the clean ones."""

from __future__ import annotations

import shutil

import numpy as np

from egomine.engine import runner
from egomine.engine.results import item_results, manifest_items
from egomine.engine.store import ResultRecord
from egomine.geometry.masks import mask_to_png, png_to_mask
from egomine.quality import factors, quality
from tests.conftest import make_manifest


def _qualities(m) -> dict[str, float]:
    run, items = manifest_items(m)
    out = {}
    for it in items:
        q = item_results(run, it).get("quality")
        if q is not None and q.ok:
            out[it.id] = q.data["quality"]
    return out


def _rewrite(run, rec: ResultRecord, data=None, blobs=None) -> None:
    """Replace a record's outputs under its own key: downstream keys stay, their inputs change."""
    outputs = dict(rec.outputs)
    if data is not None:
        outputs["data"] = run.store.put_json(data)
    for name, blob in (blobs or {}).items():
        outputs[name] = run.store.put_bytes(blob)
    run.store.write_record(ResultRecord(**{**rec.__dict__, "outputs": outputs}))


def test_corrupted_samples_rank_below_clean_ones(mined, tmp_path):
    clean = _qualities(mined)
    assert len(clean) >= 3 and all(0.0 <= q <= 1.0 for q in clean.values())
    # A copy of the store up to segment, with one item's homography and another's masks corrupted.
    m2 = make_manifest(mined.dataset_root, tmp_path / "store")
    shutil.copytree(mined.store_path, m2.store_path, dirs_exist_ok=True)
    shutil.rmtree(m2.store_path / "records" / "quality")
    run, items = manifest_items(m2)
    bad_h, bad_mask = items[0].id, items[1].id
    res = item_results(run, items[0])
    pre = dict(res["precontact"].data)
    shift = np.array([[1, 0, 14.0], [0, 1, -9.0], [0, 0, 1]])
    pre["H_contact_to_pre"] = (shift @ np.asarray(pre["H_contact_to_pre"])).tolist()
    _rewrite(run, res["precontact"].record, data=pre)
    seg = item_results(run, items[1])["segment"]
    shifted = {n: mask_to_png(np.roll(png_to_mask(seg.blob(n)), (10, 12), axis=(0, 1)))
               for n in ("graspable", "functional")}
    _rewrite(run, seg.record, blobs=shifted)
    runner.run_pipeline(m2, "quality", progress=False)
    corrupt = _qualities(m2)
    for bad in (bad_h, bad_mask):
        assert corrupt[bad] < clean[bad] - 0.1, (bad, corrupt[bad], clean[bad])
        assert corrupt[bad] < min(q for i, q in corrupt.items() if i not in (bad_h, bad_mask))
    # Items nobody touched score exactly as before (the check is deterministic).
    for i, q in corrupt.items():
        if i not in (bad_h, bad_mask):
            assert q == clean[i]


def test_quality_without_evidence_and_one_bad_factor():
    pre = {"n_inliers": 50, "inlier_ratio": 0.9, "reproj_error_px": 0.4, "chain_disagreement_px": 0.3,
           "box_match_iou": 0.95}
    seg = {"graspable_score": 0.9, "functional_score": 0.9}
    good = factors(pre, seg, {"method": "same_frame"}, {"points": 5})
    assert all(0.0 <= v <= 1.0 for v in good.values())
    weak = factors({**pre, "chain_disagreement_px": 12.0}, seg, {"method": "same_frame"}, {"points": 5})
    assert quality(weak) < quality(good) and 0.0 < quality(good) <= 1.0
    assert quality({}) == 0.0


def _evidence(m) -> dict[str, dict]:
    run, items = manifest_items(m)
    res = {it.id: item_results(run, it).get("quality") for it in items}
    return {i: q.data["evidence"] for i, q in res.items() if q is not None and q.ok}


def test_the_checks_use_the_homography_settings_precontact_ran_with(mined, tmp_path):
    """quality reads precontact's settings from its record (the parameters its key was built from),
    not from the manifest: here one record says a narrower region than the manifest's."""
    before = _evidence(mined)
    m2 = make_manifest(mined.dataset_root, tmp_path / "store")
    shutil.copytree(mined.store_path, m2.store_path, dirs_exist_ok=True)
    shutil.rmtree(m2.store_path / "records" / "quality")
    run, items = manifest_items(m2)
    item = next(it for it in items if it.id in before)
    pre = item_results(run, item)["precontact"].record
    params = {**pre.material["params"], "region_scale": 1.5}
    run.store.write_record(ResultRecord(**{**pre.__dict__, "material": {**pre.material, "params": params}}))
    runner.run_pipeline(m2, "quality", progress=False)
    after = _evidence(m2)
    assert set(after) == set(before)
    assert after[item.id]["photometric_ncc"] != before[item.id]["photometric_ncc"]
    assert all(after[i] == before[i] for i in after if i != item.id)


def test_an_object_mask_that_lost_its_handle_spans_less_of_its_box_and_scores_lower():
    from egomine.geometry.masks import mask_box_iou

    tool = np.zeros((100, 200), bool)
    for x in range(20, 180):  # a diagonal tool from corner to corner of its box
        tool[int(20 + 0.375 * (x - 20)) - 2:int(20 + 0.375 * (x - 20)) + 3, x] = True
    box = (20.0, 18.0, 179.0, 82.0)
    headless = tool.copy()
    headless[:, 100:] = False  # half the tool lost
    whole, half = mask_box_iou(tool, box), mask_box_iou(headless, box)
    assert whole > 0.9 and half < 0.5 and mask_box_iou(np.zeros_like(tool), box) == 0.0
    pre, seg = {"n_inliers": 50, "chain_disagreement_px": 0.3}, {"graspable_score": 0.8, "functional_score": 0.8}
    ev = {"stored_transfer_px": 0.5, "photometric_ncc": 0.9, "prompts_in_masks": 1.0, "graspable_iou": 0.9,
          "functional_iou": 0.9, "snap_distance_rel": 0.05}
    right = factors(pre, seg, {"method": "same_frame"}, {"points": 5}, {**ev, "object_box_span": whole})
    wrong = factors(pre, seg, {"method": "same_frame"}, {"points": 5}, {**ev, "object_box_span": half})
    assert wrong["mask_spans_box"] == 0.0 < right["mask_spans_box"]
    assert quality(wrong) < quality(right) - 0.03
