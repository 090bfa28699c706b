"""SAM and SAM-HQ prompted segmentation (``transformers`` SamModel / SamHQModel), predictor pattern.

Coordinate convention (the one of segment-anything's ``SamPredictor`` / ``ResizeLongestSide``):
the frame is resized so its longest side is ``S`` (``vision_config.image_size``, 1024 for the
released models) with ``new = int(old * S / max(H, W) + 0.5)``, normalised with the ImageNet mean/std
and zero-padded at the bottom and right to ``S x S``. Prompt points and box corners (OpenCV pixels,
integer = pixel centre) are scaled by ``(new_w / W, new_h / H)``; the model's prompt encoder then adds
0.5 itself to reach continuous coordinates. Low-res mask logits (``S/4``) are upsampled to ``S x S``,
cropped to ``new_h x new_w``, upsampled to ``H x W`` (bilinear) and thresholded at 0.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from egomine.backends.base import SegmentResult, check_prompt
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
from egomine.types import Box

Prompt = Mapping[str, Any]  # {"points": (N,2), "labels": (N,), "box": (x1,y1,x2,y2)}; any may be absent


def resized_shape(height: int, width: int, longest: int) -> tuple[int, int]:
    """``(new_h, new_w)`` of SAM's ResizeLongestSide for a ``height x width`` frame."""
    scale = longest / max(height, width)
    return int(height * scale + 0.5), int(width * scale + 0.5)


class SamSegmenter:
    """Embed a frame once (:meth:`set_image`), then decode any number of point/box prompts on it."""

    def __init__(
        self,
        weights: str | None,
        *,
        hq: bool = False,
        device: str = "auto",
        dtype: str = "auto",
        mask_threshold: float = 0.0,
    ):
        self.capability = "segment"
        self.hq = hq
        self.where = placement(device, dtype, "segment")
        self.model = load_model("SamHQModel" if hq else "SamModel", weights, "segment", self.where)
        pre = preprocessor_config(weights_dir(weights, "segment"))
        self.mean = tuple(pre.get("image_mean", IMAGENET_MEAN))
        self.std = tuple(pre.get("image_std", IMAGENET_STD))
        self.size = int(self.model.config.vision_config.image_size)
        self.mask_threshold = float(mask_threshold)
        self._emb: Any = None
        self._inter: Any = None
        self.original_size: tuple[int, int] | None = None  # (H, W) of the frame set
        self.input_size: tuple[int, int] | None = None  # (new_h, new_w) inside the padded square

    def preprocess(self, image: np.ndarray) -> np.ndarray:
        """The ``3 x S x S`` float32 model input for a BGR frame (resize, normalise, pad)."""
        h, w = image.shape[:2]
        nh, nw = resized_shape(h, w, self.size)
        chw = normalise_chw(resize_rgb(image, nw, nh), self.mean, self.std)
        out = np.zeros((3, self.size, self.size), np.float32)
        out[:, :nh, :nw] = chw
        return out

    def set_image(self, image: np.ndarray) -> None:
        """Compute and cache the image embedding of ``image`` (uint8 BGR HxWx3)."""
        import torch

        check_image(image, "segment.set_image")
        pixels = to_tensor(self.preprocess(image), self.where)
        with torch.inference_mode():
            if self.hq:
                self._emb, self._inter = self.model.get_image_embeddings(pixels)
            else:
                self._emb = self.model.get_image_embeddings(pixels)
        self.original_size = image.shape[:2]
        self.input_size = resized_shape(image.shape[0], image.shape[1], self.size)

    def to_model_coords(self, points: np.ndarray) -> np.ndarray:
        """Frame pixels ``(..., 2)`` -> the model's input resolution (before the encoder's +0.5)."""
        self._need_image()
        (h, w), (nh, nw) = self.original_size, self.input_size
        return np.asarray(points, np.float64) * np.array([nw / w, nh / h])

    def predict(
        self,
        points: np.ndarray | None = None,
        labels: np.ndarray | None = None,
        box: Box | None = None,
        multimask: bool = True,
        mask_prior: np.ndarray | None = None,
        coarse: bool = False,  # SAM's cost does not depend on it
    ) -> SegmentResult:
        """The best mask (by predicted IoU) for one prompt: points with labels 1/0 and/or a box.

        ``mask_prior`` (where the object is known to lie) bounds the result: SAM's mask is cut to it
        unless that would leave nothing (then the prior is wrong, not SAM)."""
        res = self.predict_batch([{"points": points, "labels": labels, "box": box}], multimask)[0]
        if mask_prior is not None and (res.mask & mask_prior).any():
            res.mask = res.mask & mask_prior.astype(bool)
        return res

    def predict_batch(self, prompts: Sequence[Prompt], multimask: bool = True) -> list[SegmentResult]:
        """:meth:`predict` for many prompts on the cached embedding; prompts of one shape share a pass."""
        norm = [check_prompt(p.get("points"), p.get("labels"), p.get("box"), f"prompt {i}")
                for i, p in enumerate(prompts)]
        groups: dict[tuple[int, bool], list[int]] = {}
        for i, (pts, _, box) in enumerate(norm):
            groups.setdefault((len(pts), box is not None), []).append(i)
        results: list[SegmentResult | None] = [None] * len(norm)
        for idx in groups.values():
            for i, r in zip(idx, self._decode([norm[i] for i in idx], multimask), strict=True):
                results[i] = r
        return results  # type: ignore[return-value]

    def _need_image(self) -> None:
        if self._emb is None:
            raise RuntimeError("SamSegmenter: call set_image(image) before predicting")

    def _decode(self, group: list[tuple], multimask: bool) -> list[SegmentResult]:
        import torch
        import torch.nn.functional as F

        self._need_image()
        dev, k = self.where.device, len(group)
        kw: dict[str, Any] = {"image_embeddings": self._emb, "multimask_output": multimask}
        if len(group[0][0]):
            pts = np.stack([self.to_model_coords(g[0]) for g in group])[None]
            kw["input_points"] = torch.as_tensor(pts, dtype=self.where.dtype, device=dev)
            kw["input_labels"] = torch.as_tensor(np.stack([g[1] for g in group])[None], device=dev)
        if group[0][2] is not None:
            boxes = np.stack([self.to_model_coords(g[2].reshape(2, 2)).reshape(4) for g in group])[None]
            kw["input_boxes"] = torch.as_tensor(boxes, dtype=self.where.dtype, device=dev)
        if self.hq:
            kw["intermediate_embeddings"] = self._inter
        with torch.inference_mode():
            out = self.model(**kw)
            iou = out.iou_scores[0].float()  # (k, m)
            best = iou.argmax(dim=1)
            low = out.pred_masks[0].float()[torch.arange(k, device=dev), best]  # (k, s, s)
            (h, w), (nh, nw) = self.original_size, self.input_size
            up = F.interpolate(low[:, None], (self.size, self.size), mode="bilinear", align_corners=False)
            up = F.interpolate(up[..., :nh, :nw], (h, w), mode="bilinear", align_corners=False)[:, 0]
            masks = (up > self.mask_threshold).cpu().numpy()
        low_np, iou_np, best_np = low.cpu().numpy(), iou.cpu().numpy(), best.cpu().numpy()
        return [
            SegmentResult(
                mask=masks[j],
                score=float(np.clip(iou_np[j, best_np[j]], 0.0, 1.0)),
                low_res_logits=low_np[j],
                extra={"iou_predictions": iou_np[j].tolist(), "mask_index": int(best_np[j])},
            )
            for j in range(k)
        ]


@register("segment", "sam", needs_weights=True, description="Segment Anything (transformers SamModel)")
def make_sam(weights: str | None, **config: Any) -> SamSegmenter:
    return SamSegmenter(weights, hq=False, **config)


@register("segment", "sam_hq", needs_weights=True, description="SAM-HQ (transformers SamHQModel)")
def make_sam_hq(weights: str | None, **config: Any) -> SamSegmenter:
    return SamSegmenter(weights, hq=True, **config)
