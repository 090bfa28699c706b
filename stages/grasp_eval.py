"""grasp_eval: affordance-constrained grasp proposals on the take pre-contact frame.

Depth comes from the depth backend (Depth Anything from local weights, or the classical
placeholder prior); video datasets have neither metric depth nor intrinsics, so the relative
depth is mapped to a working range in metres and a pinhole camera of the given field of view is
assumed (parameters below). Proposals are then a prior of where a robot would grasp, ranked,
in task mode (graspable mask) and handover mode (functional mask, graspable part kept free), and
in baseline mode (whole object) for comparison. Such depth is a smooth prior with no side walls,
so the search is ``outline`` by default: top-down antipodal pairs on the mask's outline
(``egomine.grasp.outline``); ``surface`` is the 3D search for metric RGB-D.
The depth used (millimetres, 16-bit PNG, zero away from the object) is stored for the QA
recording's point cloud. Accuracy against synthetic truth: ``egomine.bench.grasp_video``.
Physical outcomes are measured in simulation by ``egomine grasp-sim`` (egomine.grasp.evaluate).
Not part of the ``shard`` pipeline: run it with ``egomine run grasp_eval -m M``.
"""

from __future__ import annotations

import cv2
import numpy as np

from egomine.engine.outcome import Outcome, ok, skip
from egomine.geometry.masks import dilate, png_to_mask
from egomine.grasp import Intrinsics, propose_grasps

NAME = "grasp_eval"
VERSION = 3
INPUTS = ("precontact", "segment")
BACKENDS = ("depth",)
PARAMS = {
    "near_m": 0.35,  # relative depth 0 maps here (metres)
    "far_m": 0.9,  # relative depth 1 maps here
    "hfov_deg": 90.0,  # horizontal field of view of the assumed pinhole camera (GoPro-like)
    "object_thickness_m": 0.02,  # objects lie on their surface with this thickness toward the camera
    "n_samples": 300,
    "max_grasps": 10,
    "search": "outline",  # outline | surface | both (see egomine.grasp.propose_grasps)
}
# Stored depth covers the object and this much of its surroundings (pixels), for the QA cloud.
_CONTEXT_PX = 20


def _camera(w: int, h: int, hfov_deg: float) -> Intrinsics:
    f = (w / 2) / np.tan(np.radians(hfov_deg) / 2)
    return Intrinsics(f, f, (w - 1) / 2, (h - 1) / 2, w, h)


def _depth_png(depth: np.ndarray, keep: np.ndarray) -> bytes:
    mm = np.where(keep, np.clip(np.rint(depth * 1000.0), 0, 65535), 0).astype(np.uint16)
    ok_, buf = cv2.imencode(".png", mm)
    if not ok_:
        raise RuntimeError("cannot PNG-encode the depth")
    return buf.tobytes()


def run(ctx) -> Outcome:
    p = ctx.params
    pre, seg = ctx.inputs["precontact"], ctx.inputs["segment"]
    image = ctx.dataset.frames(ctx.item.data["video_id"]).read(pre.data["precontact_frame"])
    h, w = image.shape[:2]
    rel = np.clip(np.asarray(ctx.backend("depth").predict(image), np.float64), 0.0, 1.0)
    depth = p.near_m + rel * (p.far_m - p.near_m)
    obj = png_to_mask(pre.blob("object_mask"))
    g, f = png_to_mask(seg.blob("graspable")), png_to_mask(seg.blob("functional"))
    obj = obj | g | f
    depth[obj] -= p.object_thickness_m
    K = _camera(w, h, p.hfov_deg)
    out, numbers = {}, {}
    for mode, region, avoid in (("task", g, None), ("handover", f, dilate(g, 2)), ("baseline", None, None)):
        stats: dict[str, int] = {}
        grasps = propose_grasps(depth, K, obj, region, mode=mode, n_samples=p.n_samples, seed=ctx.seed,
                                avoid_mask=avoid, max_grasps=p.max_grasps, stats=stats, search=p.search)
        out[mode] = [{"position_m": gr.position, "rotation": gr.rotation, "width_m": gr.width, "score": gr.score,
                      "contacts_m": gr.contacts, "contacts_px": gr.pixels, "part": gr.part} for gr in grasps]
        numbers[f"{mode}_grasps"] = len(grasps)
        numbers[f"{mode}_best_score"] = grasps[0].score if grasps else 0.0
        numbers.update({f"{mode}_{k}": v for k, v in sorted(stats.items())})
    if numbers["task_grasps"] == 0:
        return skip("no_task_grasp", **numbers)
    blobs = {"depth_mm": _depth_png(depth, dilate(obj, _CONTEXT_PX))}
    return ok({"grasps": out, "intrinsics": [K.fx, K.fy, K.cx, K.cy]}, blobs, **numbers)
