"""Graspable and functional masks from one prompted segmenter, made disjoint."""

from __future__ import annotations

from collections.abc import Mapping

import cv2
import numpy as np

from egomine.backends.base import Segmenter, SegmentResult
from egomine.geometry.masks import fill_holes, largest_component, mask_window
from egomine.geometry.segmentation import object_coloured
from egomine.mining.contact import enclosed_holes
from egomine.types import Box, frame_px

# Width of a rim band given back to the functional part (rim_to_part), in pixels of EPIC's 456 px
# wide frames (scaled with the frame). Bench, sample part IoU medians graspable / functional and
# samples with a part below 0.5: wild 0.386 / 0.628 / 66 % -> 0.417 / 0.670 / 64 % (cups taken
# by the handle: the rim went with it), easy 0.868 / 0.879 -> 0.868 / 0.883, hard 0.732 / 0.704
# -> 0.736 / 0.701 (12 % and 36 % unchanged); 6 px: wild 0.415 / 0.664.
RIM_BAND_PX = 8.0


def segment_parts(seg: Segmenter, image: np.ndarray, grasp: np.ndarray, func: np.ndarray, box: Box,
                  prior: np.ndarray | None = None, rim_band_px: float = RIM_BAND_PX
                  ) -> tuple[SegmentResult, SegmentResult, np.ndarray, np.ndarray]:
    """The two parts of the object in ``box``, from one embedding of ``image``: graspable with the
    grasp points positive and the functional points negative, functional the other way round, then
    made disjoint, and a thin band of the graspable part along the functional part's outline given
    to the functional part (``rim_to_part`` with ``rim_band_px``, at 456 px wide frames; 0: off).
    ``prior``: where the object is known to lie. Returns (graspable result, functional result,
    graspable mask, functional mask); the results keep the segmenter's scores. The segment stage
    and the quality evidence (the same prompts in neighbouring frames) both call it, so the check
    re-segments exactly as the stage did."""
    seg.set_image(image)
    g = seg.predict(*prompt_points(grasp, func), box=box, multimask=True, mask_prior=prior)
    f = seg.predict(*prompt_points(func, grasp), box=box, multimask=True, mask_prior=prior)
    gm, fm = disjoint(g.mask, f.mask, grasp, func)
    if rim_band_px > 0:
        gm, fm = rim_to_part(gm, fm, frame_px(rim_band_px, image.shape[1]), seeds_a=grasp)
    return g, f, gm, fm


def finish_parts(image: np.ndarray, graspable: np.ndarray, functional: np.ndarray, *, drop_see_through: bool,
                 colour_clusters: int, surround_px: int, graspable_hole_tau: float, axis_width_weight: float = 0.0,
                 fill_functional_holes: bool = False, grasp: np.ndarray | None = None,
                 func: np.ndarray | None = None, body_exclude_px: float = 0.0, min_part_px: int = 0,
                 report: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The part masks as the segment stage keeps them: without the pixels nearer the surroundings'
    colours than the object's (``drop_see_through``: ``object_coloured`` with ``colour_clusters`` and a
    ring ``surround_px`` wide); with ``axis_width_weight`` > 0 the object split anew by a cut across the
    axis from the ``grasp`` points to the ``func`` point (``axis_split``: a tool whose handle and head
    lie along it); with ``body_exclude_px`` > 0 the parts met anew at the outline of an ellipse fitted
    to the object's outline away from the graspable part (``body_split``: a round body with a handle
    off its side); with ``fill_functional_holes`` the functional part's enclosed holes filled (a
    solid head: a blade's glint or table-coloured patch the see-through test took out); and the
    graspable part without the holes the object's own colours enclose
    (``egomine.mining.contact.enclosed_holes`` at ``graspable_hole_tau``; 0: kept). ``report``, where
    given, gets what the re-splits and the filling did (``axis_split``, ``body_split``: 1 where
    made, ``functional_holes_filled_px``), for the record."""
    gm, fm = graspable, functional
    if drop_see_through:
        solid = object_coloured(image, gm | fm, k=colour_clusters, ring_px=surround_px)
        gm, fm = gm & solid, fm & solid
    cut = None
    if axis_width_weight > 0 and grasp is not None and func is not None:
        cut = axis_split(image, gm | fm, grasp, func, axis_width_weight)
        if cut is not None:
            gm, fm = cut
    body = None
    if body_exclude_px > 0:
        body = body_split(gm, fm, frame_px(body_exclude_px, image.shape[1]), min_part_px)
        if body is not None:
            gm, fm = body
    filled = fm
    if fill_functional_holes and fm.any():
        filled = fill_holes(fm) & ~gm
    if report is not None:
        report.update(axis_split=int(cut is not None), body_split=int(body is not None),
                      functional_holes_filled_px=int((filled & ~fm).sum()))
    return gm & ~enclosed_holes(image, gm | filled, graspable_hole_tau), filled


def finish_settings(params, item: Mapping | None = None) -> dict:
    """The keywords of ``finish_parts`` from a segment result's parameters (a mapping) and the clips
    item's description of its tool (``parts``: "along", "round" or empty, ``head``: "solid" or empty);
    a record from before a parameter existed gets what it was made without."""
    item = item or {}
    parts, head = item.get("parts", ""), item.get("head", "")
    return {"drop_see_through": bool(params.get("drop_see_through", False)),
            "colour_clusters": int(params.get("colour_clusters", 3)), "surround_px": int(params.get("surround_px", 6)),
            "graspable_hole_tau": float(params.get("graspable_hole_tau", 0.0)),
            "axis_width_weight": float(params.get("axis_width_weight", 0.0)) if parts == "along" else 0.0,
            "fill_functional_holes": bool(params.get("fill_solid_heads", False)) and head == "solid",
            "body_exclude_px": float(params.get("body_exclude_px", 0.0)) if parts == "round" else 0.0,
            "min_part_px": int(params.get("min_part_area_px", 0))}


def axis_split(image: np.ndarray, obj: np.ndarray, grasp: np.ndarray, func: np.ndarray, width_weight: float
               ) -> tuple[np.ndarray, np.ndarray] | None:
    """The object split by a cut across the axis from the grasp points' centroid to the functional
    point: (graspable side, functional side), or None where the points are too close or leave no room.

    A knife's handle and blade, a spoon's handle and bowl, lie one after the other along the tool, and
    the geodesic split of a blurred 3-5 px handle leaks along the outline or stops at a rivet. Here
    each 1 px slice across the axis gets its mean Lab colour and its width (``width_weight`` dE per
    median width: a bowl is wider than its handle, coloured alike), and the cut, between the grasp
    points' median and the functional point, is where a two-segment fit of those profiles over the
    whole object leaves the least squared error: a sustained change, not a glint or a rivet."""
    g = np.asarray(grasp, np.float64).reshape(-1, 2)
    f = np.asarray(func, np.float64).reshape(-1, 2)
    obj = np.asarray(obj, bool)
    if not len(g) or not len(f) or not obj.any():
        return None
    a, b = g.mean(0), f[0]
    length = float(np.hypot(*(b - a)))
    if length < 4:
        return None
    u = (b - a) / length
    win = mask_window(obj, 0)  # the object's pixels are all that is read: Lab on their window only
    ys, xs = np.nonzero(obj[win])
    lab = cv2.cvtColor(np.ascontiguousarray(image[win]), cv2.COLOR_BGR2LAB).astype(np.float64)[ys, xs]
    ys, xs = ys + win[0].start, xs + win[1].start
    t = (xs - a[0]) * u[0] + (ys - a[1]) * u[1]
    lo, hi = int(np.floor(np.median((g - a) @ u) + 1)) + 1, int(np.floor(length)) - 1
    bins = np.floor(t).astype(np.int64)
    first = int(bins.min())
    bins -= first
    n = int(bins.max()) + 1
    width = np.bincount(bins, minlength=n).astype(np.float64)
    seen = width > 0
    feat = np.zeros((n, 4))
    for c in range(3):
        feat[seen, c] = np.bincount(bins, weights=lab[:, c], minlength=n)[seen] / width[seen]
    feat[:, 3] = width_weight * width / max(float(np.median(width[seen])), 1.0)
    # Prefix sums give every cut's two-segment squared error at once.
    w = width[:, None]
    s1, s2, sw = np.cumsum(w * feat, 0), np.cumsum(w * feat * feat, 0), np.cumsum(width)
    cuts = np.arange(max(lo - first, 1), min(hi - first, n - 1) + 1)
    cuts = cuts[(sw[cuts - 1] > 0) & (sw[-1] - sw[cuts - 1] > 0)]
    if not len(cuts):
        return None

    def sse(m1, m2, m0):
        return (m2 - m1 * m1 / m0[:, None]).sum(1)

    left = sse(s1[cuts - 1], s2[cuts - 1], sw[cuts - 1])
    right = sse(s1[-1] - s1[cuts - 1], s2[-1] - s2[cuts - 1], sw[-1] - sw[cuts - 1])
    cut = int(cuts[int(np.argmin(left + right))])
    side = bins < cut
    gm, fm = np.zeros_like(obj), np.zeros_like(obj)
    gm[ys[side], xs[side]], fm[ys[~side], xs[~side]] = True, True
    return gm, fm


def body_split(graspable: np.ndarray, functional: np.ndarray, exclude_px: float, min_part_px: int = 0
               ) -> tuple[np.ndarray, np.ndarray] | None:
    """The parts of a round body with a handle off its side (a cup) met at the body's outline:
    (graspable, functional), or None where no body outline can be told.

    The geodesic split of a cup gives the handle ring's joint with the rim to whichever side the
    colours lean, and a 2-3 px ring loses half its IoU to a few pixels of rim. The body's outline
    is the object's outline away from the handle: an ellipse is fitted to the object's outer contour
    points farther than ``exclude_px`` from the graspable part. What lies outside it and was mostly
    graspable is the handle; everything else (the rim, the joint, a halo round the body) is the
    body. An ellipse of less than 0.6 or more than 1.6 times the functional part's area is no body,
    and a handle of less than a quarter of the graspable part, or of fewer than ``min_part_px``
    pixels, is none (the grasp points lay on the body itself): the split is kept as it was."""
    gm, fm = np.asarray(graspable, bool), np.asarray(functional, bool)
    obj = gm | fm
    if fm.sum() < 20 or not gm.any():
        return None
    win = mask_window(obj, 2)
    sub_g, sub_o = gm[win], obj[win]
    contours, _ = cv2.findContours(largest_component(sub_o).astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    pts = max(contours, key=len).reshape(-1, 2)
    to_handle = cv2.distanceTransform((~sub_g).astype(np.uint8), cv2.DIST_L2, 3)
    body_pts = pts[to_handle[pts[:, 1], pts[:, 0]] > exclude_px]
    if len(body_pts) < 8:
        return None
    (cx, cy), (w, h), angle = cv2.fitEllipse(body_pts.astype(np.float32))
    if min(w, h) < 4:
        return None
    inside = np.zeros(sub_o.shape, np.uint8)
    cv2.ellipse(inside, ((cx, cy), (w, h), angle), 1, -1)
    inside = inside.astype(bool)
    if not 0.6 < inside.sum() / max(1, int(fm.sum())) < 1.6:
        return None
    n, labels = cv2.connectedComponents((sub_o & ~inside).astype(np.uint8))
    handle = np.zeros_like(sub_o)
    for k in range(1, n):
        part = labels == k
        if 2 * int((part & sub_g).sum()) >= int(part.sum()):
            handle |= part
    if 4 * int(handle.sum()) < int(sub_g.sum()) or int(handle.sum()) < min_part_px:
        return None  # most of the graspable part inside the body: the grasp lay on the body, not a handle
    new_g = np.zeros_like(obj)
    new_g[win] = handle
    return new_g, obj & ~new_g


def prompt_points(positives: np.ndarray, negatives: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positive then negative points, and their labels (1, 0), as a segmenter prompt."""
    pts = np.concatenate([positives, negatives]).astype(np.float64)
    labels = np.concatenate([np.ones(len(positives), np.int64), np.zeros(len(negatives), np.int64)])
    return pts, labels


def disjoint(a: np.ndarray, b: np.ndarray, seeds_a: np.ndarray, seeds_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Give each pixel both masks claim to the mask whose nearest seed is closer."""
    both = a & b
    if both.any():
        ys, xs = np.nonzero(both)
        p = np.stack([xs, ys], 1).astype(np.float64)
        da = np.min(np.linalg.norm(p[:, None] - seeds_a[None], axis=2), axis=1)
        db = np.min(np.linalg.norm(p[:, None] - seeds_b[None], axis=2), axis=1)
        a, b = a.copy(), b.copy()
        a[ys[da > db], xs[da > db]] = False
        b[ys[da <= db], xs[da <= db]] = False
    return (largest_component(a) if a.any() else a), (largest_component(b) if b.any() else b)


def _nearest(target: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For every pixel, the column and row of the nearest ``target`` pixel and the distance to it."""
    dist, label = cv2.distanceTransformWithLabels((~target).astype(np.uint8), cv2.DIST_L2, 5,
                                                  labelType=cv2.DIST_LABEL_PIXEL)
    ys, xs = np.nonzero(target)
    col, row = np.zeros(label.max() + 1, np.int64), np.zeros(label.max() + 1, np.int64)
    col[label[ys, xs]], row[label[ys, xs]] = xs, ys  # each target pixel carries its own label
    return col[label], row[label], dist


def rim_to_part(a: np.ndarray, b: np.ndarray, band_px: float, max_cos: float = -0.7,
                seeds_a: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Give ``b`` the pixels of ``a`` that form a band along its outline: no more than ``band_px``
    across from ``b`` to the background (outside ``a | b``), with ``b`` and the background on
    opposite sides (the cosine of the angle between the directions to the nearest pixel of each at
    most ``max_cos``), where ``b`` is at least ``2 * band_px`` thick (a disc of radius ``band_px``
    within ``band_px`` of that nearest pixel). A cup's light rim, the handle's colour and joined to
    it with no colour edge, goes to the body it rims, while the handle stays (it leaves the body
    sideways); a part split lengthwise along a thin handle is left as it is. ``a`` keeps its
    largest component, ``b`` takes the rest (the band and the bits of rim it cut off), so the union
    is unchanged. Nothing changes where the band is all of ``a``, or holds most of the points
    ``seeds_a`` (x, y) that prompted it (a cup taken by the rim: the rim is the grasp)."""
    a, b = np.asarray(a, bool), np.asarray(b, bool)
    obj = a | b
    if not a.any() or not b.any() or obj.all():
        return a, b
    # Work on a crop around the object, with room for the band and the background beyond it.
    ys, xs = np.nonzero(obj)
    pad = int(np.ceil(band_px)) + 2
    y1, y2 = max(0, ys.min() - pad), min(obj.shape[0], ys.max() + pad + 1)
    x1, x2 = max(0, xs.min() - pad), min(obj.shape[1], xs.max() + pad + 1)
    ca, cb, co = a[y1:y2, x1:x2], b[y1:y2, x1:x2], obj[y1:y2, x1:x2]
    if co.all():
        return a, b
    bx, by, db = _nearest(cb)
    ox, oy, do = _nearest(~co)
    yy, xx = np.mgrid[0 : co.shape[0], 0 : co.shape[1]]
    ub, vb, uo, vo = bx - xx, by - yy, ox - xx, oy - yy
    cos = (ub * uo + vb * vo) / np.maximum(np.hypot(ub, vb) * np.hypot(uo, vo), 1e-9)
    r = max(1, int(round(band_px)))
    depth = cv2.distanceTransform(np.pad(cb, 1).astype(np.uint8), cv2.DIST_L2, 5)[1:-1, 1:-1]
    thick = cv2.dilate(depth, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
    band = ca & (cos <= max_cos) & (db + do <= band_px) & (thick[by, bx] >= band_px)
    if not band.any():
        return a, b
    a_crop = ca & ~band
    if not a_crop.any():
        return a, b
    if seeds_a is not None and len(seeds_a):
        # Most of a's seeds on the band: the band is the part held (a cup taken by the rim).
        q = np.rint(np.asarray(seeds_a, np.float64).reshape(-1, 2)).astype(int) - [x1, y1]
        q = q[(q[:, 0] >= 0) & (q[:, 0] < co.shape[1]) & (q[:, 1] >= 0) & (q[:, 1] < co.shape[0])]
        if len(q) and band[q[:, 1], q[:, 0]].mean() > 0.5:
            return a, b
    kept = largest_component(a_crop)
    out_a, out_b = a.copy(), b.copy()
    out_a[y1:y2, x1:x2] = kept
    out_b[y1:y2, x1:x2] = cb | (ca & ~kept)  # the band, and what it cut off (rim between its pixels)
    return out_a, out_b
