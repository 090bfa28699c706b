"""Accuracy of a mined store against the synthetic generator's ground truth.

Per interaction: is the pre-contact frame in the valid set, the homography error over the tool
box (px), are the grasp / functional points inside their true parts, the IoU of the mined masks
with the true parts, and whether the item reached a shard. Used by the benchmark and the tests.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from egomine.engine.results import item_results, manifest_items
from egomine.engine.stage import topological_order
from egomine.geometry.homography import homography_error_px
from egomine.geometry.masks import mask_iou, png_to_mask
from egomine.manifest import Manifest
from egomine.synth.truth import load_ground_truth


@dataclass
class ItemAccuracy:
    item: str
    shard: bool
    precontact_valid: bool | None = None
    homography_error_px: float | None = None
    grasp_inside: float | None = None  # fraction of grasp points inside the true graspable part
    functional_inside: bool | None = None
    graspable_iou: float | None = None
    functional_iou: float | None = None
    functional_path: str | None = None


@dataclass
class Accuracy:
    items: list[ItemAccuracy] = field(default_factory=list)
    skips: Counter = field(default_factory=Counter)
    seconds: dict[str, float] = field(default_factory=dict)

    def _vals(self, name: str) -> list[float]:
        return [float(getattr(i, name)) for i in self.items if getattr(i, name) is not None]

    def summary(self) -> dict[str, float]:
        n = max(1, len(self.items))

        def pct(name):
            v = self._vals(name)
            return 100.0 * float(np.mean(v)) if v else float("nan")

        def med(name):
            v = self._vals(name)
            return float(np.median(v)) if v else float("nan")

        return {
            "interactions": len(self.items),
            "precontact_valid_pct": 100.0 * sum(bool(i.precontact_valid) for i in self.items) / n,
            "homography_median_px": med("homography_error_px"),
            "grasp_inside_pct": pct("grasp_inside"),
            "functional_inside_pct": pct("functional_inside"),
            "graspable_iou_median": med("graspable_iou"),
            "functional_iou_median": med("functional_iou"),
            "yield_pct": 100.0 * sum(i.shard for i in self.items) / n,
        }


def evaluate_store(manifest: Manifest) -> Accuracy:
    """Compare every item's current results in the store with the ground truth."""
    run, items = manifest_items(manifest)
    truth = load_ground_truth(manifest.dataset_root)
    order = [n for n in topological_order(run.specs, ["shard"]) if run.specs[n].scope == "item"]
    acc = Accuracy()
    secs: Counter = Counter()
    for item in items:
        gt = truth.get(item.id)
        res = item_results(run, item, order)
        for name, r in res.items():
            secs[name] += r.record.seconds
            if r.status != "ok" and r.record.reason != "upstream_not_ok":
                acc.skips[f"{name}:{r.record.reason}"] += 1
        a = ItemAccuracy(item.id, shard="shard" in res and res["shard"].ok)
        acc.items.append(a)
        pre = res.get("precontact")
        if gt is None or pre is None or not pre.ok:
            continue
        pf, cf = pre.data["precontact_frame"], pre.data["contact_frame"]
        a.precontact_valid = pf in gt.precontact_frames
        H_true = gt.homography(cf, pf)
        box = gt.tool_box(cf) or tuple(pre.data["object_box"])
        a.homography_error_px = homography_error_px(np.asarray(pre.data["H_contact_to_pre"]), H_true, box)
        # Score the mined points and masks at the frame they were mined in; the truth has part
        # masks only at valid pre-contact frames (elsewhere the tool is partly hidden).
        if not a.precontact_valid:
            continue
        g_true, f_true = gt.part_masks(pf)
        pts = np.rint(np.asarray(pre.data["grasp_points"])).astype(int)
        h, w = g_true.shape
        inside = [bool(g_true[min(h - 1, max(0, y)), min(w - 1, max(0, x))]) for x, y in pts]
        a.grasp_inside = float(np.mean(inside)) if inside else 0.0
        cor = res.get("correspond")
        if cor is not None and cor.ok:
            x, y = np.rint(cor.data["point"]).astype(int)
            a.functional_inside = bool(f_true[min(h - 1, max(0, y)), min(w - 1, max(0, x))])
            a.functional_path = cor.data["path"]
        seg = res.get("segment")
        if seg is not None and seg.ok:
            a.graspable_iou = mask_iou(png_to_mask(seg.blob("graspable")), g_true)
            a.functional_iou = mask_iou(png_to_mask(seg.blob("functional")), f_true)
    n = max(1, len(acc.items))
    acc.seconds = {k: v / n for k, v in secs.items()}
    return acc
