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


def test_the_stability_check_finishes_its_masks_as_the_segment_stage_did():
    """Re-segmented in an identical neighbour, the masks are the stored ones only when the check
    finishes them as the segment stage did (see-through pixels and a handle's hole left out): a
    right sample's check must not count the stage's own finishing as instability."""
    import cv2

    from egomine.backends.segment.classical import ClassicalSegmenter
    from egomine.engine.context import Params
    from egomine.engine.stage import discover
    from egomine.mining.parts import finish_parts, finish_settings, segment_parts
    from egomine.mining.precontact import homography_config
    from egomine.quality.evidence import mask_stability
    from egomine.types import FrameDetections

    rng = np.random.default_rng(5)
    texture = cv2.resize(rng.integers(60, 200, (64, 114, 3)).astype(np.uint8), (456, 256), interpolation=cv2.INTER_NEAREST)
    img = cv2.GaussianBlur(texture, (0, 0), 1.0)  # a textured table: features for the homography
    img[60:180, 140:320] = (110, 140, 120)  # the plain patch the mug stands on
    cv2.circle(img, (200, 120), 28, (40, 40, 60), -1)
    cv2.circle(img, (200, 120), 30, (200, 220, 230), 5)
    cv2.circle(img, (242, 120), 11, (200, 220, 230), 4)  # the handle's loop, the patch seen through it
    img = cv2.GaussianBlur(img, (0, 0), 1.5)  # blurred edges: the see-through test has pixels to drop
    box, grasp, func = (168.0, 88.0, 255.0, 152.0), np.array([[253.0, 120.0], [249.0, 129.0]]), np.array([[200.0, 120.0]])
    specs = discover()
    settings = finish_settings(specs["segment"].params)
    assert settings["graspable_hole_tau"] > 0 and settings["drop_see_through"]
    seg = ClassicalSegmenter()
    _, _, g, f = segment_parts(seg, img, grasp, func, box)
    stored = finish_parts(img, g, f, **settings)
    frames = {40: FrameDetections(40), 37: FrameDetections(37)}
    cfg = homography_config(Params(specs["precontact"].params))

    def stability(finish):
        return mask_stability(lambda f: img.copy(), frames, 40, box, stored, grasp, func, seg, cfg, 1,
                              offsets=(-3,), finish=finish)

    same, unfinished = stability(settings), stability(None)
    assert same["neighbours_used"] == 1 and same["graspable_iou"] == 1.0 and same["functional_iou"] == 1.0
    assert min(unfinished["graspable_iou"], unfinished["functional_iou"]) < 0.99  # the pixels the stage dropped
    assert finish_settings({}, {"parts": "along"}) == {"drop_see_through": False, "colour_clusters": 3, "surround_px": 6,
                                            "graspable_hole_tau": 0.0, "axis_width_weight": 0.0,
                                            "fill_functional_holes": False,
                                            "body_exclude_px": 0.0, "min_part_px": 0}  # a record from before: as it was made
    # A neighbour whose homography precontact stored is used as it is: no features computed there.
    import egomine.quality.evidence as evidence

    def no_features(*a, **k):
        raise AssertionError("a known neighbour needs no fresh homography")

    real, evidence.masked_homography = evidence.masked_homography, no_features
    try:
        known = mask_stability(lambda f: img.copy(), frames, 40, box, stored, grasp, func, seg, cfg, 1,
                               offsets=(-3,), finish=settings, known={37: np.eye(3)})
    finally:
        evidence.masked_homography = real
    assert known["neighbours"] == {"37": "ok"} and known["graspable_iou"] == 1.0
