"""shard: the object crop, its label map (0 background, 1 grasp, 2 the tool's functional affordance),
its depth and metadata for one item; ``finalize`` packs a run's samples into content-addressed MCAP
shards with one index file per manifest.

Depth is the ``depth`` backend run on the crop, min-max normalised over the crop and stored as a
16-bit PNG (0 nearest .. 65535 farthest, relative: no units; egomine.mining.crop). ``meta["depth_source"]`` names what
made it: ``depth-anything`` (a learned monocular estimate from local weights) or ``classical``, the
embedded placeholder, which is a vertical ramp that ignores the image (bottom near, top far) and is
no depth estimate at all: train with depth only on ``depth-anything`` samples.
"""

from __future__ import annotations

import logging

import numpy as np

from egomine.engine.context import StageResult
from egomine.engine.outcome import Outcome, ok
from egomine.geometry.masks import png_to_mask
from egomine.mining.crop import crop_box, crop_depth
from egomine.mining.precontact import union_box
from egomine.shards.index import run_index_path, write_indexed_shards
from egomine.shards.sample import Sample, encode_jpeg, encode_png, make_label_map

NAME = "shard"
VERSION = 5  # 3: depth stored; narrations.use is "" (not None) when there is no use clip; 4: functional_method;
# 5: the functional point on the functional part (segment's, where it recorded one)
INPUTS = ("contact", "precontact", "functional", "correspond", "segment", "quality")
BACKENDS = ("depth",)
PARAMS = {
    "crop_margin": 0.15,  # the crop is the object box grown by this fraction of its size
    "jpeg_quality": 95,
    "samples_per_shard": 256,
}

log = logging.getLogger(__name__)
DEPTH_NOTES = {
    "classical": "placeholder prior: a vertical ramp over the crop (bottom near, top far), not an estimate",
    "depth-anything": "Depth Anything relative depth on the crop, min-max normalised",
}


def run(ctx) -> Outcome:
    p = ctx.params
    inp = ctx.inputs
    con, pre, fun, cor, seg = (inp[n].data for n in ("contact", "precontact", "functional", "correspond", "segment"))
    frames = ctx.dataset.frames(ctx.item.data["video_id"])
    image = frames.read(pre["precontact_frame"])
    h, w = image.shape[:2]
    x1, y1, x2, y2 = crop_box(pre["object_box"], p.crop_margin, (w, h))
    masks = [png_to_mask(inp["segment"].blob(n))[y1:y2, x1:x2] for n in ("graspable", "functional")]
    label = make_label_map(masks[0].shape, masks)
    contact_img = frames.read(con["contact_frame"])
    cx1, cy1, cx2, cy2 = crop_box(union_box(con["hand_box"], con["object_box"]), p.crop_margin, (w, h))
    offset = np.array([x1, y1], np.float64)
    grasp = np.asarray(pre["grasp_points"], np.float64)
    func = np.asarray([seg.get("functional_point", cor["point"])], np.float64)
    item = ctx.item.data
    crop = image[y1:y2, x1:x2]
    estimator = ctx.backend("depth")
    source = str(getattr(estimator, "source", "unknown"))
    depth = crop_depth(estimator, crop)
    meta = {
        "sample_id": ctx.item.id, "noun": item["tool"], "affordances": ["grasp", item["affordance"]],
        "video_id": item["video_id"], "narrations": {"take": item["take"]["narration_id"],
                                                     "use": item["use"]["narration_id"] if item["use"] else ""},
        "frames": {"contact": con["contact_frame"], "precontact": pre["precontact_frame"],
                   "functional_source": fun["frame"], "functional_path": fun["path"],
                   "functional_method": cor["method"]},  # how the point reached this frame (correspond)
        "points": {"grasp": grasp - offset, "functional": func - offset,
                   "grasp_source": grasp, "functional_source": func},
        "boxes": {"object": pre["object_box"], "contact_object": con["object_box"], "hand": con["hand_box"]},
        "crop_box": [x1, y1, x2, y2], "contact_crop_box": [cx1, cy1, cx2, cy2],
        "quality": inp["quality"].data["quality"], "scores": inp["quality"].data["factors"],
        "stage_keys": {n: inp[n].record.key for n in INPUTS} | {"shard": ctx.key},
        "depth_source": source, "depth_units": "relative, 0 nearest .. 65535 farthest in the crop",
        "depth_note": DEPTH_NOTES.get(source, "depth backend without a source name"),
    }
    blobs = {"image_jpeg": encode_jpeg(crop, p.jpeg_quality), "label_png": encode_png(label),
             "depth_png": encode_png(depth),
             "contact_jpeg": encode_jpeg(contact_img[cy1:cy2, cx1:cx2], p.jpeg_quality)}
    return ok(meta, blobs, quality=meta["quality"], crop_w=x2 - x1, crop_h=y2 - y1)


def finalize(run_ctx, records) -> None:
    """Pack every ok sample of this run, in item order, into shards and write the run's index."""
    def samples():
        for item, rec in sorted(records, key=lambda ir: ir[0].id):
            if rec is None or rec.status != "ok":
                continue
            r = StageResult(run_ctx.store, rec)
            yield Sample(item.id, r.data, r.blob("image_jpeg"), r.blob("label_png"), r.blob("depth_png"),
                         attachments={"contact_jpeg": r.blob("contact_jpeg")})

    params = run_ctx.params(NAME)
    path = run_index_path(run_ctx.store.root, run_ctx.manifest.name)
    index = write_indexed_shards(samples(), path.parent, samples_per_shard=params.samples_per_shard,
                                 index_name=path.name)
    log.info("wrote %d samples to %s", len(index), path)
