"""DINOv2 point correspondence between two object boxes (``transformers`` Dinov2Model).

Each box is cropped, resized so its longest side is ``crop_size`` with both sides whole multiples of
the patch size (aspect kept), and embedded; the patch tokens form an L2-normalised feature map.
The source point's feature is bilinearly interpolated on the source map, compared by cosine
similarity with every target patch, and the best patch is refined to sub-patch precision by a
parabola through its neighbours along each axis. A mutual check maps the found location back: when
it lands farther than ``mutual_tol`` patches from the source point the score is multiplied by
``mutual_penalty``.

Grid coordinates: patch ``(i, j)`` is centred at grid ``(u=j, v=i)``; a frame pixel ``x`` of a crop
starting at pixel ``x0`` with width ``cw`` over ``gw`` patches sits at ``u = (x - x0 + 0.5) * gw / cw - 0.5``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from egomine.backends.base import CorrespondResult
from egomine.backends.hf_common import (
    IMAGENET_MEAN,
    IMAGENET_STD,
    check_image,
    load_model,
    normalise_chw,
    placement,
    preprocessor_config,
    resize_rgb,
    to_tensor,
    weights_dir,
)
from egomine.backends.registry import register
from egomine.types import Box, Point


@dataclass(frozen=True)
class CropGeometry:
    """Where a feature map lies in its frame: the integer crop and the patch grid over it."""

    x0: int
    y0: int
    width: int  # crop size in frame pixels
    height: int
    grid_w: int  # patches across / down
    grid_h: int

    @property
    def patch_px(self) -> float:
        """Side of one patch in frame pixels (the larger of the two axes)."""
        return max(self.width / self.grid_w, self.height / self.grid_h)

    def to_grid(self, p: Point) -> tuple[float, float]:
        return (
            (p[0] - self.x0 + 0.5) * self.grid_w / self.width - 0.5,
            (p[1] - self.y0 + 0.5) * self.grid_h / self.height - 0.5,
        )

    def to_frame(self, u: float, v: float) -> Point:
        return (
            (u + 0.5) * self.width / self.grid_w - 0.5 + self.x0,
            (v + 0.5) * self.height / self.grid_h - 0.5 + self.y0,
        )


def _bilinear(fmap: np.ndarray, u: float, v: float) -> np.ndarray:
    """Feature at grid ``(u, v)`` (clamped into the grid), L2-normalised."""
    gh, gw = fmap.shape[:2]
    u, v = min(max(u, 0.0), gw - 1.0), min(max(v, 0.0), gh - 1.0)
    j0, i0 = min(int(u), gw - 2) if gw > 1 else 0, min(int(v), gh - 2) if gh > 1 else 0
    j1, i1 = min(j0 + 1, gw - 1), min(i0 + 1, gh - 1)
    a, b = u - j0, v - i0
    f = (
        (1 - a) * (1 - b) * fmap[i0, j0]
        + a * (1 - b) * fmap[i0, j1]
        + (1 - a) * b * fmap[i1, j0]
        + a * b * fmap[i1, j1]
    )
    return f / max(float(np.linalg.norm(f)), 1e-12)


def _peak(sim: np.ndarray) -> tuple[float, float, float]:
    """Sub-patch ``(u, v)`` of the maximum of ``sim`` (parabola per axis) and the maximum itself."""
    i, j = np.unravel_index(int(np.argmax(sim)), sim.shape)
    off = []
    for line, k in ((sim[i, :], j), (sim[:, j], i)):
        d = 0.0
        if 0 < k < len(line) - 1:
            lft, c, rgt = line[k - 1], line[k], line[k + 1]
            den = lft - 2 * c + rgt
            if den < 0:
                d = float(np.clip(0.5 * (lft - rgt) / den, -0.5, 0.5))
        off.append(d)
    return j + off[0], i + off[1], float(sim[i, j])


class Dinov2Corresponder:
    """Map a point from one object box to another by DINOv2 patch-feature similarity."""

    def __init__(
        self,
        weights: str | None,
        *,
        device: str = "auto",
        dtype: str = "auto",
        crop_size: int = 224,
        mutual_tol: float = 1.5,
        mutual_penalty: float = 0.5,
    ):
        self.where = placement(device, dtype, "correspond")
        self.model = load_model("Dinov2Model", weights, "correspond", self.where)
        pre = preprocessor_config(weights_dir(weights, "correspond"))
        self.mean = tuple(pre.get("image_mean", IMAGENET_MEAN))
        self.std = tuple(pre.get("image_std", IMAGENET_STD))
        self.patch = int(self.model.config.patch_size)
        self.crop_size = int(crop_size)
        self.mutual_tol = float(mutual_tol)
        self.mutual_penalty = float(mutual_penalty)

    def geometry(self, image: np.ndarray, box: Box) -> CropGeometry:
        """The integer crop of ``box`` (clipped to the frame) and its patch grid."""
        h, w = image.shape[:2]
        if not all(math.isfinite(c) for c in box) or box[2] < box[0] or box[3] < box[1]:
            raise ValueError(f"correspond: invalid box {box}")
        x0, y0 = max(0, math.floor(box[0])), max(0, math.floor(box[1]))
        x1, y1 = min(w, math.ceil(box[2]) + 1), min(h, math.ceil(box[3]) + 1)
        if x1 - x0 < 2 or y1 - y0 < 2:
            raise ValueError(f"correspond: box {box} leaves under 2x2 pixels inside the {w}x{h} frame")
        cw, ch = x1 - x0, y1 - y0
        scale = self.crop_size / (self.patch * max(cw, ch))
        return CropGeometry(x0, y0, cw, ch, max(1, round(cw * scale)), max(1, round(ch * scale)))

    def features(self, image: np.ndarray, box: Box) -> tuple[np.ndarray, CropGeometry]:
        """L2-normalised patch features ``(grid_h, grid_w, D)`` of the crop, and its geometry."""
        import torch

        check_image(image, "correspond image")
        g = self.geometry(image, box)
        crop = image[g.y0 : g.y0 + g.height, g.x0 : g.x0 + g.width]
        chw = normalise_chw(
            resize_rgb(crop, g.grid_w * self.patch, g.grid_h * self.patch), self.mean, self.std
        )
        with torch.inference_mode():
            tokens = self.model(pixel_values=to_tensor(chw, self.where)).last_hidden_state[0]
            # Patch tokens are the last grid_h*grid_w (after CLS and any register tokens).
            patches = tokens[-g.grid_h * g.grid_w :].float()
            patches = torch.nn.functional.normalize(patches, dim=-1)
        return patches.cpu().numpy().reshape(g.grid_h, g.grid_w, -1), g

    def correspondence(self, src_image: np.ndarray, src_box: Box, dst_image: np.ndarray, dst_box: Box) -> PatchField:
        """Both crops' patch features; a point is mapped by its nearest neighbour (``PatchField.map``)."""
        fs, gs = self.features(src_image, src_box)
        fd, gd = self.features(dst_image, dst_box)
        return PatchField(fs, gs, fd, gd, self.mutual_tol, self.mutual_penalty)

    def match_point(
        self,
        src_image: np.ndarray,
        src_box: Box,
        src_point: Point,
        dst_image: np.ndarray,
        dst_box: Box,
    ) -> CorrespondResult:
        """``src_point`` (in ``src_box``) mapped into ``dst_image`` pixels inside ``dst_box``."""
        return self.correspondence(src_image, src_box, dst_image, dst_box).map(src_point)


@dataclass
class PatchField:
    """Two views' patch features: every point has a nearest neighbour, so there is always evidence."""

    fs: np.ndarray
    gs: CropGeometry
    fd: np.ndarray
    gd: CropGeometry
    mutual_tol: float
    mutual_penalty: float
    evidence: bool = True

    @property
    def score(self) -> float:
        """The mean best similarity of the source patches in the destination, clipped to [0, 1]."""
        best = (self.fs.reshape(-1, self.fs.shape[-1]) @ self.fd.reshape(-1, self.fd.shape[-1]).T).max(axis=1)
        return float(min(1.0, max(0.0, float(best.mean()))))

    def map(self, src_point: Point) -> CorrespondResult:
        fs, gs, fd, gd = self.fs, self.gs, self.fd, self.gd
        q = _bilinear(fs, *gs.to_grid(src_point))
        u, v, sim = _peak(fd @ q)
        back = _bilinear(fd, u, v)
        bu, bv, _ = _peak(fs @ back)
        bx, by = gs.to_frame(bu, bv)
        err = math.hypot(bx - src_point[0], by - src_point[1])
        ok = err <= self.mutual_tol * gs.patch_px
        score = max(0.0, min(1.0, sim)) * (1.0 if ok else self.mutual_penalty)
        x, y = gd.to_frame(u, v)
        return CorrespondResult(
            point=(float(x), float(y)),
            score=score,
            method="dinov2_nn",
            extra={
                "similarity": sim,
                "mutual_ok": bool(ok),
                "mutual_error_px": err,
                "src_patch_px": gs.patch_px,
                "dst_patch_px": gd.patch_px,
            },
        )


@register(
    "correspond",
    "dinov2",
    needs_weights=True,
    description="DINOv2 patch-feature nearest neighbour with sub-patch refinement and mutual check",
)
def make_dinov2(weights: str | None, **config: Any) -> Dinov2Corresponder:
    return Dinov2Corresponder(weights, **config)
