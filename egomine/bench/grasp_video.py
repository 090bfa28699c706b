"""Accuracy of the ``grasp_eval`` stage's proposals against the synthetic generator's ground truth.

Per item: does it have a task (handover, baseline) grasp, and which true part do the contact
pixels of each grasp touch at the take pre-contact frame. The truth has part masks only at valid
pre-contact frames, so grasps on an invalid frame count for the "has a grasp" rates only.

A contact lies on the outline of the *mined* mask, which is often a pixel or two wider than the
true part; so besides the strict test (the contact pixel is inside the true part) a contact
counts as on part X within ``tol_px`` when the nearest true part pixel is X's and at most
``tol_px`` away. Both are reported.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from egomine.engine.results import item_results, manifest_items
from egomine.engine.runner import run_pipeline
from egomine.manifest import Manifest
from egomine.synth.truth import load_ground_truth

MODES = ("task", "handover", "baseline")
# The part each mode's grasps should be on: handover grasps the functional part.
_TARGET = {"task": "graspable", "handover": "functional", "baseline": "graspable"}


@dataclass
class ItemGrasps:
    item: str
    n_grasps: dict[str, int] = field(default_factory=dict)
    # Per mode, per grasp: both contacts on the mode's target part (strict, within tolerance).
    on_part: dict[str, list[bool]] = field(default_factory=dict)
    on_part_tol: dict[str, list[bool]] = field(default_factory=dict)


def _dist_to(mask: np.ndarray) -> np.ndarray:
    return cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, 5)


def contacts_on_part(
    contacts_px: np.ndarray, part: np.ndarray, other: np.ndarray, tol_px: float
) -> tuple[bool, bool]:
    """Whether all contact pixels (n, 2) as (u, v) are inside ``part`` (strict) and on it within ``tol_px``."""
    h, w = part.shape
    px = np.rint(np.asarray(contacts_px, np.float64).reshape(-1, 2)).astype(np.int64)
    u, v = np.clip(px[:, 0], 0, w - 1), np.clip(px[:, 1], 0, h - 1)
    d_part, d_other = _dist_to(part)[v, u], _dist_to(other)[v, u]
    strict = bool(part[v, u].all())
    return strict, bool(((d_part <= tol_px) & (d_part <= d_other)).all())


def evaluate_grasps(manifest: Manifest, tol_px: float = 2.0) -> tuple[dict[str, float], list[ItemGrasps]]:
    """Summary rates (percent) of the store's current ``grasp_eval`` results, and the per-item detail.

    Summary keys: ``items``, ``scored_items`` (valid pre-contact frame), and per mode m:
    ``m_items_pct`` (items with >= 1 grasp), ``m_on_part_pct`` / ``m_on_part_tol_pct`` (grasps with
    both contacts on the mode's part: graspable for task and baseline, functional for handover)
    and ``m_top1_on_part_tol_pct`` (the best grasp of each scored item).
    """
    run, items = manifest_items(manifest)
    truth = load_ground_truth(manifest.dataset_root)
    out: list[ItemGrasps] = []
    for item in items:
        gt, res = truth.get(item.id), item_results(run, item)
        ig = ItemGrasps(item.id)
        out.append(ig)
        ge = res.get("grasp_eval")
        grasps = ge.data["grasps"] if ge is not None and ge.ok else {}
        ig.n_grasps = {m: len(grasps.get(m, [])) for m in MODES}
        pre = res.get("precontact")
        if gt is None or pre is None or not pre.ok or pre.data["precontact_frame"] not in gt.precontact_frames:
            continue
        g_true, f_true = gt.part_masks(pre.data["precontact_frame"])
        parts = {"graspable": (g_true, f_true), "functional": (f_true, g_true)}
        for m in MODES:
            part, other = parts[_TARGET[m]]
            checks = [contacts_on_part(g["contacts_px"], part, other, tol_px) for g in grasps.get(m, [])]
            ig.on_part[m] = [c[0] for c in checks]
            ig.on_part_tol[m] = [c[1] for c in checks]
    return _summary(out), out


def _pct(v: list[bool]) -> float:
    return 100.0 * float(np.mean(v)) if v else float("nan")


def _summary(items: list[ItemGrasps]) -> dict[str, float]:
    scored = [i for i in items if i.on_part]
    s: dict[str, float] = {"items": len(items), "scored_items": len(scored)}
    for m in MODES:
        s[f"{m}_items_pct"] = _pct([i.n_grasps.get(m, 0) > 0 for i in items])
        s[f"{m}_on_part_pct"] = _pct([b for i in scored for b in i.on_part[m]])
        s[f"{m}_on_part_tol_pct"] = _pct([b for i in scored for b in i.on_part_tol[m]])
        s[f"{m}_top1_on_part_tol_pct"] = _pct([i.on_part_tol[m][0] for i in scored if i.on_part_tol[m]])
    return s


def grasp_rows(summary: dict[str, float]) -> list[dict]:
    """One row per mode (flat dicts, for ``egomine.bench.tables.format_rows``)."""
    return [{"mode": m, "part": _TARGET[m], "items with a grasp (%)": summary[f"{m}_items_pct"],
             "both contacts on part (%)": summary[f"{m}_on_part_pct"],
             "within 2 px (%)": summary[f"{m}_on_part_tol_pct"],
             "best grasp within 2 px (%)": summary[f"{m}_top1_on_part_tol_pct"]} for m in MODES]


def bench_grasps(manifest: Manifest, workers: int = 1) -> dict:
    """Run ``grasp_eval`` on a mined synthetic store (up to ``segment``), then score it.

    Returns ``summary`` (``evaluate_grasps``), ``rows`` (``grasp_rows``) and ``seconds_per_item``
    (wall time of the stage run; near 0 when the store already holds the results).
    """
    t0 = time.perf_counter()
    done = run_pipeline(manifest, "grasp_eval", workers=workers, executor="process" if workers > 1 else "local",
                        progress=False)
    wall = time.perf_counter() - t0
    summary, _ = evaluate_grasps(manifest)
    return {"summary": summary, "rows": grasp_rows(summary), "seconds_per_item": wall / max(1, done.items)}
