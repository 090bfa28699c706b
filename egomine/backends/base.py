"""The interfaces each capability's backends implement.

Images are ``uint8`` BGR arrays ``HxWx3`` (OpenCV order) in source-frame pixels; points are
``(N, 2)`` float arrays of ``x, y`` in the same pixels; boxes are ``(x1, y1, x2, y2)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from egomine.types import Box, Point


@dataclass
class SegmentResult:
    mask: np.ndarray  # bool HxW in frame pixels
    score: float  # predicted quality in [0, 1] (IoU prediction for SAM, heuristic for classical)
    low_res_logits: np.ndarray | None = None  # kept for QA, model resolution
    extra: dict = field(default_factory=dict)


@runtime_checkable
class Segmenter(Protocol):
    """Embed a frame once with :meth:`set_image`, then prompt it many times."""

    def set_image(self, image: np.ndarray) -> None: ...

    def predict(
        self,
        points: np.ndarray | None = None,
        labels: np.ndarray | None = None,  # 1 positive, 0 negative, one per point
        box: Box | None = None,
        multimask: bool = True,
        mask_prior: np.ndarray | None = None,  # bool HxW: the object is known to lie here
    ) -> SegmentResult: ...


@dataclass
class CorrespondResult:
    point: Point  # in destination-frame pixels
    score: float  # similarity / inlier support in [0, 1]
    method: str  # which path produced it, e.g. "homography", "nn", "normalised_position"
    extra: dict = field(default_factory=dict)


@runtime_checkable
class Corresponder(Protocol):
    def match_point(
        self,
        src_image: np.ndarray,
        src_box: Box,
        src_point: Point,
        dst_image: np.ndarray,
        dst_box: Box,
    ) -> CorrespondResult: ...


@dataclass
class Detection:
    box: Box
    score: float
    label: str


@runtime_checkable
class Detector(Protocol):
    def detect(self, image: np.ndarray, queries: list[str], threshold: float) -> list[Detection]: ...


@runtime_checkable
class DepthEstimator(Protocol):
    def predict(self, image: np.ndarray) -> np.ndarray: ...  # float32 HxW, larger = farther


@runtime_checkable
class TextEmbedder(Protocol):
    def embed(self, texts: list[str]) -> np.ndarray: ...  # float32 (N, D), L2-normalised
