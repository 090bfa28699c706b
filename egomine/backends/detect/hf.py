"""OWLv2 open-vocabulary detection (``transformers`` Owlv2ForObjectDetection).

OWLv2 sees the frame padded at the bottom and right to a square of side ``S = max(H, W)`` (grey,
``pad_value`` 0.5 as in the original OWL-ViT v2 code) and resized to the model's input size. Its
boxes are ``(cx, cy, w, h)`` normalised by ``S`` in continuous coordinates (0 = the frame's top-left
edge), so frame pixels (origin at the top-left pixel's centre) are ``value * S - 0.5``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from egomine.backends.base import Detection
from egomine.backends.hf_common import (
    CLIP_MEAN,
    CLIP_STD,
    check_image,
    load_model,
    load_tokenizer,
    normalise_chw,
    placement,
    preprocessor_config,
    resize_rgb,
    to_tensor,
    weights_dir,
)
from egomine.backends.registry import register


def boxes_to_frame(cxcywh: np.ndarray, height: int, width: int) -> np.ndarray:
    """OWLv2 ``(N, 4)`` normalised centre boxes -> ``x1, y1, x2, y2`` frame pixels, clipped to the frame."""
    s = float(max(height, width))
    b = np.asarray(cxcywh, np.float64).reshape(-1, 4)
    xyxy = np.concatenate([b[:, :2] - b[:, 2:] / 2, b[:, :2] + b[:, 2:] / 2], axis=1) * s - 0.5
    lim = np.array([width, height, width, height], np.float64) - 0.5
    return np.clip(xyxy, -0.5, lim)


def nms(boxes: np.ndarray, scores: np.ndarray, iou: float) -> np.ndarray:
    """Indices kept by greedy non-maximum suppression, highest score first."""
    order = np.argsort(-scores, kind="stable")
    area = np.clip(boxes[:, 2] - boxes[:, 0], 0, None) * np.clip(boxes[:, 3] - boxes[:, 1], 0, None)
    keep: list[int] = []
    while len(order):
        i, rest = order[0], order[1:]
        keep.append(int(i))
        xy1 = np.maximum(boxes[i, :2], boxes[rest, :2])
        xy2 = np.minimum(boxes[i, 2:], boxes[rest, 2:])
        inter = np.prod(np.clip(xy2 - xy1, 0, None), axis=1)
        ov = inter / np.maximum(area[i] + area[rest] - inter, 1e-12)
        order = rest[ov <= iou]
    return np.asarray(keep, np.int64)


class Owlv2Detector:
    """Text-queried boxes: one label per box (its best query), per-label NMS, frame pixels."""

    def __init__(
        self,
        weights: str | None,
        *,
        device: str = "auto",
        dtype: str = "auto",
        pad_value: float = 0.5,
        nms_iou: float | None = 0.5,
        max_detections: int = 100,
    ):
        self.where = placement(device, dtype, "detect")
        self.model = load_model("Owlv2ForObjectDetection", weights, "detect", self.where)
        self.tokenizer = load_tokenizer(weights, "detect")
        pre = preprocessor_config(weights_dir(weights, "detect"))
        self.mean = tuple(pre.get("image_mean", CLIP_MEAN))
        self.std = tuple(pre.get("image_std", CLIP_STD))
        self.size = int(self.model.config.vision_config.image_size)
        self.max_len = int(self.model.config.text_config.max_position_embeddings)
        self.pad_value = float(pad_value)
        self.nms_iou = nms_iou
        self.max_detections = int(max_detections)

    def preprocess(self, image: np.ndarray) -> np.ndarray:
        """``3 x size x size``: the frame padded to a square (bottom/right), resized, normalised."""
        h, w = image.shape[:2]
        s = max(h, w)
        sq = np.full((s, s, 3), round(self.pad_value * 255), np.uint8)
        sq[:h, :w] = image
        return normalise_chw(resize_rgb(sq, self.size, self.size), self.mean, self.std)

    def raw(self, image: np.ndarray, queries: list[str]) -> tuple[np.ndarray, np.ndarray]:
        """Per-patch query scores ``(P, Q)`` (sigmoid) and normalised boxes ``(P, 4)``."""
        import torch

        check_image(image, "detect image")
        if not queries or not all(isinstance(q, str) and q.strip() for q in queries):
            raise ValueError(f"detect: queries must be non-empty strings, got {queries!r}")
        tok = self.tokenizer(
            queries, padding="max_length", truncation=True, max_length=self.max_len, return_tensors="pt"
        )
        with torch.inference_mode():
            out = self.model(
                input_ids=tok["input_ids"].to(self.where.device),
                attention_mask=tok["attention_mask"].to(self.where.device),
                pixel_values=to_tensor(self.preprocess(image), self.where),
            )
            scores = torch.sigmoid(out.logits[0].float()).cpu().numpy()
            boxes = out.pred_boxes[0].float().cpu().numpy()
        return scores, boxes

    def detect(self, image: np.ndarray, queries: list[str], threshold: float) -> list[Detection]:
        """Boxes scoring above ``threshold`` for any query, best first, in frame pixels."""
        scores, boxes = self.raw(image, queries)
        label = scores.argmax(axis=1)
        best = scores[np.arange(len(scores)), label]
        keep = np.flatnonzero(best > threshold)
        xyxy = boxes_to_frame(boxes[keep], image.shape[0], image.shape[1])
        # A box wholly inside the square padding clips to nothing: not a detection in this frame.
        inside = (xyxy[:, 2] > xyxy[:, 0]) & (xyxy[:, 3] > xyxy[:, 1])
        xyxy, label, best = xyxy[inside], label[keep][inside], best[keep][inside]
        if self.nms_iou is not None and len(best):
            kept = [
                np.flatnonzero(label == c)[nms(xyxy[label == c], best[label == c], self.nms_iou)]
                for c in np.unique(label)
            ]
            sel = np.concatenate(kept)
            xyxy, label, best = xyxy[sel], label[sel], best[sel]
        order = np.argsort(-best, kind="stable")[: self.max_detections]
        return [Detection(tuple(float(v) for v in xyxy[i]), float(best[i]), queries[label[i]]) for i in order]


@register("detect", "owlv2", needs_weights=True, description="OWLv2 open-vocabulary detector (text queries)")
def make_owlv2(weights: str | None, **config: Any) -> Owlv2Detector:
    return Owlv2Detector(weights, **config)
