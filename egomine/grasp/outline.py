"""Top-down antipodal contacts on the outline of an object mask (planar search).

A flat tool lying on a table and seen from above shows almost only its top surface: depth has no
side walls, so contacts cast along the (vertical) surface normals find no opposite contact. The
silhouette still tells where a parallel-jaw gripper descending towards the table can close: at two
outline points whose outward normals, in the support plane, are opposed within the friction cone.
Outline pixels are lifted to 3D with their depth (a median over nearby object pixels, as edge
pixels of real depth are unreliable): with vertical sides that is where the footprint ends, be the
pixel a top edge or, on the near side of a thick object, the foot of a visible side. Normals are
taken perpendicular to the outline's tangent in the support plane (perspective does not preserve
image normals). Each contact is put below the object's local top (the highest object points
nearby), half way down to the table under the finger, so that a finger beside the object neither
slides off its top nor touches the table.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import cv2
import numpy as np

from egomine.grasp.types import Gripper, Intrinsics

# Outline neighbours either side used for the tangent (pixels): smooths the pixel staircase.
_TANGENT_PX = 3
# The fingertip stays this far above the table (metres); below 2 mm of depth a contact is useless.
_TABLE_CLEARANCE_M = 0.002
_MIN_DEPTH_M = 0.002


@dataclass
class OutlineContacts:
    """Candidate contact pairs: 3D contacts (M, 2, 3), pixels (M, 2, 2), antipodality in [0, 1], centredness."""

    contacts: np.ndarray
    pixels: np.ndarray
    antipodal: np.ndarray
    centred: np.ndarray
    approach: np.ndarray  # (M, 3) preferred approach: down the local support normal

    @staticmethod
    def empty() -> OutlineContacts:
        z = np.zeros(0)
        return OutlineContacts(np.zeros((0, 2, 3)), np.zeros((0, 2, 2)), z, z, np.zeros((0, 3)))


def _rays(K: Intrinsics, uv: np.ndarray) -> np.ndarray:
    return np.column_stack([(uv[:, 0] - K.cx) / K.fx, (uv[:, 1] - K.cy) / K.fy, np.ones(len(uv))])


def _outline(obj: np.ndarray) -> list[np.ndarray]:
    """Closed outlines (outer and holes) as (n, 2) pixel arrays (u, v), one per contour of >= 8 pixels."""
    cs, _ = cv2.findContours(obj.astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    return [c[:, 0, :].astype(np.int64) for c in cs if len(c) >= 8]


def _window(img: np.ndarray, keep: np.ndarray, uv: np.ndarray, r: int) -> np.ndarray:
    """Values of ``img`` where ``keep`` (NaN elsewhere) in a (2r+1)^2 window around each pixel: (n, (2r+1)^2)."""
    h, w = keep.shape
    d = np.arange(-r, r + 1)
    uu = np.clip(uv[:, 0, None, None] + d[None, None, :], 0, w - 1)
    vv = np.clip(uv[:, 1, None, None] + d[None, :, None], 0, h - 1)
    return np.where(keep[vv, uu], img[vv, uu], np.nan).reshape(len(uv), -1)


def _table_height(
    depth: np.ndarray,
    K: Intrinsics,
    obj: np.ndarray,
    valid: np.ndarray,
    top: np.ndarray,
    n: np.ndarray,
    t: np.ndarray,
    up: np.ndarray,
    d0: float,
    gripper: Gripper,
) -> np.ndarray:
    """Height of the highest table point under the open finger's footprint at each outline point.

    The footprint (outward from the contact by the opening margin plus the finger's thickness,
    along the outline by the finger's width) is sampled at the outline point's height, projected
    into the image and read back from the depth; where no table is seen there, the support plane
    (height 0) counts.
    """
    h, w = obj.shape
    tn = t / np.maximum(np.linalg.norm(t, axis=1), 1e-12)[:, None]
    out = gripper.open_margin_m + np.linspace(0.0, gripper.finger_thickness_m, 3)
    side = gripper.finger_width_m / 2 * np.linspace(-1.0, 1.0, 5)
    q = (top[:, None, None, :] + out[None, :, None, None] * n[:, None, None, :]
         + side[None, None, :, None] * tn[:, None, None, :]).reshape(len(top), -1, 3)
    z = np.maximum(q[..., 2], 1e-9)
    u = np.rint(K.fx * q[..., 0] / z + K.cx).astype(np.int64)
    v = np.rint(K.fy * q[..., 1] / z + K.cy).astype(np.int64)
    inb = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    u, v = np.clip(u, 0, w - 1), np.clip(v, 0, h - 1)
    table = inb & valid[v, u] & ~obj[v, u]
    p = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones(u.shape)], -1) * depth[v, u][..., None]
    hb = np.where(table, p @ up + d0, -np.inf).max(1)
    return np.maximum(hb, np.where(np.isfinite(hb), -np.inf, 0.0))


def outline_contacts(
    depth: np.ndarray,
    K: Intrinsics,
    obj: np.ndarray,
    valid: np.ndarray,
    region: np.ndarray,
    avoid: np.ndarray,
    plane: np.ndarray,
    use_avoid: bool,
    n_samples: int,
    rng: np.random.Generator,
    cos_fc: float,
    gripper: Gripper,
    stats: dict[str, int],
) -> OutlineContacts:
    """Antipodal outline pairs with both contacts in ``region`` (and off ``avoid`` when ``use_avoid``).

    ``plane`` (a, b, c, d) is the support plane (unit normal towards the camera) that defines "up";
    it need only be locally right. Each sampled outline point is paired with the outline point that
    is most antipodal to it within the gripper opening; ``stats`` counts the rejections.
    """
    up, d0 = plane[:3], plane[3]
    h, w = obj.shape
    blur = cv2.GaussianBlur(obj.astype(np.float32), (0, 0), 1.5)
    gu, gv = cv2.Sobel(blur, cv2.CV_32F, 1, 0), cv2.Sobel(blur, cv2.CV_32F, 0, 1)
    v, u = np.nonzero(obj & valid)
    height = np.full(obj.shape, np.nan)
    height[v, u] = (_rays(K, np.column_stack([u, v]).astype(np.float64)) * depth[v, u][:, None]) @ up + d0
    uv_all, top_all, n_all, t_all = [], [], [], []
    for c in _outline(obj):
        with warnings.catch_warnings():  # no valid object pixel near: NaN, dropped below
            warnings.simplefilter("ignore", RuntimeWarning)
            z = np.nanmedian(_window(depth, obj & valid, c, 1), axis=1)
            top_h = np.nanpercentile(_window(height, obj & valid, c, 3), 90, axis=1)
        top = _rays(K, c) * z[:, None]
        # Tangent in the support plane from neighbours along the closed outline.
        t = np.roll(top, -_TANGENT_PX, 0) - np.roll(top, _TANGENT_PX, 0)
        t -= (t @ up)[:, None] * up
        n = np.cross(t, up)
        n /= np.maximum(np.linalg.norm(n, axis=1), 1e-12)[:, None]
        # Orient outwards: agree with the image normal (down the mask's gradient) lifted to the plane.
        g2 = -np.column_stack([gu[c[:, 1], c[:, 0]], gv[c[:, 1], c[:, 0]]]).astype(np.float64)
        g2 /= np.maximum(np.linalg.norm(g2, axis=1), 1e-12)[:, None]
        r2 = _rays(K, c + 2.0 * g2)
        out = r2 * ((top @ up) / np.where(np.abs(r2 @ up) > 1e-9, r2 @ up, 1e-9))[:, None] - top
        n[(n * out).sum(1) < 0] *= -1
        thick = top_h - _table_height(depth, K, obj, valid, top, n, t, up, d0, gripper)
        # Contact height reference: the outline point moved along "up" to the local top.
        top = top + (top_h - (top @ up + d0))[:, None] * up
        # Outline pixels on the image border are where the view ends, not where the object does.
        inner = (c[:, 0] > 0) & (c[:, 0] < w - 1) & (c[:, 1] > 0) & (c[:, 1] < h - 1) & np.isfinite(z)
        uv_all.append(c[inner]), top_all.append(top[inner]), n_all.append(n[inner]), t_all.append(thick[inner])
    if not uv_all:
        stats.update(outline_candidates=0, outline_sampled=0)
        return OutlineContacts.empty()
    uv, top, nrm, thick = (np.concatenate(a) for a in (uv_all, top_all, n_all, t_all))
    ok = region[uv[:, 1], uv[:, 0]]
    if use_avoid:
        ok &= ~avoid[uv[:, 1], uv[:, 0]]
    # Contact depth below the top edge: half way down to the table under the finger, and the
    # fingertip (reaching past the contact) clear of it.
    depth_below = np.minimum(thick / 2, thick - gripper.tip_margin_m - _TABLE_CLEARANCE_M)
    thin = depth_below < _MIN_DEPTH_M
    stats["outline_candidates"] = int(ok.sum())
    stats["outline_too_thin"] = int((ok & thin).sum())
    ok &= ~thin
    idx = np.nonzero(ok)[0]
    if len(idx) == 0:
        stats["outline_sampled"] = 0
        return OutlineContacts.empty()
    sel = rng.choice(idx, size=min(n_samples, len(idx)), replace=False)
    cpt = top - depth_below[:, None] * up  # contacts on the side wall, below the top edge
    stats["outline_sampled"] = len(sel)
    return _pairs(sel, idx, cpt, nrm, top, uv, region, obj, K, up, cos_fc, gripper.max_opening_m - 0.005, stats)


def _pairs(
    sel: np.ndarray,
    idx: np.ndarray,
    cpt: np.ndarray,
    nrm: np.ndarray,
    top: np.ndarray,
    uv: np.ndarray,
    region: np.ndarray,
    obj: np.ndarray,
    K: Intrinsics,
    up: np.ndarray,
    cos_fc: float,
    max_width: float,
    stats: dict[str, int],
) -> OutlineContacts:
    """For each sampled contact, its most antipodal partner among ``idx``; the pairs that pass."""
    axis = cpt[idx][None, :, :] - cpt[sel][:, None, :]  # (S, R, 3)
    width = np.linalg.norm(axis, axis=2)
    a = axis / np.maximum(width, 1e-12)[..., None]
    anti = np.minimum(-(nrm[sel][:, None, :] * a).sum(2), (nrm[idx][None, :, :] * a).sum(2))
    fits = (width >= 0.003) & (width <= max_width)
    # The closing segment must cross the object (a pair across a gap between tines is no grasp).
    mid = (top[sel][:, None, :] + top[idx][None, :, :]) / 2
    mu = np.clip(np.rint(K.fx * mid[..., 0] / mid[..., 2] + K.cx), 0, K.width - 1).astype(np.int64)
    mv = np.clip(np.rint(K.fy * mid[..., 1] / mid[..., 2] + K.cy), 0, K.height - 1).astype(np.int64)
    fits &= obj[mv, mu]
    score = np.where(fits, anti, -np.inf)
    best = score.argmax(1)
    rows = np.arange(len(sel))
    b_anti = score[rows, best]
    stats["outline_no_pair"] = int(np.isinf(b_anti).sum())
    stats["outline_friction"] = int((np.isfinite(b_anti) & (b_anti < cos_fc)).sum())
    keep = b_anti >= cos_fc
    # A pair found from both of its ends is one grasp: keep its first occurrence.
    pair = np.sort(np.stack([sel, idx[best]], 1), axis=1)
    _, first = np.unique(pair, axis=0, return_index=True)
    stats["outline_duplicate"] = int(keep.sum() - keep[first].sum())
    keep &= np.isin(rows, first)
    i, j = sel[keep], idx[best[keep]]
    dt = cv2.distanceTransform(region.astype(np.uint8), cv2.DIST_L2, 5)
    m_u, m_v = mu[rows, best][keep], mv[rows, best][keep]
    return OutlineContacts(
        contacts=np.stack([cpt[i], cpt[j]], 1),
        pixels=np.stack([uv[i], uv[j]], 1).astype(np.float64),
        antipodal=(b_anti[keep] - cos_fc) / (1 - cos_fc),
        centred=dt[m_v, m_u] / max(float(dt.max()), 1e-6),
        approach=np.tile(-up, (len(i), 1)),
    )
