"""A rerun recording (.rrd) of every mining decision, per item, on a ``frame`` timeline.

Entity layout (``<id>`` is the item id; the timeline ``frame`` is the source's own frame number)::

    item/<id>/frame                    the frame (JPEG), every ``stride``-th frame of the windows + key frames
    item/<id>/frame/boxes              hand boxes labelled with side and contact state, object boxes
    item/<id>/frame/contact_points     sampled contact points, at the contact frame
    item/<id>/precontact/image         the take pre-contact frame, with .../grasp_points (projected and
                                       snapped), .../functional_point, .../object_box and .../masks
                                       (graspable 1 and functional 2 as a SegmentationImage)
    item/<id>/matches/image            contact | pre-contact side by side, .../inliers as line strips
    item/<id>/tooluse/image            the tool-use pre-contact frame, .../masks (tool 3, target 4), .../boxes
    item/<id>/correspond/image         tool-use frame | take pre-contact frame, .../link from the functional
                                       point to its correspondence
    item/<id>/precontact/image/grasps/<mode>
                                       grasp_eval's grasps (task, handover, baseline): contact pairs as line
                                       segments with their contact points, labelled with mode, rank and score
    item/<id>/grasp                    the same grasps in 3D, camera frame (RDF, metres): .../cloud the
                                       back-projected object region, .../<mode>/gripper fingers and palm as
                                       Boxes3D, .../<mode>/approach Arrows3D, .../<mode>/contacts Points3D
    item/<id>/numbers/<stage>/<name>   each stage's recorded numbers as scalars, at the stage's frame
    item/<id>/status                   a text document: each stage's status, reason and numbers

The annotation context (class ids and colours of the masks) is logged once, static, at the root.
No wall-clock time is logged: ``frame`` is the only timeline.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import rerun as rr

from egomine.engine.context import StageResult
from egomine.engine.results import item_results, manifest_items
from egomine.engine.runner import select_items
from egomine.errors import EgomineError
from egomine.geometry.masks import png_to_mask
from egomine.grasp.pose import gripper_boxes_3d
from egomine.manifest import Manifest
from egomine.mining import dets
from egomine.types import HandSide, HandState

CLASSES = [(0, "background", (0, 0, 0, 0)), (1, "graspable", (40, 200, 60, 150)),
           (2, "functional", (230, 60, 200, 150)), (3, "tool", (250, 170, 30, 140)),
           (4, "target", (60, 140, 250, 140))]
HAND_RGB = {HandSide.LEFT: (60, 160, 255), HandSide.RIGHT: (255, 120, 40)}
OBJECT_RGB = (250, 230, 60)
GRASP_RGB = {"task": (40, 200, 60), "handover": (230, 60, 200), "baseline": (160, 160, 160)}
# Grasps drawn per mode (best first): enough to see the spread, few enough to read.
GRASPS_DRAWN = 5


def _jpeg(img: np.ndarray, quality: int) -> rr.EncodedImage:
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise EgomineError("cannot JPEG-encode a frame for the recording")
    return rr.EncodedImage(contents=buf.tobytes(), media_type="image/jpeg")


def _boxes(d) -> rr.Boxes2D:
    boxes, labels, colors = [], [], []
    for h in d.hands:
        boxes.append(h.box)
        labels.append(f"{h.side.name.lower()} hand {HandState(h.state).name.lower()} {h.score:.2f}")
        colors.append(HAND_RGB[h.side])
    for o in d.objects:
        boxes.append(o.box)
        labels.append(f"object {o.score:.2f}")
        colors.append(OBJECT_RGB)
    return rr.Boxes2D(array=np.asarray(boxes, np.float64).reshape(-1, 4), array_format=rr.Box2DFormat.XYXY,
                      labels=labels, colors=colors)


def _side_by_side(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    h = max(a.shape[0], b.shape[0])
    pad = lambda x: cv2.copyMakeBorder(x, 0, h - x.shape[0], 0, 0, cv2.BORDER_CONSTANT)  # noqa: E731
    return np.hstack([pad(a), pad(b)])


def _labels(shape, masks: list[tuple[int, np.ndarray]]) -> np.ndarray:
    out = np.zeros(shape, np.uint8)
    for cid, m in masks:
        out[m] = cid
    return out


def _pts(v) -> np.ndarray:
    return np.asarray(v, np.float64).reshape(-1, 2)


class _ItemLogger:
    def __init__(self, rec: rr.RecordingStream, run, item, res: dict[str, StageResult], stride: int, quality: int):
        self.rec, self.item, self.res, self.stride, self.q = rec, item, res, stride, quality
        self.base = f"item/{item.id}"
        self.frames = run.dataset.frames(item.data["video_id"])

    def at(self, frame: int) -> None:
        self.rec.set_time("frame", sequence=int(frame))

    def log(self, path: str, obj, frame: int | None = None) -> None:
        if frame is not None:
            self.at(frame)
        self.rec.log(f"{self.base}/{path}", obj)

    def ok(self, name: str) -> StageResult | None:
        r = self.res.get(name)
        return r if r is not None and r.ok else None

    def key_frames(self) -> dict[str, int]:
        out = {"take_start": self.item.data["take"]["start_frame"]}
        for name, field in (("contact", "contact_frame"), ("precontact", "precontact_frame"),
                            ("tooluse", "precontact_frame")):
            if (r := self.ok(name)) is not None:
                out[name] = r.data[field]
        return out

    def log_windows(self) -> None:
        det = self.ok("detect")
        windows = {} if det is None else {w: dets.load_window(det.data, w) for w in ("take", "use")}
        keys = set(self.key_frames().values())
        every = sorted({f for w in windows.values() for f in w} | keys)
        for i, f in enumerate(every):
            if i % self.stride and f not in keys:
                continue
            self.log("frame", _jpeg(self.frames.read(f), self.q), f)
            d = next((w[f] for w in windows.values() if f in w), None)
            if d is not None:
                self.log("frame/boxes", _boxes(d))

    def log_contact(self) -> None:
        if (con := self.ok("contact")) is None:
            return
        c = con.data
        self.log("frame/contact_points", rr.Points2D(_pts(c["contact_points"]), colors=(255, 40, 40), radii=3.0,
                                                     labels="contact"), c["contact_frame"])
        self.log("frame/overlap", rr.Boxes2D(array=[c["overlap_box"]], array_format=rr.Box2DFormat.XYXY,
                                             labels="hand ∩ object", colors=(255, 40, 40)))

    def log_precontact(self) -> None:
        if (pre := self.ok("precontact")) is None:
            return
        p = pre.data
        pf, cf = p["precontact_frame"], p["contact_frame"]
        img_p = self.frames.read(pf)
        self.log("precontact/image", _jpeg(img_p, self.q), pf)
        self.log("precontact/image/object_box", rr.Boxes2D(array=[p["object_box"]], array_format=rr.Box2DFormat.XYXY,
                                                           labels="object", colors=OBJECT_RGB))
        self.log("precontact/image/grasp_points_projected",
                 rr.Points2D(_pts(p["grasp_points_projected"]), colors=(255, 60, 60), radii=2.0))
        self.log("precontact/image/grasp_points", rr.Points2D(_pts(p["grasp_points"]), colors=(40, 220, 60), radii=3.0))
        seg = self.ok("segment")
        if seg is not None:
            masks = [(1, png_to_mask(seg.blob("graspable"))), (2, png_to_mask(seg.blob("functional")))]
            self.log("precontact/image/masks", rr.SegmentationImage(_labels(img_p.shape[:2], masks)))
        if (cor := self.ok("correspond")) is not None:
            self.log("precontact/image/functional_point",
                     rr.Points2D(_pts(cor.data["point"]), colors=(230, 60, 200), radii=4.0, labels="functional"))
        img_c = self.frames.read(cf)
        pa, pb = _pts(p["matches_contact"]), _pts(p["matches_pre"]) + [img_c.shape[1], 0]
        self.log("matches/image", _jpeg(_side_by_side(img_c, img_p), self.q))
        self.log("matches/image/inliers", rr.LineStrips2D(np.stack([pa, pb], 1), colors=(60, 255, 120), radii=0.5))

    def log_tooluse(self) -> None:
        if (use := self.ok("tooluse")) is None:
            return
        u = use.data
        img = self.frames.read(u["precontact_frame"])
        self.log("tooluse/image", _jpeg(img, self.q), u["precontact_frame"])
        masks = [(4, png_to_mask(use.blob("target_mask"))), (3, png_to_mask(use.blob("tool_mask")))]
        self.log("tooluse/image/masks", rr.SegmentationImage(_labels(img.shape[:2], masks)))
        self.log("tooluse/image/boxes", rr.Boxes2D(array=[u["tool_box"], u["target_box"]],
                                                   array_format=rr.Box2DFormat.XYXY, labels=["tool", "target"]))
        self.log("tooluse/image/functional_point", rr.Points2D(_pts(u["functional_point"]), colors=(230, 60, 200),
                                                               radii=4.0))
        pre, cor = self.ok("precontact"), self.ok("correspond")
        if pre is not None and cor is not None:
            img_p = self.frames.read(pre.data["precontact_frame"])
            a, b = _pts(u["functional_point"]), _pts(cor.data["point"]) + [img.shape[1], 0]
            self.log("correspond/image", _jpeg(_side_by_side(img, img_p), self.q))
            self.log("correspond/image/link", rr.LineStrips2D([np.vstack([a, b])], colors=(230, 60, 200),
                                                              labels=cor.data["method"]))

    def log_grasps(self) -> None:
        if (ge := self.ok("grasp_eval")) is None or (pre := self.ok("precontact")) is None:
            return
        pf = pre.data["precontact_frame"]
        img = self.frames.read(pf)
        fx, fy, cx, cy = ge.data["intrinsics"]
        mm = cv2.imdecode(np.frombuffer(ge.blob("depth_mm"), np.uint8), cv2.IMREAD_UNCHANGED)
        v, u = np.nonzero(mm)
        z = mm[v, u].astype(np.float64) / 1000.0
        cloud = np.stack([(u - cx) * z / fx, (v - cy) * z / fy, z], 1)
        self.at(pf)
        self.rec.log(f"{self.base}/grasp", rr.ViewCoordinates.RDF, static=True)
        self.log("grasp/cloud", rr.Points3D(cloud, colors=img[v, u, ::-1], radii=0.001))
        for mode, grasps in ge.data["grasps"].items():
            grasps = grasps[:GRASPS_DRAWN]
            if not grasps:
                continue
            col, labels = GRASP_RGB.get(mode, OBJECT_RGB), [f"{mode} #{i} {g['score']:.2f}" for i, g in enumerate(grasps)]
            px = np.asarray([g["contacts_px"] for g in grasps], np.float64)
            self.log(f"precontact/image/grasps/{mode}", rr.LineStrips2D(px, colors=col, radii=0.8, labels=labels))
            self.log(f"precontact/image/grasps/{mode}/contacts", rr.Points2D(px.reshape(-1, 2), colors=col, radii=2.0))
            boxes = [gripper_boxes_3d(g["position_m"], g["rotation"], g["width_m"]) for g in grasps]
            self.log(f"grasp/{mode}/gripper", rr.Boxes3D(
                centers=np.concatenate([b[0] for b in boxes]), half_sizes=np.concatenate([b[1] for b in boxes]),
                quaternions=[rr.Quaternion(xyzw=q) for b in boxes for q in b[2]], colors=col,
                labels=[lab for lab in labels for _ in range(3)]))
            pos = np.asarray([g["position_m"] for g in grasps], np.float64)
            appr = np.asarray([np.asarray(g["rotation"])[:, 2] for g in grasps], np.float64) * 0.06
            self.log(f"grasp/{mode}/approach", rr.Arrows3D(origins=pos - appr, vectors=appr, colors=col, labels=labels))
            self.log(f"grasp/{mode}/contacts", rr.Points3D(
                np.asarray([g["contacts_m"] for g in grasps], np.float64).reshape(-1, 3), colors=col, radii=0.002))

    def log_numbers(self) -> None:
        keys = self.key_frames()
        frame_of = {"contact": "contact", "precontact": "precontact", "tooluse": "tooluse",
                    "correspond": "precontact", "segment": "precontact", "quality": "precontact",
                    "shard": "precontact", "grasp_eval": "precontact"}
        lines = [f"# {self.item.id}: {self.item.data['take']['narration']} ({self.item.data['video_id']})", ""]
        for name, r in self.res.items():
            rec = r.record
            lines.append(f"- **{name}**: {rec.status}" + (f" ({rec.reason})" if rec.reason else "")
                         + (f" — {json.dumps(rec.numbers, sort_keys=True)}" if rec.numbers else ""))
            self.at(keys.get(frame_of.get(name, ""), keys["take_start"]))
            for k, v in sorted(rec.numbers.items()):
                if isinstance(v, int | float) and not isinstance(v, bool) and np.isfinite(v):
                    self.rec.log(f"{self.base}/numbers/{name}/{k}", rr.Scalars(float(v)))
        self.log("status", rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN), keys["take_start"])

    def log_all(self) -> None:
        self.log_windows()
        self.log_contact()
        self.log_precontact()
        self.log_tooluse()
        self.log_grasps()
        self.log_numbers()


def write_recording(manifest: Manifest, out: Path, items: list[str] | None = None, spawn: bool = False,
                    serve: bool = False, *, stride: int = 1, jpeg_quality: int = 75) -> Path:
    """Write the recording of ``items`` (ids or glob patterns; all when None) to ``out`` (.rrd)."""
    if stride < 1:
        raise EgomineError(f"qa: stride must be at least 1, got {stride}")
    run, all_items = manifest_items(manifest)
    chosen = select_items(all_items, items)
    if not chosen:
        raise EgomineError(f"qa: no items match {items}" if items else
                           f"qa: manifest {manifest.name} has no items; run `egomine run shard` first")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream("egomine-qa", recording_id=f"egomine-qa-{manifest.name}", send_properties=False)
    rec.set_log_time_enabled(False)
    sinks: list = [rr.FileSink(str(out))]
    if spawn:
        rec.spawn(connect=False)
        sinks.append(rr.GrpcSink())
    if serve:
        sinks.append(rr.GrpcServerSink())
    rec.set_sinks(*sinks)
    rec.log("/", rr.AnnotationContext(CLASSES), static=True)
    for item in chosen:
        _ItemLogger(rec, run, item, item_results(run, item), stride, jpeg_quality).log_all()
    rec.flush()
    if not (spawn or serve):  # a served recording must stay connected while the caller keeps it open
        rec.disconnect()
    return out
