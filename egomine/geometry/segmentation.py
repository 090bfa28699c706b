"""Classical prompted segmentation: GrabCut in a box with point seeds, and part splitting.

Images are uint8 BGR ``HxWx3``; points ``(N, 2)`` pixels; returned masks are bool ``HxW`` of the frame.
Work is done on a crop around the box, downscaled to at most ``_MAX_SIDE`` pixels, for speed.

The score of a mask is ``sqrt(edge * separation)`` in [0, 1]: ``edge`` is the mean, over the mask's
boundary pixels, of the image gradient normalised by the crop's 90th-percentile gradient (capped at
1): does the boundary sit on image edges; ``separation`` is one minus the Bhattacharyya coefficient
between the colour histograms of the mask and of a ring just outside it: does the mask differ from
its surroundings. It is a heuristic for ranking and QA, not a calibrated IoU.
"""

from __future__ import annotations

import cv2
import numpy as np

from egomine.geometry.masks import dilate, erode, largest_component, main_components, mask_window
from egomine.geometry.sampling import interior, snap_into_mask
from egomine.timing import timed
from egomine.types import Box

_MAX_UPSCALE = 3.0
UPSCALE_TO = 320  # small crops are upsampled (up to 3x) toward this longer side: bench, 192 costs
# 13 points of grasp-point accuracy for 1.6x speed
# A coarse region (``coarse=True``: the hand at contact) toward this one. Bench, 50 a preset, against
# 320: wild's samples unchanged, easy 1 grasp point in 250 fewer in its part, hard samples with a part
# IoU < 0.5 30 -> 28 %; the hand's GrabCut costs half (contact 0.086 -> 0.051 CPU-s). Without any
# upsampling it costs a fifth, but the outline loses the fingers: a third of the takes keep one contact
# point of five, and wild loses a take.
COARSE_UPSCALE_TO = 200
_MAX_SIDE = 320
_SPLIT_MAX_PIXELS = 40_000
_PART_MIN_FRAC = 0.15  # a separate part kept beside the largest must have this share of its area
_CLEAR_MIN_SHARE = 0.15  # object_coloured(clear_tau): a surrounding colour counts from this share of the ring


def _check_image(image: np.ndarray) -> np.ndarray:
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise ValueError("image must be a uint8 BGR array of shape HxWx3")
    return image


def _pts(points: np.ndarray | None) -> np.ndarray:
    if points is None:
        return np.zeros((0, 2))
    p = np.asarray(points, np.float64)
    return p.reshape(0, 2) if p.size == 0 else p.reshape(-1, 2)


def _crop_window(shape: tuple[int, ...], box: Box, pad: float) -> tuple[int, int, int, int] | None:
    h, w = shape[:2]
    x1, y1 = max(0, int(np.floor(box[0] - pad))), max(0, int(np.floor(box[1] - pad)))
    x2, y2 = min(w, int(np.ceil(box[2] + pad)) + 1), min(h, int(np.ceil(box[3] + pad)) + 1)
    return (x1, y1, x2, y2) if x2 - x1 >= 4 and y2 - y1 >= 4 else None


def mask_score(image: np.ndarray, mask: np.ndarray) -> float:
    """The heuristic quality score of the module docstring, on a crop around the mask."""
    win = mask_window(mask, 8)
    if win is None:
        return 0.0
    img, m = image[win], mask[win]
    gray = cv2.GaussianBlur(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), (3, 3), 0).astype(np.float32)
    g = cv2.magnitude(cv2.Sobel(gray, cv2.CV_32F, 1, 0), cv2.Sobel(gray, cv2.CV_32F, 0, 1))
    boundary = m & ~erode(m, 1)
    g_ref = max(float(np.percentile(g, 90)), 1e-6)
    edge = float(np.mean(np.minimum(g[boundary] / g_ref, 1.0))) if boundary.any() else 0.0
    ring = dilate(m, 5) & ~m
    if not ring.any():
        return 0.0
    q = (img // 32).astype(np.int32)
    code = q[..., 0] * 64 + q[..., 1] * 8 + q[..., 2]
    hf = np.bincount(code[m], minlength=512) / m.sum()
    hb = np.bincount(code[ring], minlength=512) / ring.sum()
    sep = 1.0 - float(np.sum(np.sqrt(hf * hb)))
    return float(np.sqrt(max(edge, 0.0) * max(sep, 0.0)))


def _stamp(gc: np.ndarray, pts: np.ndarray, value: int, radius: int) -> None:
    for x, y in np.rint(pts).astype(int):
        cv2.circle(gc, (int(x), int(y)), radius, int(value), -1)


def _grabcut(
    image: np.ndarray,
    box: Box,
    positives: np.ndarray,
    negatives: np.ndarray,
    iters: int,
    margin_px: int,
    prior: np.ndarray | None = None,
    part_gap_px: int = 0,
    ring_tau: float = 0.0,
    upscale_to: int = UPSCALE_TO,
) -> np.ndarray:
    """GrabCut on a crop: outside the grown box sure background, inside probable foreground (or, with a
    bool ``prior`` of the frame, probable fg/bg by the prior), seeds as sure fg/bg discs. With
    ``ring_tau`` > 0 and no prior, box pixels within that Lab distance of one of the surrounding
    ring's colours start as probable background (see ``_ring_coloured``)."""
    h, w = image.shape[:2]
    out = np.zeros((h, w), bool)
    grown = (box[0] - margin_px, box[1] - margin_px, box[2] + margin_px, box[3] + margin_px)
    win = _crop_window(image.shape, grown, pad=max(16.0, 0.3 * max(box[2] - box[0], box[3] - box[1])))
    if win is None or box[2] <= box[0] or box[3] <= box[1]:
        return out
    cx1, cy1, cx2, cy2 = win
    # Small crops are upsampled: GrabCut's smoothness term erases structures a few pixels wide
    # (thin handles at 456x256), and at 2-3x they survive.
    side = max(cx2 - cx1, cy2 - cy1)
    s = min(_MAX_SIDE / side, max(1.0, min(_MAX_UPSCALE, upscale_to / side)))
    crop = image[cy1:cy2, cx1:cx2]
    cw, ch = max(4, round((cx2 - cx1) * s)), max(4, round((cy2 - cy1) * s))
    small = cv2.resize(crop, (cw, ch), interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR) if s != 1 else crop.copy()

    def to_small(p: np.ndarray) -> np.ndarray:
        return (p - [cx1, cy1]) * s

    gc = np.full((ch, cw), cv2.GC_BGD, np.uint8)
    (bx1, by1), (bx2, by2) = np.rint(to_small(np.array([grown[:2], grown[2:]]))).astype(int)
    bx1, by1, bx2, by2 = max(bx1, 0), max(by1, 0), min(bx2, cw - 1), min(by2, ch - 1)
    if bx2 <= bx1 or by2 <= by1:
        return out
    gc[by1 : by2 + 1, bx1 : bx2 + 1] = cv2.GC_PR_FGD
    if prior is not None:
        p_small = cv2.resize(
            prior[cy1:cy2, cx1:cx2].astype(np.uint8), (cw, ch), interpolation=cv2.INTER_NEAREST
        )
        inside = gc == cv2.GC_PR_FGD
        gc[inside & (p_small == 0)] = cv2.GC_PR_BGD
    if ring_tau > 0 and prior is None:
        gc[_ring_coloured(small, gc == cv2.GC_PR_FGD, ring_tau)] = cv2.GC_PR_BGD
    if not np.isin(gc, (cv2.GC_BGD, cv2.GC_PR_BGD)).any():
        # The box fills the crop (it touches the frame on all sides): GrabCut needs background samples.
        gc[[0, -1], :] = cv2.GC_PR_BGD
        gc[:, [0, -1]] = cv2.GC_PR_BGD
    r = max(2, round(0.015 * np.hypot(cw, ch)))
    _stamp(gc, to_small(negatives), cv2.GC_BGD, r)
    _stamp(gc, to_small(positives), cv2.GC_FGD, r)
    if not np.isin(gc, (cv2.GC_FGD, cv2.GC_PR_FGD)).any():
        return out
    cv2.setRNGSeed(0)  # GrabCut's GMM initialisation draws from OpenCV's RNG
    bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
    try:
        with timed("segmentation"):
            cv2.grabCut(small, gc, None, bgd, fgd, max(1, iters), cv2.GC_INIT_WITH_MASK)
    except cv2.error:
        return out  # too few samples for a colour model: no segmentation
    fg = np.isin(gc, (cv2.GC_FGD, cv2.GC_PR_FGD)).astype(np.uint8)
    if s != 1:
        fg = cv2.resize(fg, (cx2 - cx1, cy2 - cy1), interpolation=cv2.INTER_AREA if s > 1 else cv2.INTER_NEAREST)
        fg = (fg > 0.5).astype(np.uint8) if s > 1 else fg
    out[cy1:cy2, cx1:cx2] = fg.astype(bool)
    return main_components(out, _PART_MIN_FRAC, part_gap_px) if part_gap_px > 0 else largest_component(out)


def _ring_coloured(crop: np.ndarray, inside: np.ndarray, tau: float, k: int = 6) -> np.ndarray:
    """Pixels of ``inside`` within Lab distance ``tau`` of one of ``k`` k-means colours of the crop
    outside it (none where fewer than 20 pixels would be left, or the ring is too small). A board
    or mat the tool lies on, continuing beyond a loose detector box, then starts as background
    instead of filling GrabCut's first object colour model."""
    out = np.zeros(inside.shape, bool)
    lab = cv2.cvtColor(crop, cv2.COLOR_BGR2LAB).astype(np.float32)
    ring = lab[~inside]
    if len(ring) < 4 * k or not inside.any():
        return out
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 20, 0.5)
    cv2.setRNGSeed(0)  # k-means++ draws from OpenCV's RNG
    _, _, centres = cv2.kmeans(ring[:: max(1, len(ring) // 4000)], k, None, crit, 1, cv2.KMEANS_PP_CENTERS)
    out[inside] = _nearest_centre(lab[inside], centres) < tau
    return out if (inside & ~out).sum() > 20 else np.zeros(inside.shape, bool)


def _nearest_centre(px: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Each colour's (``px``: n x 3) Lab distance to the nearest of ``centres``, one centre at a time
    (no n x k x 3 array; the channel sum in the order numpy's last-axis sum takes, so the result is
    the same to the bit as the broadcast form)."""
    nearest = None
    for c in centres:
        e = px - c
        d2 = e[:, 0] * e[:, 0] + e[:, 1] * e[:, 1]
        d2 = d2 + e[:, 2] * e[:, 2]
        nearest = d2 if nearest is None else np.minimum(nearest, d2)
    return np.sqrt(nearest)


def grabcut_rect(image: np.ndarray, box: Box, iters: int = 5) -> np.ndarray:
    """Plain ``cv2.grabCut`` initialised with the box as its rectangle on the whole image (the colour
    models from the box and from everything outside it), its largest component: the fallback where
    the crop-based :func:`segment_in_box` finds nothing."""
    image = _check_image(image)
    h, w = image.shape[:2]
    x1, y1 = max(0, int(round(box[0]))), max(0, int(round(box[1])))
    x2, y2 = min(w - 1, int(round(box[2]))), min(h - 1, int(round(box[3])))
    out = np.zeros((h, w), bool)
    if x2 - x1 < 2 or y2 - y1 < 2 or (x2 - x1 + 1) * (y2 - y1 + 1) >= h * w:
        return out
    gc = np.zeros((h, w), np.uint8)
    cv2.setRNGSeed(0)
    bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
    try:
        with timed("segmentation"):
            cv2.grabCut(image, gc, (x1, y1, x2 - x1, y2 - y1), bgd, fgd, max(1, iters), cv2.GC_INIT_WITH_RECT)
    except cv2.error:
        return out
    out = np.isin(gc, (cv2.GC_FGD, cv2.GC_PR_FGD))
    return largest_component(out) if out.any() else out


def refine_boundary(
    image: np.ndarray,
    mask: np.ndarray,
    band_px: int = 1,
    threshold: float = 0.6,
    window_px: int = 9,
    min_contrast: float = 8.0,
) -> np.ndarray:
    """Re-decide the pixels within ``band_px`` of the mask's boundary by their mixing ratio between the
    local object and background colours (Lab means over a ``window_px`` window of the mask's interior
    and of the pixels beyond the band): a pixel stays object when it is more than ``threshold`` of
    the way from background to object.

    GrabCut keeps the blurred halo around an object (a 3 px handle under motion blur looks 6 px wide),
    and the halo is most of a thin part's error. The interior colour of a blurred thin part is itself
    mixed, so the half-way point overestimates; 0.6 was best on the bench (hard graspable IoU 0.64 to
    0.69, easy unchanged). Where the two colours are closer than ``min_contrast`` the mask is kept.
    """
    m = np.asarray(mask, bool)
    if not m.any() or band_px <= 0:
        return m.copy()
    win = mask_window(m, band_px + window_px + 2)
    mc = m[win]
    lab = cv2.cvtColor(np.ascontiguousarray(image[win]), cv2.COLOR_BGR2LAB).astype(np.float32)
    core = interior(mc, band_px)
    band = dilate(mc, band_px) & ~core
    background = ~dilate(mc, band_px + 1)

    def local_mean(sel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        weight = cv2.boxFilter(sel.astype(np.float32), -1, (window_px, window_px), normalize=False)
        total = cv2.boxFilter(lab * sel[..., None], -1, (window_px, window_px), normalize=False)
        return total / np.maximum(weight, 1e-6)[..., None], weight

    fg, wf = local_mean(core)
    bg, wb = local_mean(background)
    d = fg - bg
    contrast2 = np.sum(d * d, axis=2)
    alpha = np.sum((lab - bg) * d, axis=2) / np.maximum(contrast2, 1e-6)
    decide = band & (wf > 0) & (wb > 0) & (contrast2 > min_contrast**2)
    out = mc.copy()
    out[decide] = alpha[decide] > threshold
    out |= core
    full = np.zeros_like(m)
    full[win] = out
    return full


def object_coloured(image: np.ndarray, mask: np.ndarray, k: int = 4, ring_px: int = 4,
                    clear_tau: float = 0.0) -> np.ndarray:
    """The pixels of ``mask`` whose colour is nearer the mask's own colours than its surroundings'
    (``k`` Lab k-means centres each, from the mask and a ring ``ring_px`` wide just outside it): the
    object without the table seen through it (between a fork's tines). With ``clear_tau`` > 0 the
    mask's colours come only from its pixels farther than that from every surrounding colour: a cup
    handle's hole is a few dozen pixels of table inside the mask, and with them among the mask's own
    colours it stays. The mask itself when either has too few pixels or nothing would be left."""
    image = _check_image(image)
    full = np.asarray(mask, bool)
    win = mask_window(full, ring_px + 2)  # the ring reaches ring_px + 1 px: the same pixels, in order
    if win is None:
        return full.copy()
    m = full[win]
    lab = cv2.cvtColor(np.ascontiguousarray(image[win]), cv2.COLOR_BGR2LAB).astype(np.float32)
    ring = dilate(m, ring_px + 1) & ~dilate(m, 1)
    fg, bg = lab[m], lab[ring]
    if len(fg) < 4 * k or len(bg) < 4 * k:
        return full.copy()
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 20, 0.5)
    cv2.setRNGSeed(0)  # k-means++ draws from OpenCV's RNG
    if clear_tau > 0:
        _, labels, cb = cv2.kmeans(bg, k, None, crit, 2, cv2.KMEANS_PP_CENTERS)
        # Only the surroundings' main colours: a few of the object's own pixels in the ring (a blur
        # halo, a rim the mask's edge cut) must not make that colour background.
        share = np.bincount(labels.ravel(), minlength=k) / len(bg)
        clear = fg[_nearest_centre(fg, cb[share >= _CLEAR_MIN_SHARE]) > clear_tau]
        _, _, cf = cv2.kmeans(clear if len(clear) >= 4 * k else fg, k, None, crit, 2, cv2.KMEANS_PP_CENTERS)
    else:
        _, _, cf = cv2.kmeans(fg, k, None, crit, 2, cv2.KMEANS_PP_CENTERS)
        _, _, cb = cv2.kmeans(bg, k, None, crit, 2, cv2.KMEANS_PP_CENTERS)
    d_fg, d_bg = _nearest_centre(fg, cf), _nearest_centre(fg, cb)
    out = np.zeros_like(full)
    out[win][m] = d_fg < d_bg
    return out if out.any() else full.copy()


def segment_in_box(
    image: np.ndarray,
    box: Box,
    positives: np.ndarray | None = None,
    negatives: np.ndarray | None = None,
    iters: int = 4,
    margin_px: int = 4,
    prior: np.ndarray | None = None,
    part_gap_px: int = 0,
    refine: dict | None = None,
    ring_tau: float = 0.0,
    upscale_to: int = UPSCALE_TO,
) -> tuple[np.ndarray, float]:
    """The object in ``box`` (grown by ``margin_px``): GrabCut with positives as sure foreground and
    negatives as sure background discs, and inside the box ``prior`` (bool, frame-sized) as probable
    foreground, the rest probable background; its largest component (and parts of at least 15 % of
    its area within ``part_gap_px`` of it, 0: none), with the boundary re-decided
    by ``refine_boundary`` with the keywords ``refine`` (None: as GrabCut left it), and the
    heuristic score. ``ring_tau``: box pixels of the surroundings' colours start as background
    (``_grabcut``); ``upscale_to``: the side small crops are upsampled toward."""
    image = _check_image(image)
    mask = _grabcut(image, box, _pts(positives), _pts(negatives), iters, margin_px, prior=prior,
                    part_gap_px=part_gap_px, ring_tau=ring_tau, upscale_to=upscale_to)
    if refine is not None and mask.any():
        mask = refine_boundary(image, mask, **refine)
    return mask, mask_score(image, mask)


def _sweep(D: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Exact left-to-right propagation along rows: D[x] = min_k D[k] + sum of step costs k..x."""
    S = np.cumsum(c, axis=1)
    return S + np.minimum.accumulate(D - S, axis=1)


def _geodesic(seed: np.ndarray, ch: np.ndarray, cv: np.ndarray, max_rounds: int = 50) -> np.ndarray:
    """4-connected geodesic distance from ``seed`` pixels; ``ch[:, j]`` is the cost of the step between
    columns j-1 and j (``ch[:, 0]`` = 0), ``cv`` likewise for rows. Alternating exact row and column
    sweeps converge in as many rounds as a shortest path has turns."""

    def both_ways(D: np.ndarray, c: np.ndarray) -> np.ndarray:
        D = _sweep(D, c)
        cr = np.concatenate([np.zeros_like(c[:, :1]), c[:, :0:-1]], axis=1)
        return _sweep(D[:, ::-1], cr)[:, ::-1]

    D = np.where(seed, 0.0, np.inf)
    for _ in range(max_rounds):
        prev = D
        D = both_ways(D, ch)
        D = both_ways(D.T, cv.T).T
        if np.array_equal(D, prev):
            break
    return D


def split_parts(
    image: np.ndarray,
    object_mask: np.ndarray,
    positives: np.ndarray,
    negatives: np.ndarray,
    beta: float = 3.0,
    cache: dict | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Split ``object_mask`` into the part holding the positive seeds and the part holding the negative.

    Each mask pixel goes to the seed set with the smaller geodesic distance inside the mask, with step
    cost ``1 + beta * (dE / dE_med)^2``: ``dE`` is the Lab colour difference of neighbours (5x5 blur) and
    ``dE_med`` its median inside the mask, so texture noise costs little and part edges a lot. On a
    drawn knife (noisy handle and blade, 8 grey levels of noise) this beat a seeded watershed at every
    contrast tried (min part IoU 0.98 vs 0.63-0.99 at a 20-level contrast). Parts are disjoint and
    cover the mask. ``cache`` (a dict kept for one ``image``) keeps each object's step costs and each
    seed set's distances: the graspable and functional prompts split one object with the seed sets
    swapped, and the second split then costs no geodesic.
    """
    image = _check_image(image)
    mask = np.asarray(object_mask, bool)
    if mask.shape != image.shape[:2]:
        raise ValueError(f"object_mask shape {mask.shape} does not match image {image.shape[:2]}")
    pos, neg = _pts(positives), _pts(negatives)
    empty = np.zeros_like(mask)
    if not mask.any() or len(neg) == 0:
        return mask.copy(), empty
    if len(pos) == 0:
        return empty, mask.copy()
    cache = {} if cache is None else cache
    key = (np.packbits(mask).tobytes(), mask.shape, float(beta))
    if key not in cache:
        cache[key] = (_SplitField(image, mask, beta), {})
    field, dists = cache[key]
    part = field.distance(pos, dists) <= field.distance(neg, dists)
    return field.to_frame(part, mask)


class _SplitField:
    """The step costs of the geodesic split of one object in one image (``split_parts``), on the
    object's bounding crop, downscaled to at most ``_SPLIT_MAX_PIXELS``."""

    def __init__(self, image: np.ndarray, mask: np.ndarray, beta: float):
        ys, xs = np.nonzero(mask)
        y1, y2, x1, x2 = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
        s = min(1.0, float(np.sqrt(_SPLIT_MAX_PIXELS / ((y2 - y1) * (x2 - x1)))))
        size = (max(1, round((x2 - x1) * s)), max(1, round((y2 - y1) * s)))
        py1, px1 = max(0, y1 - 2), max(0, x1 - 2)  # blur with a little real context around the mask
        lab_full = cv2.cvtColor(cv2.GaussianBlur(image[py1 : y2 + 2, px1 : x2 + 2], (5, 5), 0), cv2.COLOR_BGR2Lab)
        crop = lab_full[y1 - py1 : y2 - py1, x1 - px1 : x2 - px1]
        m = mask[y1:y2, x1:x2].astype(np.uint8)
        if s < 1:
            crop = cv2.resize(crop, size, interpolation=cv2.INTER_AREA)
            m = cv2.resize(m, size, interpolation=cv2.INTER_NEAREST)
        m = m.astype(bool)
        if not m.any():
            m = np.ones_like(m)
        lab = crop.astype(np.float64)
        inside_h, inside_v = m[:, 1:] & m[:, :-1], m[1:] & m[:-1]
        de_h = np.linalg.norm(lab[:, 1:] - lab[:, :-1], axis=2)
        de_v = np.linalg.norm(lab[1:] - lab[:-1], axis=2)
        both = np.concatenate([de_h[inside_h], de_v[inside_v]])
        ref = max(float(np.median(both)) if both.size else 1.0, 1.0)  # >= 1 dE: flat parts stay finite
        # Capped step costs and a finite wall outside the mask keep the cumulative sums precise in float64.
        self.ch, self.cv = np.zeros(m.shape), np.zeros(m.shape)
        self.ch[:, 1:] = 1 + np.minimum(beta * (de_h / ref) ** 2, 1e4) + 1e6 * ~inside_h
        self.cv[1:, :] = 1 + np.minimum(beta * (de_v / ref) ** 2, 1e4) + 1e6 * ~inside_v
        self.m, self.s, self.origin, self.shape = m, s, (x1, y1), (x2 - x1, y2 - y1)

    def distance(self, points: np.ndarray, dists: dict) -> np.ndarray:
        """Geodesic distance from ``points`` (frame pixels, snapped into the object), kept in ``dists``."""
        key = points.tobytes()
        if key not in dists:
            q, _ = snap_into_mask((points - list(self.origin)) * self.s, self.m, erode_px=1)
            seed = np.zeros_like(self.m)
            seed[q[:, 1].astype(int), q[:, 0].astype(int)] = True
            dists[key] = _geodesic(seed, self.ch, self.cv)
        return dists[key]

    def to_frame(self, part: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The part (crop pixels) as frame masks: (part, rest of the object)."""
        if self.s < 1:
            part = cv2.resize(part.astype(np.uint8), self.shape, interpolation=cv2.INTER_NEAREST) > 0
        (x1, y1), (w, h) = self.origin, self.shape
        pos_mask = np.zeros_like(mask)
        pos_mask[y1 : y1 + h, x1 : x1 + w] = part
        pos_mask &= mask
        return pos_mask, mask & ~pos_mask
