"""The handle the object mask missed: a bar that continues the object toward where the hand took it.

A hand takes a knife or a spoon at the end of its handle, and a handle 3-5 px wide coloured like the
table is what box-seeded GrabCut drops; the grasp points carried into the view then lie beyond the
object mask, and snapping them in puts them (and the graspable part) on the head. A straight tool
lies along a diagonal of its box, its handle's end at the corner nearest the grasp. Where the mask
stops short of that corner, the pixels along the diagonal are followed from the mask toward it as
long as they form a bar (unlike the table on both sides of it); that bar joins the mask.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from egomine.types import Box, frame_px

_CORNER_REACH = 0.35  # the grasp lies within this share of the box diagonal from the corner
# Pixel sizes at EPIC's 456 px wide rgb_frames; they scale with the frame.
_SIDE_GAP_PX = 2.5  # the table beside a bar is sampled this far beyond its edge
_MAX_MISSES_PX = 3.0  # the bar ends after this long without one
_MIN_BAR_PX = 8.0  # a shorter run is the head's own edge or noise, not a handle (a handle is 20-60 px)
_WIDTH_PX = (3.0, 7.0)  # the bar is as wide as the mask's end, within these


@dataclass
class Reach:
    mask: np.ndarray  # the object mask, with the bar joined where one was found
    why: str  # "bar" where it was joined, else why not
    bar_px: float  # the bar's length along the diagonal


def bar_run(lab: np.ndarray, start: np.ndarray, end: np.ndarray, width: float, tau: float,
            scale: float = 1.0) -> float:
    """How far from ``start`` toward ``end`` (px) a bar ``width`` px wide runs: its centre's Lab colour
    more than ``tau`` from the pixels just beyond both of its edges, with gaps shorter than
    ``_MAX_MISSES_PX`` (both distances times ``scale``, the frame's width over 456 px)."""
    h, w = lab.shape[:2]
    length = float(np.hypot(*(end - start)))
    if length < 1:
        return 0.0
    u = (end - start) / length
    side = np.array([-u[1], u[0]]) * (width / 2 + _SIDE_GAP_PX * scale)
    max_misses = max(1, round(_MAX_MISSES_PX * scale))
    steps = np.arange(0.0, length + 0.5)
    centre = start + steps[:, None] * u
    pix = [np.clip(np.rint(p).astype(int), 0, [w - 1, h - 1]) for p in (centre, centre + side, centre - side)]
    c, a, b = (lab[p[:, 1], p[:, 0]].astype(np.float64) for p in pix)
    is_bar = np.minimum(np.linalg.norm(c - a, axis=1), np.linalg.norm(c - b, axis=1)) > tau
    last, misses = 0.0, 0
    for s, hit in zip(steps, is_bar, strict=True):
        if hit:
            last, misses = float(s), 0
        else:
            misses += 1
            if misses >= max_misses:
                break
    return last


def reach_handle(image: np.ndarray, mask: np.ndarray, box: Box, grasp: np.ndarray, *, tau: float,
                 min_gap_px: float = 4.0) -> Reach:
    """``mask`` with the bar that runs from it toward the box corner nearest ``grasp`` (the contact
    points carried into ``image``) joined, where the grasp lies off the mask (``min_gap_px`` or more),
    near a corner, the mask lies along that corner's diagonal and stops short of it. Pixel sizes are
    at 456 px wide frames and scale with ``image``. ``tau`` <= 0: off."""
    mask = np.asarray(mask, bool)
    pts = np.asarray(grasp, np.float64).reshape(-1, 2)
    if tau <= 0 or not mask.any() or len(pts) == 0:
        return Reach(mask, "off" if tau <= 0 else "nothing", 0.0)
    h, w = mask.shape
    s = frame_px(1.0, w)
    x1, y1, x2, y2 = (float(v) for v in box)
    off_mask = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, 3)

    def gap_at(p: np.ndarray) -> float:
        x, y = np.clip(np.rint(p).astype(int), 0, [w - 1, h - 1])
        return float(off_mask[y, x])

    c = pts.mean(0)
    if gap_at(c) < min_gap_px * s:
        return Reach(mask, "grasp_on_mask", 0.0)
    corners = np.array([[x1, y1], [x2, y1], [x2, y2], [x1, y2]])
    k = int(np.argmin(((corners - c) ** 2).sum(1)))
    corner, far = corners[k], corners[(k + 2) % 4]
    diag = float(np.hypot(*(far - corner)))
    if diag < 1 or np.hypot(*(c - corner)) > _CORNER_REACH * diag:
        return Reach(mask, "grasp_not_at_a_corner", 0.0)
    if gap_at(corner) < min_gap_px * s:
        return Reach(mask, "mask_reaches_corner", 0.0)
    ys, xs = np.nonzero(mask)
    pix = np.stack([xs, ys], 1).astype(np.float64)
    u = (far - corner) / diag
    across = np.abs((pix - corner) @ np.array([-u[1], u[0]]))
    if np.median(across) > 0.2 * min(x2 - x1, y2 - y1) + 3 * s:
        return Reach(mask, "mask_off_the_diagonal", 0.0)
    along = (pix - corner) @ u
    on_line = across <= max(3.0 * s, float(np.median(across)))
    start = float(along[on_line].min())  # where the mask begins, seen from the corner
    inside = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, 3)
    end_px = pix[on_line & (along <= start + 6 * s)].astype(int)
    width = float(np.clip(2 * np.median(inside[end_px[:, 1], end_px[:, 0]]), _WIDTH_PX[0] * s, _WIDTH_PX[1] * s))
    lab = cv2.cvtColor(cv2.GaussianBlur(image, (3, 3), 0), cv2.COLOR_BGR2Lab)
    origin = corner + u * start
    run = bar_run(lab, origin, corner, width, tau, s)
    if run < _MIN_BAR_PX * s:
        return Reach(mask, "no_bar", run)
    bar = np.zeros((h, w), np.uint8)
    tip = origin - u * run
    cv2.line(bar, tuple(int(v) for v in np.rint(origin)), tuple(int(v) for v in np.rint(tip)), 1,
             max(1, int(round(width))))
    inside_box = np.zeros((h, w), bool)
    inside_box[max(0, int(y1)):int(y2) + 1, max(0, int(x1)):int(x2) + 1] = True
    return Reach(mask | ((bar > 0) & inside_box), "bar", run)
