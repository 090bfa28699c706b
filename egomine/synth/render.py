"""Compositing of planar layers and hands into a 456x256 BGR frame, plus the image degradations."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from egomine.synth.camera import HEIGHT, WIDTH

SIZE = (WIDTH, HEIGHT)


@dataclass(frozen=True)
class Layer:
    """A textured planar patch: ``bgr`` and ``label`` (0 = transparent) mapped to the image by H."""

    bgr: np.ndarray
    label: np.ndarray
    H: np.ndarray


def warp_label(label: np.ndarray, H: np.ndarray) -> np.ndarray:
    """Label map of a layer in the image (nearest neighbour: GT masks keep exact label values)."""
    return cv2.warpPerspective(label, H, SIZE, flags=cv2.INTER_NEAREST, borderValue=0)


def composite(canvas: np.ndarray, layer: Layer) -> None:
    """Paint a layer over ``canvas`` (float32 HxWx3) with an anti-aliased alpha edge, in place."""
    colour = cv2.warpPerspective(layer.bgr, layer.H, SIZE, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    alpha = cv2.warpPerspective((layer.label > 0).astype(np.float32), layer.H, SIZE, flags=cv2.INTER_LINEAR)
    a = alpha[..., None]
    canvas *= 1.0 - a
    canvas += a * colour.astype(np.float32)


@dataclass(frozen=True)
class HandPose:
    """An image-space hand: palm centre, unit pointing direction (wrist -> fingers), size, arm entry."""

    palm: tuple[float, float]
    direction: tuple[float, float]
    scale: float  # palm half-length in px
    entry: tuple[float, float]  # where the arm enters the frame (on or beyond the border)
    arm_scale: float = 1.0


def hand_masks(h: HandPose) -> tuple[np.ndarray, np.ndarray]:
    """(hand, arm) uint8 masks of a hand: palm + fingers + thumb, and forearm from the border to the wrist."""
    hand = np.zeros((HEIGHT, WIDTH), np.uint8)
    arm = np.zeros_like(hand)
    p, d, s = np.array(h.palm), np.array(h.direction), h.scale
    n = np.array([-d[1], d[0]])  # across the palm
    q = 16.0  # sub-pixel precision of the polygon drawing (shift = 4)

    def pt(v: np.ndarray) -> tuple[int, int]:
        return int(round(v[0] * q)), int(round(v[1] * q))

    angle = float(np.degrees(np.arctan2(d[1], d[0])))
    cv2.ellipse(hand, pt(p), (int(s * q), int(0.8 * s * q)), angle, 0, 360, 255, -1, cv2.LINE_8, 4)
    for k, off in enumerate((-0.6, -0.2, 0.2, 0.6)):
        base = p + 0.7 * s * d + off * s * n
        length = s * (1.0 if k in (1, 2) else 0.8)
        cv2.line(hand, pt(base), pt(base + length * d), 255, max(2, int(0.32 * s)), cv2.LINE_8, 4)
    thumb = p + 0.1 * s * d + 0.75 * s * n
    cv2.line(hand, pt(thumb), pt(thumb + 0.7 * s * (d + n) / np.sqrt(2)), 255, max(2, int(0.34 * s)),
             cv2.LINE_8, 4)
    wrist = p - 0.8 * s * d
    cv2.line(arm, pt(np.array(h.entry)), pt(wrist), 255, max(3, int(1.3 * s * h.arm_scale)), cv2.LINE_8, 4)
    arm[hand > 0] = 0
    return hand, arm


def paint_skin(canvas: np.ndarray, mask: np.ndarray, skin: tuple[int, int, int], shade: float) -> None:
    """Paint skin colour (with soft shading towards the edges) through ``mask``, in place."""
    m = mask.astype(np.float32) / 255.0
    soft = cv2.GaussianBlur(m, (0, 0), 2.0)
    colour = np.array(skin, np.float32) * (0.75 + 0.25 * soft * shade)[..., None]
    a = cv2.GaussianBlur(m, (0, 0), 0.6)[..., None]
    canvas *= 1.0 - a
    canvas += a * colour


def motion_blur(img: np.ndarray, dx: float, dy: float) -> np.ndarray:
    """Linear motion blur along (dx, dy) px (the image motion during the exposure)."""
    length = float(np.hypot(dx, dy))
    if length < 1.0:
        return img
    k = int(np.ceil(length)) | 1
    kernel = np.zeros((k, k), np.float32)
    c = k // 2
    ux, uy = dx / length, dy / length
    for t in np.linspace(-length / 2, length / 2, 2 * k):
        kernel[int(round(c + t * uy)), int(round(c + t * ux))] += 1
    return cv2.filter2D(img, -1, kernel / kernel.sum(), borderType=cv2.BORDER_REPLICATE)


def finish(canvas: np.ndarray, gain: float, blur: tuple[float, float]) -> np.ndarray:
    """Apply lighting gain and motion blur and quantise to uint8 BGR."""
    img = np.clip(canvas * gain, 0, 255).astype(np.uint8)
    return motion_blur(img, *blur)
