"""Depth Anything monocular depth (``transformers`` AutoModelForDepthEstimation).

The frame is resized (aspect kept, bicubic) so both sides are at least ``input_size`` and whole
multiples of the patch size (the DPT "lower bound" rule of the reference processor), normalised with
the ImageNet mean/std, and the prediction is upsampled back to the frame (bilinear). Relative models
predict affine-invariant *disparity* (larger = nearer); :meth:`predict` turns it into relative depth
in [0, 1] with larger = farther (``1 - normalised disparity``), as the DepthEstimator interface asks.
Metric models (``depth_estimation_type: metric``) already predict metres and are returned as is.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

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


def input_shape(height: int, width: int, input_size: int, multiple: int) -> tuple[int, int]:
    """``(h, w)`` for the model: the shorter side scaled to ``input_size``, each side rounded to
    ``multiple`` (up where rounding would fall below ``input_size``), as DPT's lower-bound resize."""
    scale = input_size / min(height, width)

    def side(n: int) -> int:
        v = n * scale
        r = round(v / multiple) * multiple
        return max(multiple, r if r >= input_size else math.ceil(v / multiple) * multiple)

    return side(height), side(width)


class DepthAnythingEstimator:
    """Per-frame depth at the frame's resolution (float32 HxW, larger = farther)."""

    source = "depth-anything"  # meta["depth_source"] of the shards it makes

    def __init__(
        self, weights: str | None, *, device: str = "auto", dtype: str = "auto", input_size: int = 518
    ):
        self.where = placement(device, dtype, "depth")
        self.model = load_model("AutoModelForDepthEstimation", weights, "depth", self.where)
        pre = preprocessor_config(weights_dir(weights, "depth"))
        self.mean = tuple(pre.get("image_mean", IMAGENET_MEAN))
        self.std = tuple(pre.get("image_std", IMAGENET_STD))
        patch = getattr(self.model.config, "patch_size", 14)
        self.patch = int(patch[0] if isinstance(patch, list | tuple) else patch)
        self.input_size = int(input_size)
        self.metric = getattr(self.model.config, "depth_estimation_type", "relative") == "metric"

    def raw(self, image: np.ndarray) -> np.ndarray:
        """The model's own output (disparity or metres) upsampled to the frame, float32 HxW."""
        import torch
        import torch.nn.functional as F

        check_image(image, "depth image")
        h, w = image.shape[:2]
        ih, iw = input_shape(h, w, self.input_size, self.patch)
        chw = normalise_chw(resize_rgb(image, iw, ih, cubic=True), self.mean, self.std)
        with torch.inference_mode():
            pred = self.model(pixel_values=to_tensor(chw, self.where)).predicted_depth.float()
            pred = F.interpolate(pred[:, None], (h, w), mode="bilinear", align_corners=False)[0, 0]
        return pred.cpu().numpy().astype(np.float32)

    def predict(self, image: np.ndarray) -> np.ndarray:
        """Depth of ``image``: metres for metric models, else relative depth in [0, 1] (1 = farthest)."""
        d = self.raw(image)
        if self.metric:
            return d
        lo, hi = float(d.min()), float(d.max())
        if hi - lo < 1e-12:
            return np.zeros_like(d)
        return (1.0 - (d - lo) / (hi - lo)).astype(np.float32)


@register("depth", "depth_anything", needs_weights=True, description="Depth Anything (relative or metric)")
def make_depth_anything(weights: str | None, **config: Any) -> DepthAnythingEstimator:
    return DepthAnythingEstimator(weights, **config)
