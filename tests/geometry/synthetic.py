"""Seeded synthetic images for the geometry tests: textures, homographies, a drawn two-part tool."""

from __future__ import annotations

import cv2
import numpy as np


def texture(h: int = 256, w: int = 456, seed: int = 0) -> np.ndarray:
    """Blurred multi-scale noise plus random filled shapes: rich, non-repeating texture (BGR uint8)."""
    rng = np.random.default_rng(seed)
    img = np.zeros((h, w, 3), np.float32)
    for cell in (4, 16, 48):
        small = rng.uniform(0, 255, (h // cell + 2, w // cell + 2, 3)).astype(np.float32)
        img += cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)[:h, :w] / 3
    img = np.clip(img, 0, 255).astype(np.uint8)
    for _ in range(60):
        c = tuple(int(v) for v in rng.integers(0, 256, 3))
        x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
        if rng.random() < 0.5:
            cv2.circle(img, (x, y), int(rng.integers(3, 20)), c, -1, cv2.LINE_AA)
        else:
            dx, dy = (int(v) for v in rng.integers(4, 30, 2))
            cv2.rectangle(img, (x, y), (x + dx, y + dy), c, -1, cv2.LINE_AA)
    return img


def random_homography(h: int, w: int, rng: np.random.Generator, max_shift: float = 0.06) -> np.ndarray:
    """A moderate H: each image corner moved by up to ``max_shift`` of the image size."""
    src = np.array([[0, 0], [w - 1, 0], [w - 1, h - 1], [0, h - 1]], np.float32)
    jitter = rng.uniform(-max_shift, max_shift, (4, 2)) * np.array([w, h])
    return cv2.getPerspectiveTransform(src, (src + jitter).astype(np.float32)).astype(np.float64)


def warp(img: np.ndarray, H: np.ndarray) -> np.ndarray:
    return cv2.warpPerspective(
        img, H, (img.shape[1], img.shape[0]), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT
    )


def draw_tool(
    h: int = 256,
    w: int = 456,
    seed: int = 0,
    angle_deg: float = 15.0,
    handle_bgr: tuple[int, int, int] = (40, 35, 30),
    blade_bgr: tuple[int, int, int] = (185, 185, 180),
    noise: float = 6.0,
):
    """A knife-like tool on a textured table: dark handle plus grey, slightly textured blade.

    Returns the image and the handle and blade masks (bool, disjoint)."""
    rng = np.random.default_rng(seed)
    img = texture(h, w, seed + 100)
    img = (0.5 * img + 0.5 * np.array([150, 170, 190])).astype(np.uint8)  # a calmer, lighter table
    cx, cy = w / 2, h / 2
    t = np.deg2rad(angle_deg)
    u, v = np.array([np.cos(t), np.sin(t)]), np.array([-np.sin(t), np.cos(t)])

    def quad(a0, a1, b0, b1):
        pts = [cx + a * u[0] + b * v[0] for a, b in ((a0, b0), (a1, b0), (a1, b1), (a0, b1))]
        pys = [cy + a * u[1] + b * v[1] for a, b in ((a0, b0), (a1, b0), (a1, b1), (a0, b1))]
        return np.round(np.stack([pts, pys], 1)).astype(np.int32)

    handle = np.zeros((h, w), np.uint8)
    blade = np.zeros((h, w), np.uint8)
    cv2.fillConvexPoly(handle, quad(-110, -20, -11, 11), 1)
    cv2.fillConvexPoly(blade, quad(-20, 110, -14, 14), 1)
    handle = handle.astype(bool) & ~blade.astype(bool)
    blade = blade.astype(bool)
    grain = rng.normal(0, noise, (h, w, 3))
    img = img.astype(np.float32)
    img[handle] = np.array(handle_bgr) + grain[handle]
    img[blade] = np.array(blade_bgr) + grain[blade]
    img = cv2.GaussianBlur(np.clip(img, 0, 255).astype(np.uint8), (3, 3), 0)
    return img, handle, blade
