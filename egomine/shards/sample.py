"""One mined training sample: an object crop, its affordance label map, optional depth, metadata.

Label maps are uint8: 0 is background and value ``i + 1`` is ``meta["affordances"][i]``.
Depth is a 16-bit single-channel PNG (relative depth, larger = farther unless the producer's
``meta["depth_units"]`` says otherwise).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from egomine.fileio import canonical_json

META_FIELDS = ("sample_id", "noun", "affordances", "video_id", "frames", "points", "boxes", "crop_box",
               "quality", "scores", "stage_keys")
# Attachments are images too (so viewers show them); their format is read from the magic bytes.
IMAGE_MAGIC = {b"\xff\xd8\xff": "jpeg", b"\x89PNG\r\n\x1a\n": "png"}


@dataclass
class Sample:
    """A sample as stored in a shard. ``shard`` is the sha256 of the shard it was read from (not stored)."""

    sample_id: str
    meta: dict[str, Any]
    image_jpeg: bytes
    label_png: bytes
    depth_png: bytes | None = None
    attachments: dict[str, bytes] = field(default_factory=dict)
    shard: str | None = field(default=None, compare=False)

    @property
    def affordances(self) -> list[str]:
        return list(self.meta.get("affordances", []))

    def image(self) -> np.ndarray:
        """The crop as uint8 BGR HxWx3."""
        return decode_image(self.image_jpeg, cv2.IMREAD_COLOR, f"sample {self.sample_id} image")

    def label(self) -> np.ndarray:
        """The label map as uint8 HxW."""
        return decode_label_png(self.label_png, f"sample {self.sample_id} label")

    def depth(self) -> np.ndarray | None:
        """The depth map as uint16 HxW, or None."""
        if self.depth_png is None:
            return None
        return decode_image(self.depth_png, cv2.IMREAD_UNCHANGED, f"sample {self.sample_id} depth")


def image_format(data: bytes) -> str:
    """'jpeg' or 'png' from the magic bytes; ValueError for anything else."""
    for magic, fmt in IMAGE_MAGIC.items():
        if data.startswith(magic):
            return fmt
    raise ValueError("not a JPEG or PNG image")


def decode_image(data: bytes, flags: int, what: str) -> np.ndarray:
    img = cv2.imdecode(np.frombuffer(data, np.uint8), flags) if data else None
    if img is None:
        raise ValueError(f"{what}: cannot decode image bytes")
    return img


def decode_label_png(data: bytes, what: str = "label") -> np.ndarray:
    """Decode a label PNG to uint8 HxW (refuses colour or 16-bit labels)."""
    label = decode_image(data, cv2.IMREAD_UNCHANGED, what)
    if label.ndim != 2 or label.dtype != np.uint8:
        raise ValueError(f"{what}: label map must be 8-bit single channel, got {label.dtype} {label.shape}")
    return label


def make_label_map(shape: tuple[int, int], masks: Sequence[np.ndarray]) -> np.ndarray:
    """Label map with value ``i + 1`` where ``masks[i]`` is set, 0 elsewhere.

    Masks are expected to be disjoint. Where they are not, the LATER mask wins: masks come in
    the order of ``meta["affordances"]`` (grasp first, then the functional part), and a pixel
    both claim is labelled functional so that a graspable region never contains a contested
    pixel (a robot must not grasp the blade).
    """
    if len(masks) > 255:
        raise ValueError(f"at most 255 masks fit a uint8 label map, got {len(masks)}")
    label = np.zeros(shape, np.uint8)
    for i, mask in enumerate(masks):
        if mask.shape != tuple(shape):
            raise ValueError(f"mask {i} has shape {mask.shape}, expected {tuple(shape)}")
        label[mask.astype(bool)] = i + 1
    return label


def encode_png(img: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise ValueError(f"cannot encode a {img.dtype} {img.shape} array as PNG")
    return buf.tobytes()


def encode_jpeg(img: np.ndarray, quality: int = 95) -> bytes:
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError(f"cannot encode a {img.dtype} {img.shape} array as JPEG")
    return buf.tobytes()


def meta_json(meta: dict[str, Any], sample_id: str) -> bytes:
    """Canonical JSON of a sample's metadata (clear error if it is not JSON-serialisable)."""
    try:
        return canonical_json(meta)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"sample {sample_id}: metadata is not JSON-serialisable: {exc}") from exc


def encode_sample(
    sample_id: str,
    meta: dict[str, Any],
    image_bgr: np.ndarray,
    label: np.ndarray,
    depth: np.ndarray | None = None,
    attachments: dict[str, np.ndarray | bytes] | None = None,
    *,
    jpeg_quality: int = 95,
) -> Sample:
    """Build a Sample from arrays: BGR crop, uint8 label map, optional uint16 depth, image attachments.

    ``meta`` gets ``sample_id`` filled in; the label map's largest value must name an affordance.
    """
    h, w = image_bgr.shape[:2]
    if image_bgr.ndim != 3 or image_bgr.shape[2] != 3 or image_bgr.dtype != np.uint8:
        raise ValueError(f"sample {sample_id}: image must be uint8 HxWx3, got {image_bgr.dtype} {image_bgr.shape}")
    if label.shape != (h, w) or label.dtype != np.uint8:
        raise ValueError(f"sample {sample_id}: label must be uint8 {h}x{w}, got {label.dtype} {label.shape}")
    meta = {**meta, "sample_id": sample_id}
    n_aff = len(meta.get("affordances", []))
    if int(label.max(initial=0)) > n_aff:
        raise ValueError(f"sample {sample_id}: label value {int(label.max())} but only {n_aff} affordances")
    depth_png = None
    if depth is not None:
        if depth.shape != (h, w) or depth.dtype != np.uint16:
            raise ValueError(f"sample {sample_id}: depth must be uint16 {h}x{w}, got {depth.dtype} {depth.shape}")
        depth_png = encode_png(depth)
    att: dict[str, bytes] = {}
    for name, value in (attachments or {}).items():
        att[name] = value if isinstance(value, bytes) else encode_jpeg(value, jpeg_quality)
    meta_json(meta, sample_id)
    return Sample(sample_id, meta, encode_jpeg(image_bgr, jpeg_quality), encode_png(label), depth_png, att)


def load_meta(data: bytes, where: str) -> dict[str, Any]:
    meta = json.loads(data.decode("utf-8"))
    if not isinstance(meta, dict) or not isinstance(meta.get("sample_id"), str):
        raise ValueError(f"{where}: metadata is not an object with a sample_id")
    return meta
