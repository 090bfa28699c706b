"""Binary mask operations. Masks are bool ``HxW``; empty masks give ``None``/empty results, never errors.

Box convention for masks: pixel ``(x, y)`` covers ``[x - 0.5, x + 0.5]``, so :func:`mask_box` returns
the outer pixel edges and :func:`box_mask` selects the pixels whose centres lie in ``[x1, x2) x [y1, y2)``;
``box_mask(shape, mask_box(m))`` is the tight box of ``m`` and a box's area equals its pixel count.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from egomine.types import Box, Point, box_iou


def as_mask(mask: np.ndarray, name: str = "mask") -> np.ndarray:
    """``mask`` as a bool 2-D array (a clear error for anything else)."""
    m = np.asarray(mask)
    if m.ndim != 2:
        raise ValueError(f"{name} must be a 2-D array, got shape {m.shape}")
    return m.astype(bool, copy=False)


def _u8(mask: np.ndarray) -> np.ndarray:
    return as_mask(mask).astype(np.uint8)


def find_contours(mask: np.ndarray, mode: int = cv2.RETR_EXTERNAL) -> list[np.ndarray]:
    """Contours as ``(N, 2)`` int arrays; hides the OpenCV 3 (3-tuple) / 4+ (2-tuple) return difference."""
    out = cv2.findContours(_u8(mask), mode, cv2.CHAIN_APPROX_NONE)
    contours = out[0] if len(out) == 2 else out[1]
    return [c.reshape(-1, 2).astype(np.int64) for c in contours]


def largest_contour(mask: np.ndarray) -> np.ndarray:
    """Outer contour ``(N, 2)`` (x, y) of the largest region; ``(0, 2)`` for an empty mask."""
    cs = find_contours(mask)
    if not cs:
        return np.zeros((0, 2), np.int64)
    # Thin regions have ~zero polygon area: break ties by contour length.
    key = [(cv2.contourArea(c.reshape(-1, 1, 2).astype(np.int32)), len(c)) for c in cs]
    return cs[max(range(len(cs)), key=key.__getitem__)]


def _disc(px: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * px + 1, 2 * px + 1))


def erode(mask: np.ndarray, px: int) -> np.ndarray:
    """Erode by a disc of radius ``px`` (the image border does not erode: objects cut by it stay)."""
    m = _u8(mask)
    return m.astype(bool) if px <= 0 else cv2.erode(m, _disc(px)).astype(bool)


def dilate(mask: np.ndarray, px: int) -> np.ndarray:
    """Dilate by a disc of radius ``px``."""
    m = _u8(mask)
    return m.astype(bool) if px <= 0 else cv2.dilate(m, _disc(px)).astype(bool)


def erode_or_keep(mask: np.ndarray, px: int) -> np.ndarray:
    """Eroded mask, or the mask itself where erosion would empty it (thin objects)."""
    e = erode(mask, px)
    return e if e.any() else as_mask(mask)


def mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union; two empty masks count as identical (1.0)."""
    a, b = as_mask(a, "a"), as_mask(b, "b")
    if a.shape != b.shape:
        raise ValueError(f"mask shapes differ: {a.shape} vs {b.shape}")
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else np.count_nonzero(a & b) / union


def mask_box(mask: np.ndarray) -> Box | None:
    """Tight box (outer pixel edges) of the mask, or None when it is empty."""
    m = as_mask(mask)
    ys, xs = np.nonzero(m)
    if len(xs) == 0:
        return None
    return (float(xs.min()) - 0.5, float(ys.min()) - 0.5, float(xs.max()) + 0.5, float(ys.max()) + 0.5)


def mask_window(mask: np.ndarray, pad: int) -> tuple[slice, slice] | None:
    """The mask's bounding rows and columns grown by ``pad`` pixels (clipped to the array), as an
    index (``mask[win]``), or None when the mask is empty. An operation that reaches at most ``pad``
    pixels from the mask gives the same result on the window as on the whole frame, at its cost."""
    m = as_mask(mask)
    rows, cols = np.flatnonzero(m.any(axis=1)), np.flatnonzero(m.any(axis=0))
    if len(rows) == 0:
        return None
    h, w = m.shape
    return (slice(max(0, rows[0] - pad), min(h, rows[-1] + pad + 1)),
            slice(max(0, cols[0] - pad), min(w, cols[-1] + pad + 1)))


def mask_box_iou(mask: np.ndarray, box: Box) -> float:
    """IoU of the mask's own tight box with ``box`` (0 for an empty mask): how much of a detector's
    box the mask spans, and where."""
    own = mask_box(mask)
    return box_iou(own, box) if own else 0.0


def box_mask(shape: tuple[int, ...], box: Box) -> np.ndarray:
    """Bool mask of ``shape[:2]`` with the pixels whose centres lie in ``[x1, x2) x [y1, y2)``."""
    h, w = int(shape[0]), int(shape[1])
    out = np.zeros((h, w), bool)
    x1, y1 = max(0, math.ceil(box[0])), max(0, math.ceil(box[1]))
    x2, y2 = min(w, math.ceil(box[2])), min(h, math.ceil(box[3]))
    if x2 > x1 and y2 > y1:
        out[y1:y2, x1:x2] = True
    return out


def largest_component(mask: np.ndarray) -> np.ndarray:
    """The largest 8-connected component (ties: the first in raster order); empty stays empty."""
    m = _u8(mask)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
    if n <= 1:
        return np.zeros(m.shape, bool)
    best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return labels == best


def main_components(mask: np.ndarray, min_frac: float = 0.0, max_gap_px: int = 0) -> np.ndarray:
    """The largest 8-connected component and every other one of at least ``min_frac`` of its area
    lying within ``max_gap_px`` of it (a tool's parts seen apart across a thin, low-contrast joint);
    with ``min_frac`` 0 just the largest."""
    best = largest_component(mask)
    if min_frac <= 0 or not best.any():
        return best
    n, labels, stats, _ = cv2.connectedComponentsWithStats(_u8(mask), connectivity=8)
    near = dilate(best, max_gap_px) if max_gap_px > 0 else best
    big = int(best.sum())
    out = best.copy()
    for i in range(1, n):
        if stats[i, cv2.CC_STAT_AREA] >= min_frac * big and (near & (labels == i)).any():
            out |= labels == i
    return out


def fill_holes(mask: np.ndarray) -> np.ndarray:
    """Fill the background regions not 4-connected to the image border (found on the mask's window
    grown by a pixel: the background around the mask reaches the window's border as it reaches the
    image's, so the holes are the same)."""
    m = as_mask(mask)
    win = mask_window(m, 1)
    if win is None:
        return m.copy()
    w = m[win]
    n, labels = cv2.connectedComponents((~w).astype(np.uint8), connectivity=4)
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    outside = np.isin(labels, border[border > 0])
    out = m.copy()
    out[win] = w | ~outside
    return out


def closest_point_to_mask(
    src_mask: np.ndarray, dst_mask: np.ndarray, erode_px: int = 3
) -> tuple[Point | None, float]:
    """The pixel of the eroded ``src_mask`` nearest to ``dst_mask``, and that distance in pixels.

    Erosion keeps the point inside the source object; if it would empty the mask the mask is used as
    is. Ties go to the first pixel in raster order. ``(None, inf)`` when either mask is empty.
    """
    src, dst = as_mask(src_mask, "src_mask"), as_mask(dst_mask, "dst_mask")
    if src.shape != dst.shape:
        raise ValueError(f"mask shapes differ: {src.shape} vs {dst.shape}")
    if not src.any() or not dst.any():
        return None, math.inf
    src = erode_or_keep(src, erode_px)
    # Distance from every pixel to the nearest dst pixel (dst pixels are the zeros).
    dist = cv2.distanceTransform((~dst).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    d = np.where(src, dist, np.inf)
    idx = int(np.argmin(d))
    y, x = divmod(idx, d.shape[1])
    return (float(x), float(y)), float(d.flat[idx])


def mask_to_png(mask: np.ndarray) -> bytes:
    """Lossless PNG (8-bit, 0/255) of the mask."""
    ok, buf = cv2.imencode(".png", _u8(mask) * 255)
    if not ok:
        raise ValueError("could not encode mask as PNG")
    return buf.tobytes()


def png_to_mask(data: bytes) -> np.ndarray:
    """Bool mask from PNG bytes (any non-zero pixel is set)."""
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED) if data else None
    if img is None:
        raise ValueError("data is not a decodable PNG image")
    if img.ndim == 3:
        img = img.max(axis=2)
    return img > 0
