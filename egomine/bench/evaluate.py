"""Accuracy of a mined store against the synthetic generator's ground truth.

Per interaction: is the pre-contact frame in the valid set, the homography error over the tool
box (px), are the grasp / functional points inside their true parts, the IoU of the mined masks
with the true parts, and whether the item reached a shard. Used by the benchmark and the tests.

Per shard sample (what a trainer reads): the sample's label map is taken from the shard, un-cropped
into the frame (``crop_box``) and compared with the true parts at the sample's own frame
(``frames.precontact``): the whole tool's labels there, hidden parts included, so a sample drawn on
a frame with fingers on the tool loses what the fingers hide. Whether that frame is a clean view,
the grasp points (``points.grasp_source``) and functional point in their true parts, and the quality
score's AUC as a classifier of "both part IoUs >= 0.5".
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
from egomine.mining.functional import is_far_end
from egomine.quality.calibration import DEFAULT_MIN_QUALITY
from egomine.synth.assets import FUNCTIONAL, GRASP
from egomine.synth.truth import InteractionTruth, load_ground_truth

GOOD_IOU = 0.5  # a sample is right when both part IoUs reach this


@dataclass
class SampleAccuracy:
    """One shard sample scored against the truth at its own frame (JSON-ready)."""

    item: str
    frame: int
    clean: bool  # the frame is a clean view of the tool (InteractionTruth.is_clean)
    in_window: bool  # the truth has the tool's labels at this frame (else every score is 0)
    graspable_iou: float
    functional_iou: float
    grasp_inside: float  # fraction of the grasp points inside the true graspable part
    functional_inside: bool
    quality: float
    path: str | None  # functional point path: "tooluse" or the far-end fallback ("farthest")
    method: str | None = None  # how correspond carried the point ("farthest_..." where it is the far end)
    noun: str | None = None  # the tool (the sample's noun)

    @property
    def use_matched(self) -> bool:
        """The point came from the use clip by an image match, not the far end standing in for it."""
        return self.path == "tooluse" and not is_far_end(self.method)

    @property
    def right(self) -> bool:
        return self.graspable_iou >= GOOD_IOU and self.functional_iou >= GOOD_IOU


def uncrop(label: np.ndarray, crop_box, shape: tuple[int, int]) -> np.ndarray:
    """A crop's label map put back into a zero frame of ``shape`` at ``crop_box`` (x1, y1, x2, y2; the
    crop's top-left pixel is frame pixel (x1, y1)); parts of the crop outside the frame are dropped."""
    x1, y1 = int(crop_box[0]), int(crop_box[1])
    h, w = label.shape[:2]
    out = np.zeros(shape, label.dtype)
    fx0, fy0, fx1, fy1 = max(0, x1), max(0, y1), min(shape[1], x1 + w), min(shape[0], y1 + h)
    if fx1 > fx0 and fy1 > fy0:
        out[fy0:fy1, fx0:fx1] = label[fy0 - y1:fy1 - y1, fx0 - x1:fx1 - x1]
    return out


def rank_auc(scores, positive) -> float:
    """Area under the ROC curve of ``scores`` for the boolean labels ``positive`` (Mann-Whitney U,
    ties counted half); NaN when either class is empty."""
    s = np.asarray(scores, np.float64)
    y = np.asarray(positive, bool)
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    order = np.argsort(s, kind="mergesort")
    ranks = np.empty(len(s), np.float64)
    sorted_s = s[order]
    i = 0
    while i < len(s):  # average ranks over ties
        j = i
        while j + 1 < len(s) and sorted_s[j + 1] == sorted_s[i]:
            j += 1
        ranks[order[i:j + 1]] = (i + j) / 2 + 1
        i = j + 1
    return float((ranks[y].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def _inside(mask: np.ndarray, x: float, y: float) -> bool:
    h, w = mask.shape
    xi, yi = int(round(x)), int(round(y))
    return 0 <= xi < w and 0 <= yi < h and bool(mask[yi, xi])


def score_sample(meta: dict, label: np.ndarray, gt: InteractionTruth) -> SampleAccuracy:
    """Score one shard sample (its metadata and crop label map) against the truth at its frame."""
    frame = int(meta["frames"]["precontact"])
    truth = gt.tool_labels(frame)
    pts = meta.get("points", {})
    grasp = np.asarray(pts.get("grasp_source", []), np.float64).reshape(-1, 2)
    func = np.asarray(pts.get("functional_source", []), np.float64).reshape(-1, 2)
    row = SampleAccuracy(item=str(meta["sample_id"]), frame=frame, clean=gt.is_clean(frame),
                         in_window=truth is not None, graspable_iou=0.0, functional_iou=0.0, grasp_inside=0.0,
                         functional_inside=False, quality=float(meta.get("quality", 0.0)),
                         path=meta["frames"].get("functional_path"), method=meta["frames"].get("functional_method"),
                         noun=meta.get("noun"))
    if truth is None:
        return row
    mined = uncrop(label, meta["crop_box"], truth.shape)
    g_true, f_true = truth == GRASP, truth == FUNCTIONAL
    row.graspable_iou = mask_iou(mined == 1, g_true)
    row.functional_iou = mask_iou(mined == 2, f_true)
    if len(grasp):
        row.grasp_inside = float(np.mean([_inside(g_true, x, y) for x, y in grasp]))
    row.functional_inside = bool(len(func)) and _inside(f_true, *func[0])
    return row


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
    # Per stage, mean CPU seconds per item: in all ("cpu") and per operation (egomine.timing).
    cpu: dict[str, dict[str, float]] = field(default_factory=dict)
    samples: list[SampleAccuracy] = field(default_factory=list)  # one per shard sample with truth
    takes: int = 0  # interactions in the ground truth (the yield's denominator)

    def sample_summary(self) -> dict[str, float]:
        """What a trainer reads, per shard sample (NaN where there is nothing to measure)."""
        rows = self.samples
        nan = float("nan")

        def pct(v) -> float:
            return 100.0 * float(np.mean(v)) if len(v) else nan

        def med(v) -> float:
            return float(np.median(v)) if len(v) else nan

        npts = [r.grasp_inside for r in rows]
        out = {
            "samples": len(rows),
            "take_yield_pct": 100.0 * len({r.item for r in rows}) / self.takes if self.takes else nan,
            "clean_view_pct": pct([r.clean for r in rows]),
            "sample_graspable_iou_median": med([r.graspable_iou for r in rows]),
            "sample_functional_iou_median": med([r.functional_iou for r in rows]),
            "sample_grasp_inside_pct": pct(npts),
            "sample_part_iou_below_half_pct": pct([not r.right for r in rows]),
            "sample_functional_inside_tooluse_pct": pct([r.functional_inside for r in rows if r.path == "tooluse"]),
            "sample_functional_inside_far_end_pct": pct([r.functional_inside for r in rows
                                                         if r.path is not None and r.path != "tooluse"]),
            "samples_tooluse": sum(r.path == "tooluse" for r in rows),
            # Of those, the points an image match carried from the use clip (the rest are the far end).
            "sample_functional_inside_use_matched_pct": pct([r.functional_inside for r in rows if r.use_matched]),
            "samples_use_matched": sum(r.use_matched for r in rows),
            "quality_auc": rank_auc([r.quality for r in rows], [r.right for r in rows]) if rows else nan,
            # What the default --min-quality filter does to these samples (export, ShardDataset, train).
            "right_kept_at_default_pct": pct([r.quality >= DEFAULT_MIN_QUALITY for r in rows if r.right]),
            "wrong_dropped_at_default_pct": pct([r.quality < DEFAULT_MIN_QUALITY for r in rows if not r.right]),
        }
        return out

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
        } | self.sample_summary()


def evaluate_store(manifest: Manifest) -> Accuracy:
    """Compare every item's current results in the store with the ground truth."""
    run, items = manifest_items(manifest)
    truth = load_ground_truth(manifest.dataset_root)
    order = [n for n in topological_order(run.specs, ["shard"]) if run.specs[n].scope == "item"]
    acc = Accuracy()
    secs: Counter = Counter()
    cpu: dict[str, Counter] = {}
    for item in items:
        gt = truth.get(item.id)
        res = item_results(run, item, order)
        for name, r in res.items():
            secs[name] += r.record.seconds
            cpu.setdefault(name, Counter()).update(r.record.profile)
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
    acc.cpu = {st: {op: round(v / n, 4) for op, v in c.items()} for st, c in cpu.items()}
    acc.takes = len(truth)
    acc.samples = evaluate_shards(manifest, truth)
    return acc


def evaluate_shards(manifest: Manifest, truth: dict[str, InteractionTruth] | None = None) -> list[SampleAccuracy]:
    """Score every sample of the manifest's shard index (none if no run wrote one) against the truth."""
    from egomine.shards import ShardIndex
    from egomine.shards.index import run_index_path

    truth = load_ground_truth(manifest.dataset_root) if truth is None else truth
    path = run_index_path(manifest.store_path, manifest.name)
    if not path.is_file():
        return []
    index = ShardIndex.load(path)
    rows = []
    try:
        for e in index:
            gt = truth.get(e.sample_id)
            if gt is None:
                continue
            s = index.open_sample(e.sample_id)
            rows.append(score_sample(s.meta, s.label(), gt))
    finally:
        index.close()
    return rows
