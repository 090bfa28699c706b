"""Drawing one item into its rerun recording: the decision (static), the evidence, the item card.

``ItemLogger`` logs to the entity paths of ``egomine.qa.layout``; ``egomine.qa.recording`` decides
the order, the files and what happens when an item cannot be drawn.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import rerun as rr

from egomine.engine.context import Item, StageResult
from egomine.errors import EgomineError
from egomine.geometry.masks import png_to_mask
from egomine.grasp.pose import gripper_boxes_3d
from egomine.manifest import Manifest
from egomine.mining import dets
from egomine.qa import layout as L
from egomine.qa.series import frame_records, hand_clearance
from egomine.types import HandSide

CLASSES = [(0, "background", (0, 0, 0, 0)), (1, "graspable", (40, 230, 60, 255)),
           (2, "functional", (240, 50, 210, 255)), (3, "tool", (250, 170, 30, 255)),
           (4, "target", (60, 140, 250, 255)), (5, "hand", (40, 220, 240, 255))]
MASK_OPACITY = 0.6
HAND_RGB = {HandSide.LEFT: (60, 160, 255), HandSide.RIGHT: (255, 120, 40)}
OBJECT_RGB, HAND_BOX_RGB, CONTACT_RGB, GRASP_PT_RGB = (250, 230, 60), (40, 220, 240), (255, 40, 40), (255, 255, 255)
GRASP_RGB = {"task": (40, 200, 60), "handover": (230, 60, 200), "baseline": (160, 160, 160)}
FOCUS_ASPECT = 0.85  # width / height of the contact and pre-contact panes of the layout
GRASPS_DRAWN = 5  # grasps drawn per mode (best first): enough to see the spread, few enough to read


@dataclass
class Entry:
    """An item in review order, with its results (None when they cannot be read) and quality."""

    item: Item
    res: dict[str, StageResult] | None
    quality: float | None
    error: str | None = None


def _jpeg(img: np.ndarray, quality: int) -> rr.EncodedImage:
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise EgomineError("cannot JPEG-encode a frame for the recording")
    return rr.EncodedImage(contents=buf.tobytes(), media_type="image/jpeg")


def _box(box, label: str, color, show: bool = True) -> rr.Boxes2D:
    return rr.Boxes2D(array=np.asarray(box, np.float64).reshape(-1, 4), array_format=rr.Box2DFormat.XYXY,
                      labels=label, colors=color, show_labels=show)


def _side_by_side(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    h = max(a.shape[0], b.shape[0])
    pad = lambda x: cv2.copyMakeBorder(x, 0, h - x.shape[0], 0, 0, cv2.BORDER_CONSTANT)  # noqa: E731
    return np.hstack([pad(a), pad(b)])


def _labels(shape, masks: list[tuple[int, np.ndarray]]) -> np.ndarray:
    out = np.zeros(shape, np.uint8)
    for cid, m in masks:
        out[m] = cid
    return out


def focus_region(boxes, shape: tuple[int, ...], *, scale: float = 1.8, aspect: float = FOCUS_ASPECT,
                 min_h: float = 96.0) -> tuple[int, int, int, int]:
    """The region (x0, y0, x1, y1) of a ``shape`` frame around ``boxes`` (XYXY), ``scale`` times their
    extent, of width/height ``aspect`` where the frame allows it: what a decision pane shows."""
    b = np.asarray(boxes, np.float64).reshape(-1, 4)
    hi, wi = shape[:2]
    cx, cy = (b[:, 0].min() + b[:, 2].max()) / 2, (b[:, 1].min() + b[:, 3].max()) / 2
    h = min(hi, max(min_h, (b[:, 3].max() - b[:, 1].min()) * scale, (b[:, 2].max() - b[:, 0].min()) * scale / aspect))
    w = min(wi, h * aspect)
    x0, y0 = int(np.clip(round(cx - w / 2), 0, wi - round(w))), int(np.clip(round(cy - h / 2), 0, hi - round(h)))
    return x0, y0, x0 + round(w), y0 + round(h)


def _seg(labels: np.ndarray) -> rr.SegmentationImage:
    return rr.SegmentationImage(labels, opacity=MASK_OPACITY)


def _pts(v) -> np.ndarray:
    return np.asarray(v, np.float64).reshape(-1, 2)


def _shown(path: Path | None) -> str:
    """A manifest path as a user would type it: relative to the working folder when under it."""
    if path is None:
        return "MANIFEST"
    rel = os.path.relpath(path)
    return str(path) if rel.startswith("..") else rel


class ItemLogger:
    def __init__(self, rec: rr.RecordingStream, run, manifest: Manifest, entry: Entry, rank: int, n: int,
                 stride: int, quality: int, decision: str):
        self.rec, self.run, self.m, self.e, self.item = rec, run, manifest, entry, entry.item
        self.res = entry.res or {}
        self.rank, self.n, self.stride, self.q, self.decision = rank, n, stride, quality, decision
        self.series: dict[str, bool] = {}  # name -> all values in [0, 1]
        self.region = None
        self._frames = None

    @property
    def frames(self):
        if self._frames is None:
            self._frames = self.run.dataset.frames(self.item.data["video_id"])
        return self._frames

    def log(self, path: str, obj) -> None:
        self.rec.log(path, obj, static=True)

    def ok(self, name: str) -> StageResult | None:
        r = self.res.get(name)
        return r if r is not None and r.ok else None

    # -- the decision -------------------------------------------------------------------------------
    def log_card(self, error: str | None = None) -> None:
        it, take = self.item, self.item.data.get("take", {})
        q = "none" if self.e.quality is None else f"{self.e.quality:.3f}"
        keys = {n: r.data[f] for n, f in (("contact", "contact_frame"), ("pre-contact", "precontact_frame"),
                                          ("tool use", "precontact_frame"))
                if (r := self.ok(n.replace("-", "").replace(" ", ""))) is not None}
        frames = " · ".join(f"{n} #{f}" for n, f in keys.items())
        if "contact" in keys and "pre-contact" in keys:
            frames = frames.replace(f"pre-contact #{keys['pre-contact']}", f"pre-contact #{keys['pre-contact']} "
                                    f"({keys['contact'] - keys['pre-contact']} before)")
        ok = [n for n, r in self.res.items() if r.ok]
        other = [f"**{n} {r.record.status}**" + (f": {r.record.reason}" if r.record.reason else "")
                 for n, r in self.res.items() if not r.ok]
        lines = [f"## {self.rank + 1}/{self.n} · {it.id} · quality {q}",
                 f"{it.data.get('tool', '?')} · {it.data.get('video_id', '?')} · narration "
                 f"{take.get('narration', '?')} · {self.decision}", "", frames or "no key frames", "",
                 f"`egomine review -m {_shown(self.m.path)} --reject {it.id}`", ""]
        if error:
            lines += [f"**not recorded**: {error}", ""]
        missing = [n for n, spec in self.run.specs.items() if spec.scope == "item" and n not in self.res]
        other += [f"not computed (or stale): {', '.join(missing)}"] if missing else []
        lines += ["; ".join(([", ".join(ok) + " ok"] if ok else []) + other) or "no stage results", "",
                  f"*{L.LEGEND}*"]
        self.log(L.CARD, rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN))

    def log_numbers(self) -> None:
        parts = []
        if (qr := self.ok("quality")) is not None and qr.data.get("factors"):
            parts += ["### quality factors", L.md_table(["factor", "score"], [[k, L.fmt(v)] for k, v in
                                                                             sorted(qr.data["factors"].items())])]
        for name, r in self.res.items():
            if r.record.numbers:
                parts += [f"### {name}" + (f" ({r.record.reason})" if r.record.reason else ""),
                          L.md_table(["number", "value"], [[k, L.fmt(v)] for k, v in sorted(r.record.numbers.items())])]
        self.log(L.NUMBERS, rr.TextDocument("\n\n".join(parts) or "no numbers", media_type=rr.MediaType.MARKDOWN))

    def focus(self) -> tuple[int, int, int, int] | None:
        """The region the contact and pre-contact panes show: around hand and object, the same in both."""
        con, pre = self.ok("contact"), self.ok("precontact")
        if con is None:
            return None
        boxes = [con.data["hand_box"], con.data["object_box"]] + ([pre.data["object_box"]] if pre else [])
        size = self.item_size()
        return focus_region(boxes, (size[1], size[0]))

    def item_size(self) -> tuple[int, int]:
        det = self.ok("detect")
        return tuple(det.data["size"]) if det is not None and "size" in det.data else self.frames.size

    def _in(self, img: np.ndarray, region) -> tuple[np.ndarray, np.ndarray]:
        x0, y0, x1, y1 = region
        return img[y0:y1, x0:x1], np.asarray([x0, y0], np.float64)

    def log_contact(self, region) -> None:
        if (con := self.ok("contact")) is None:
            return
        c = con.data
        img, o = self._in(self.frames.read(c["contact_frame"]), region)
        self.log(L.CONTACT, _jpeg(img, self.q))
        if con.has_blob("hand_mask"):
            hand = self._in(png_to_mask(con.blob("hand_mask")), region)[0]
            self.log(f"{L.CONTACT}/hand_mask", _seg(_labels(img.shape[:2], [(5, hand)])))
        self.log(f"{L.CONTACT}/hand_box", _box(np.asarray(c["hand_box"]) - np.tile(o, 2), "hand", HAND_BOX_RGB))
        self.log(f"{L.CONTACT}/object_box", _box(np.asarray(c["object_box"]) - np.tile(o, 2), "object", OBJECT_RGB))
        self.log(f"{L.CONTACT}/points", rr.Points2D(_pts(c["contact_points"]) - o, colors=CONTACT_RGB, radii=3.0))

    def log_precontact(self, region) -> None:
        if (pre := self.ok("precontact")) is None:
            return
        p = pre.data
        full = self.frames.read(p["precontact_frame"])
        img, o = self._in(full, region)
        self.log(L.PRECONTACT, _jpeg(img, self.q))
        if (seg := self.ok("segment")) is not None:
            masks = [(1, png_to_mask(seg.blob("graspable"))), (2, png_to_mask(seg.blob("functional")))]
            self.log(f"{L.PRECONTACT}/masks", _seg(self._in(_labels(full.shape[:2], masks), region)[0]))
        self.log(f"{L.PRECONTACT}/object_box", _box(np.asarray(p["object_box"]) - np.tile(o, 2), "object", OBJECT_RGB))
        self.log(f"{L.PRECONTACT}/grasp_points_projected",
                 rr.Points2D(_pts(p["grasp_points_projected"]) - o, colors=(120, 120, 120), radii=2.0))
        self.log(f"{L.PRECONTACT}/grasp_points", rr.Points2D(_pts(p["grasp_points"]) - o, colors=GRASP_PT_RGB,
                                                             radii=3.0))
        if (cor := self.ok("correspond")) is not None:
            # The point the sample ships: on the functional part (segment's), with the carried one in
            # grey where segment moved it there (a point between a fork's tines).
            shipped = seg.data.get("functional_point") if seg is not None else None
            if shipped is not None and list(shipped) != list(cor.data["point"]):
                self.log(f"{L.PRECONTACT}/functional_point_carried",
                         rr.Points2D(_pts(cor.data["point"]) - o, colors=(120, 120, 120), radii=2.0))
            self.log(f"{L.PRECONTACT}/functional_point",
                     rr.Points2D(_pts(shipped if shipped is not None else cor.data["point"]) - o,
                                 colors=(230, 60, 200), radii=4.0))
        img = full
        img_c = self.frames.read(p["contact_frame"])
        pa, pb = _pts(p["matches_contact"]), _pts(p["matches_pre"]) + [img_c.shape[1], 0]
        self.log(L.MATCHES, _jpeg(_side_by_side(img_c, img), self.q))
        self.log(f"{L.MATCHES}/inliers", rr.LineStrips2D(np.stack([pa, pb], 1), colors=(60, 255, 120), radii=0.5))

    def log_crop(self) -> None:
        if (sh := self.ok("shard")) is None:
            return
        self.log(L.CROP, rr.EncodedImage(contents=sh.blob("image_jpeg"), media_type="image/jpeg"))
        label = cv2.imdecode(np.frombuffer(sh.blob("label_png"), np.uint8), cv2.IMREAD_UNCHANGED)
        self.log(f"{L.CROP}/label", _seg(label))
        pts = sh.data.get("points", {})
        self.log(f"{L.CROP}/points/grasp", rr.Points2D(_pts(pts.get("grasp", [])), colors=GRASP_PT_RGB, radii=2.0))
        self.log(f"{L.CROP}/points/functional", rr.Points2D(_pts(pts.get("functional", [])), colors=(230, 60, 200),
                                                            radii=3.0))

    # -- the evidence -------------------------------------------------------------------------------
    def log_series(self) -> None:
        series = {}
        if (det := self.ok("detect")) is not None and (con := self.ok("contact")) is not None:
            series.update(hand_clearance(det.data, tuple(con.data["object_box"])))
        for name, r in self.res.items():
            if r.ok and name != "detect":
                series.update({f"{name}/{k}": v for k, v in frame_records(r.data).items()})
        for name, values in sorted(series.items()):
            if len(values) < 2:  # a single value is a number, in the numbers table
                continue
            frames = sorted(values)
            path = f"{L.EVIDENCE}/{name}"
            self.log(path, rr.SeriesLines(names=name.split("/")[-1], widths=1.5))
            if len(frames) < 20:
                self.log(path, rr.SeriesPoints(markers="circle", marker_sizes=3.0))
            self.rec.send_columns(path, indexes=[rr.TimeColumn("frame", sequence=frames)],
                                  columns=rr.Scalars.columns(scalars=[values[f] for f in frames]))
            self.series[name] = all(0.0 <= v <= 1.0 for v in values.values())

    def log_window(self) -> None:
        if (det := self.ok("detect")) is None:
            return
        windows = [dets.load_window(det.data, w) for w in ("take", "use")]
        keys = {r.data[f] for n, f in (("contact", "contact_frame"), ("precontact", "precontact_frame"),
                                       ("tooluse", "precontact_frame")) if (r := self.ok(n)) is not None}
        every = sorted({f for w in windows for f in w} | keys)
        for i, f in enumerate(every):
            if i % self.stride and f not in keys:
                continue
            self.rec.set_time("frame", sequence=int(f))
            self.rec.log(L.WINDOW, _jpeg(self.frames.read(f), self.q))
            d = next((w[f] for w in windows if f in w), None)
            if d is None:
                continue
            self.rec.log(f"{L.WINDOW}/hands", rr.Boxes2D(
                array=np.asarray([h.box for h in d.hands], np.float64).reshape(-1, 4), array_format=rr.Box2DFormat.XYXY,
                labels=[h.side.name[0] for h in d.hands], colors=[HAND_RGB[h.side] for h in d.hands]))
            self.rec.log(f"{L.WINDOW}/objects", rr.Boxes2D(
                array=np.asarray([o.box for o in d.objects], np.float64).reshape(-1, 4),
                array_format=rr.Box2DFormat.XYXY, labels=[f"object {o.score:.2f}" for o in d.objects],
                colors=OBJECT_RGB, show_labels=False))
        self.rec.reset_time()

    def log_tooluse(self) -> None:
        if (use := self.ok("tooluse")) is None:
            return
        u = use.data
        img = self.frames.read(u["precontact_frame"])
        self.log(L.TOOLUSE, _jpeg(img, self.q))
        self.log(f"{L.TOOLUSE}/boxes", rr.Boxes2D(array=[u["tool_box"], u["target_box"]],
                                                  array_format=rr.Box2DFormat.XYXY, labels=["tool", "target"]))
        pre, cor = self.ok("precontact"), self.ok("correspond")
        if cor is None or cor.data.get("use_point") is None:
            return  # the use view's point is taken only where the correspondence could carry it
        masks = [(4, png_to_mask(cor.blob("target_mask"))), (3, png_to_mask(cor.blob("tool_mask")))]
        self.log(f"{L.TOOLUSE}/masks", _seg(_labels(img.shape[:2], masks)))
        self.log(f"{L.TOOLUSE}/functional_point", rr.Points2D(_pts(cor.data["use_point"]), colors=(230, 60, 200),
                                                              radii=4.0))
        if pre is not None:
            img_p = self.frames.read(pre.data["precontact_frame"])
            a, b = _pts(cor.data["use_point"]), _pts(cor.data["point"]) + [img.shape[1], 0]
            self.log(L.CORRESPOND, _jpeg(_side_by_side(img, img_p), self.q))
            self.log(f"{L.CORRESPOND}/link", rr.LineStrips2D([np.vstack([a, b])], colors=(230, 60, 200),
                                                             labels=cor.data["method"]))

    def log_grasps(self) -> None:
        if (ge := self.ok("grasp_eval")) is None or (pre := self.ok("precontact")) is None:
            return
        img = self.frames.read(pre.data["precontact_frame"])
        fx, fy, cx, cy = ge.data["intrinsics"]
        mm = cv2.imdecode(np.frombuffer(ge.blob("depth_mm"), np.uint8), cv2.IMREAD_UNCHANGED)
        v, u = np.nonzero(mm)
        z = mm[v, u].astype(np.float64) / 1000.0
        self.log(L.GRASP, rr.ViewCoordinates.RDF)
        self.log(f"{L.GRASP}/cloud", rr.Points3D(np.stack([(u - cx) * z / fx, (v - cy) * z / fy, z], 1),
                                                 colors=img[v, u, ::-1], radii=0.001))
        self.log(L.GRASPS2D, _jpeg(img, self.q))
        for mode, grasps in ge.data["grasps"].items():
            if not (grasps := grasps[:GRASPS_DRAWN]):
                continue
            col, labels = GRASP_RGB.get(mode, OBJECT_RGB), [f"{mode} #{i} {g['score']:.2f}" for i, g in enumerate(grasps)]
            px = np.asarray([g["contacts_px"] for g in grasps], np.float64)
            self.log(f"{L.GRASPS2D}/{mode}", rr.LineStrips2D(px, colors=col, radii=0.8, labels=labels, show_labels=False))
            self.log(f"{L.GRASPS2D}/{mode}/contacts", rr.Points2D(px.reshape(-1, 2), colors=col, radii=2.0))
            boxes = [gripper_boxes_3d(g["position_m"], g["rotation"], g["width_m"]) for g in grasps]
            self.log(f"{L.GRASP}/{mode}/gripper", rr.Boxes3D(
                centers=np.concatenate([b[0] for b in boxes]), half_sizes=np.concatenate([b[1] for b in boxes]),
                quaternions=[rr.Quaternion(xyzw=q) for b in boxes for q in b[2]], colors=col,
                labels=[lab for lab in labels for _ in range(3)], show_labels=False))
            pos = np.asarray([g["position_m"] for g in grasps], np.float64)
            appr = np.asarray([np.asarray(g["rotation"])[:, 2] for g in grasps], np.float64) * 0.06
            self.log(f"{L.GRASP}/{mode}/approach", rr.Arrows3D(origins=pos - appr, vectors=appr, colors=col))
            self.log(f"{L.GRASP}/{mode}/contacts", rr.Points3D(
                np.asarray([g["contacts_m"] for g in grasps], np.float64).reshape(-1, 3), colors=col, radii=0.002))

    def log_all(self) -> None:
        self.log_card()
        self.log_numbers()
        region = self.focus()
        self.log_contact(region)
        self.log_precontact(region)
        self.log_crop()
        self.log_series()
        self.log_window()
        self.log_tooluse()
        self.log_grasps()


