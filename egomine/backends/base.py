"""The interfaces each capability's backends implement.

Images are ``uint8`` BGR arrays ``HxWx3`` (OpenCV order) in source-frame pixels; points are
``(N, 2)`` float arrays of ``x, y`` in the same pixels; boxes are ``(x1, y1, x2, y2)``.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from egomine.types import Box, Point


@dataclass
class SegmentResult:
    mask: np.ndarray  # bool HxW in frame pixels
    score: float  # predicted quality in [0, 1] (IoU prediction for SAM, heuristic for classical)
    low_res_logits: np.ndarray | None = None  # kept for QA, model resolution
    extra: dict = field(default_factory=dict)


def check_prompt(points: np.ndarray | None, labels: np.ndarray | None, box: Box | None,
                 where: str = "prompt") -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """A segmenter prompt as ``(points (N, 2) float, labels (N,) int, box (4,) float or None)``:
    labels default to positive; ``ValueError`` naming ``where`` for a mismatch, a label other than
    0/1, no point and no box, or non-finite values."""
    pts = np.zeros((0, 2)) if points is None else np.asarray(points, np.float64).reshape(-1, 2)
    lab = np.ones(len(pts), np.int64) if labels is None else np.asarray(labels, np.int64).reshape(-1)
    b = None if box is None else np.asarray(box, np.float64).reshape(4)
    if len(lab) != len(pts):
        raise ValueError(f"{where}: {len(pts)} points but {len(lab)} labels")
    if not np.isin(lab, (0, 1)).all():
        raise ValueError(f"{where}: labels must be 1 (positive) or 0 (negative), got {lab.tolist()}")
    if len(pts) == 0 and b is None:
        raise ValueError(f"{where}: give at least one point or a box")
    if not np.isfinite(pts).all() or (b is not None and not np.isfinite(b).all()):
        raise ValueError(f"{where}: points and box must be finite")
    return pts, lab, b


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
        coarse: bool = False,  # no parts a few pixels wide to keep (a hand, not a tool): may cost less
    ) -> SegmentResult: ...


def predict_coarse(seg: Any, **prompt: Any) -> SegmentResult:
    """``seg.predict(**prompt, coarse=True)``, or without ``coarse`` for a third-party segmenter written
    before the keyword existed (it then costs what a fine region costs)."""
    params = inspect.signature(seg.predict).parameters
    takes = "coarse" in params or any(v.kind is inspect.Parameter.VAR_KEYWORD for v in params.values())
    return seg.predict(**prompt, coarse=True) if takes else seg.predict(**prompt)


# A corresponder's answer with no image evidence behind it: the point at the same relative place in
# the destination box (the classical backend's last resort when no model fits the matches).
BOX_POSITION = "normalised_position"


@dataclass
class CorrespondResult:
    point: Point  # in destination-frame pixels
    score: float  # similarity / inlier support in [0, 1]
    method: str  # which path produced it, e.g. "homography", "nn", "normalised_position"
    extra: dict = field(default_factory=dict)


@runtime_checkable
class Correspondence(Protocol):
    """What a corresponder found between two views of an object: ``map`` carries a point across.
    ``evidence`` is False when the images gave no model (the classical backend found too few
    consistent matches): every point would then come back as ``BOX_POSITION``, so a caller that
    would replace such a point need not compute it."""

    evidence: bool
    score: float  # the support of the correspondence as a whole in [0, 1]; a mapped point's may be lower

    def map(self, src_point: Point) -> CorrespondResult: ...


@dataclass
class PointwiseCorrespondence:
    """A corresponder that only answers points (``match_point``, as third-party backends written
    before ``correspondence`` do): every point is matched on its own, and there is always evidence."""

    backend: Any
    src_image: np.ndarray
    src_box: Box
    dst_image: np.ndarray
    dst_box: Box
    evidence: bool = True
    score: float = 1.0

    def map(self, src_point: Point) -> CorrespondResult:
        return self.backend.match_point(self.src_image, self.src_box, src_point, self.dst_image, self.dst_box)


def correspondence_of(backend: Any, src_image: np.ndarray, src_box: Box, dst_image: np.ndarray,
                      dst_box: Box) -> Correspondence:
    """``backend.correspondence(...)``, or a ``PointwiseCorrespondence`` over its ``match_point``."""
    if hasattr(backend, "correspondence"):
        return backend.correspondence(src_image, src_box, dst_image, dst_box)
    return PointwiseCorrespondence(backend, src_image, src_box, dst_image, dst_box)


@runtime_checkable
class Corresponder(Protocol):
    def correspondence(
        self, src_image: np.ndarray, src_box: Box, dst_image: np.ndarray, dst_box: Box
    ) -> Correspondence: ...

    def match_point(
        self,
        src_image: np.ndarray,
        src_box: Box,
        src_point: Point,
        dst_image: np.ndarray,
        dst_box: Box,
    ) -> CorrespondResult: ...  # correspondence(...).map(src_point)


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
