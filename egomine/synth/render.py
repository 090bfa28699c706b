"""Compositing of planar layers and hands into a 456x256 BGR frame, plus the image degradations."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from egomine.synth.camera import HEIGHT, WIDTH

SIZE = (WIDTH, HEIGHT)


@dataclass(frozen=True)
class Layer:
    """A textured planar patch: ``bgr`` with its coverage ``alpha``, mapped to the image by H."""

    bgr: np.ndarray
    alpha: np.ndarray  # float32 coverage in [0, 1], same size as bgr
    H: np.ndarray


def _roi(src: np.ndarray, H: np.ndarray) -> tuple[int, int, int, int] | None:
    """Image rectangle (x0, y0, x1, y1) covering the warped source, or None if it misses the image."""
    h, w = src.shape[:2]
    corners = np.array([[[-1, -1], [w, -1], [w, h], [-1, h]]], np.float64)
    p = cv2.perspectiveTransform(corners, H)[0]
    x0, y0 = np.floor(p.min(0)).astype(int) - 1
    x1, y1 = np.ceil(p.max(0)).astype(int) + 2
    x0, y0, x1, y1 = max(0, x0), max(0, y0), min(WIDTH, x1), min(HEIGHT, y1)
    return (x0, y0, x1, y1) if x1 > x0 and y1 > y0 else None


def _warp(src: np.ndarray, H: np.ndarray, roi: tuple[int, int, int, int], flags: int, **kw) -> np.ndarray:
    """``src`` warped by H into the image rectangle ``roi`` only (warping small sprites is cheap)."""
    x0, y0, x1, y1 = roi
    T = np.array([[1.0, 0, -x0], [0, 1.0, -y0], [0, 0, 1.0]])
    return cv2.warpPerspective(src, T @ H, (x1 - x0, y1 - y0), flags=flags, **kw)


def warp_label(label: np.ndarray, H: np.ndarray) -> np.ndarray:
    """Label map of a layer in the image (nearest neighbour: GT masks keep exact label values)."""
    out = np.zeros((HEIGHT, WIDTH), np.uint8)
    roi = _roi(label, H)
    if roi is not None:
        out[roi[1]:roi[3], roi[0]:roi[2]] = _warp(label, H, roi, cv2.INTER_NEAREST, borderValue=0)
    return out


def composite(canvas: np.ndarray, layer: Layer) -> None:
    """Paint a layer over ``canvas`` (float32 HxWx3) with an anti-aliased alpha edge, in place."""
    roi = _roi(layer.alpha, layer.H)
    if roi is None:
        return
    colour = _warp(layer.bgr, layer.H, roi, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    a = _warp(layer.alpha, layer.H, roi, cv2.INTER_LINEAR)[..., None]
    view = canvas[roi[1]:roi[3], roi[0]:roi[2]]
    view *= 1.0 - a
    view += a * colour.astype(np.float32)


@dataclass(frozen=True)
class HandPose:
    """An image-space hand: palm centre, unit pointing direction (wrist -> fingers), size, arm entry."""

    palm: tuple[float, float]
    direction: tuple[float, float]
    scale: float  # palm half-length in px
    entry: tuple[float, float]  # where the arm enters the frame (on or beyond the border)
    arm_scale: float = 1.0
    thumb: float = 1.0  # +1: thumb on the +normal side of the hand axis, -1: the other side


def hand_masks(h: HandPose) -> tuple[np.ndarray, np.ndarray]:
    """(hand, arm) uint8 masks of a hand: palm + fingers + thumb, and forearm from the border to the wrist."""
    hand, _, arm = hand_parts(h)
    return hand, arm


def hand_parts(h: HandPose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(hand, fingers, arm) uint8 masks: the hand as in ``hand_masks``, its four fingers alone, the forearm."""
    hand = np.zeros((HEIGHT, WIDTH), np.uint8)
    fingers = np.zeros_like(hand)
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
        cv2.line(fingers, pt(base), pt(base + length * d), 255, max(2, int(0.32 * s)), cv2.LINE_8, 4)
    hand |= fingers
    n_t = n * h.thumb
    thumb = p + 0.1 * s * d + 0.75 * s * n_t
    cv2.line(hand, pt(thumb), pt(thumb + 0.7 * s * (d + n_t) / np.sqrt(2)), 255, max(2, int(0.34 * s)),
             cv2.LINE_8, 4)
    wrist = p - 0.8 * s * d
    cv2.line(arm, pt(np.array(h.entry)), pt(wrist), 255, max(3, int(1.3 * s * h.arm_scale)), cv2.LINE_8, 4)
    arm[hand > 0] = 0
    return hand, fingers, arm


def cast_shadow(canvas: np.ndarray, mask: np.ndarray, offset: tuple[int, int], strength: float) -> None:
    """Darken ``canvas`` under ``mask`` shifted by ``offset`` px and softened (a hand's shadow), in place."""
    x, y, w, h = cv2.boundingRect(mask)
    if w == 0:
        return
    pad = 16  # the blur's reach (about 3 sigma)
    x0, y0 = max(0, x + offset[0] - pad), max(0, y + offset[1] - pad)
    x1, y1 = min(WIDTH, x + w + offset[0] + pad), min(HEIGHT, y + h + offset[1] + pad)
    if x1 <= x0 or y1 <= y0:
        return
    M = np.float32([[1, 0, offset[0] - x0], [0, 1, offset[1] - y0]])
    m = cv2.warpAffine(mask, M, (x1 - x0, y1 - y0)).astype(np.float32) / 255.0
    m = cv2.GaussianBlur(m, (0, 0), 5.0)
    canvas[y0:y1, x0:x1] *= (1.0 - strength * m)[..., None]


@lru_cache(maxsize=64)
def _vignette_map(strength: float, cast: tuple[float, float, float]) -> np.ndarray:
    x = np.linspace(-1, 1, WIDTH, dtype=np.float32)[None, :]
    y = np.linspace(-1, 1, HEIGHT, dtype=np.float32)[:, None]
    v = 1.0 - strength * (x * x + y * y) / 2
    return (v[..., None] * np.asarray(cast, np.float32)).astype(np.float32)


def vignette(canvas: np.ndarray, strength: float, cast: tuple[float, float, float], saturation: float = 1.0) -> None:
    """Lens vignetting (darker corners), a colour cast (white balance) and a camera's muted colours
    (``saturation`` < 1 blends towards grey), in place."""
    if saturation != 1.0:
        grey = cv2.cvtColor(canvas, cv2.COLOR_BGR2GRAY)[..., None]
        canvas *= saturation
        canvas += (1.0 - saturation) * grey
    canvas *= _vignette_map(float(strength), tuple(float(c) for c in cast))


def paint_skin(canvas: np.ndarray, mask: np.ndarray, skin: tuple[int, int, int]) -> None:
    """Paint skin colour (darker towards the edges) through ``mask``, in place, within its bounding box."""
    x, y, w, h = cv2.boundingRect(mask)
    if w == 0:
        return
    x0, y0, x1, y1 = max(0, x - 6), max(0, y - 6), min(WIDTH, x + w + 6), min(HEIGHT, y + h + 6)
    m = mask[y0:y1, x0:x1].astype(np.float32) / 255.0
    soft = cv2.GaussianBlur(m, (0, 0), 2.0)
    colour = np.array(skin, np.float32) * (0.75 + 0.25 * soft)[..., None]
    a = cv2.GaussianBlur(m, (0, 0), 0.6)[..., None]
    view = canvas[y0:y1, x0:x1]
    view *= 1.0 - a
    view += a * colour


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
