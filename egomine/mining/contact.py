"""Contact points: where the hand touches the object in the contact frame (seed 5.2.1)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from egomine.geometry.masks import fill_holes, largest_contour, mask_window
from egomine.geometry.sampling import (
    centre_on_part,
    farthest_point_sampling,
    interior,
    nearest_to,
    snap_into_mask,
)
from egomine.geometry.segmentation import object_coloured
from egomine.mining.cleanview import wrist_point
from egomine.types import Box, box_centre


def contact_points(hand_mask: np.ndarray, overlap: Box, *, n_sample: int, n_keep: int,
                   min_points: int) -> tuple[np.ndarray, str, dict]:
    """Points on the hand contour inside the overlap box: FPS to ``n_sample``, keep the ``n_keep``
    nearest the overlap centre. Falls back to mask pixels in the box, then to the box centre;
    returns (points (K,2), path, numbers)."""
    x1, y1, x2, y2 = overlap
    centre = np.array(box_centre(overlap), np.float32)
    contour = largest_contour(hand_mask) if hand_mask.any() else np.zeros((0, 2), np.int32)
    inside = contour[(contour[:, 0] >= x1) & (contour[:, 0] <= x2) & (contour[:, 1] >= y1) & (contour[:, 1] <= y2)]
    numbers = {"contour_points": len(contour), "contour_in_overlap": len(inside)}
    if len(inside) >= min_points:
        pts, path = inside.astype(np.float32), "contour"
    else:
        ys, xs = np.nonzero(hand_mask[int(max(0, y1)):int(y2) + 1, int(max(0, x1)):int(x2) + 1])
        if len(xs) >= min_points:
            pts = np.stack([xs + int(max(0, x1)), ys + int(max(0, y1))], 1).astype(np.float32)
            path = "mask_in_overlap"
        else:
            return centre[None], "overlap_centre", numbers
    # Start FPS at the point nearest the centre: deterministic and independent of contour order.
    start = int(np.argmin(((pts - centre) ** 2).sum(1)))
    sampled = pts[farthest_point_sampling(pts, min(n_sample, len(pts)), start=start)]
    kept = sampled[nearest_to(sampled, centre, min(n_keep, len(sampled)))]
    return kept, path, numbers


def covered_region(object_mask: np.ndarray, hand_mask_contact: np.ndarray, H_contact_to_pre: np.ndarray
                   ) -> np.ndarray:
    """The object pixels of the pre-contact frame that the hand covers at contact: the contact
    frame's hand mask carried by the homography onto the pre-contact view, within the object."""
    h, w = object_mask.shape
    hand = cv2.warpPerspective(hand_mask_contact.astype(np.uint8), H_contact_to_pre, (w, h),
                               flags=cv2.INTER_NEAREST, borderValue=0).astype(bool)
    return object_mask & hand


def grasp_points_in(region: np.ndarray, near: np.ndarray, k: int, erode_px: int) -> np.ndarray:
    """``k`` distinct points spread over the interior of ``region`` (eroded where it is wide
    enough, its ridge where it is thin: egomine.geometry.sampling.interior), farthest-point sampled
    from the pixel nearest ``near``'s centroid. Fewer if the region has fewer pixels."""
    pix = np.argwhere(interior(region, erode_px))[:, ::-1].astype(np.float32)
    if len(pix) == 0:
        return np.zeros((0, 2), np.float32)
    centre = np.asarray(near, np.float32).reshape(-1, 2).mean(0)
    start = int(np.argmin(((pix - centre) ** 2).sum(1)))
    return pix[farthest_point_sampling(pix, min(k, len(pix)), start=start)]


def fingers_mask(hand_mask: np.ndarray, hand_box: Box) -> np.ndarray:
    """The distal half of the hand: its pixels farther from the wrist (egomine.mining.cleanview.
    wrist_point) than the median. A hand takes a mug by the handle with its fingers while the palm
    lies against the body; the fingers' cover is the grasp."""
    h, w = hand_mask.shape
    ys, xs = np.nonzero(hand_mask)
    out = np.zeros_like(hand_mask, dtype=bool)
    if len(xs) == 0:
        return out
    wx, wy = wrist_point(hand_box, (w, h))
    d = np.hypot(xs - wx, ys - wy)
    keep = d >= np.median(d)
    out[ys[keep], xs[keep]] = True
    return out


def wrappable(mask: np.ndarray, width_px: float) -> np.ndarray:
    """Pixels of ``mask`` on parts thinner than ``width_px``: nothing within ``width_px`` of them
    lies ``width_px / 2`` deep inside the mask. A cup's body near its rim is not thin (its interior
    is near); the loop of its handle, away from the body, is."""
    r = max(1, int(round(width_px)))
    out = np.zeros(mask.shape, bool)
    win = mask_window(mask, r + 1)  # the dilation reaches r px; a 41 px kernel over a frame cost 6 ms
    if win is None:
        return out
    m = mask[win].astype(np.uint8)
    dist = cv2.distanceTransform(m, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    deepest = cv2.dilate(dist, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
    out[win] = (m > 0) & (deepest < width_px / 2)
    return out


def grasp_from_cover(solid: np.ndarray, hand_mask_contact: np.ndarray, hand_box: Box, H_contact_to_pre: np.ndarray,
                     projected: np.ndarray, *, erode_px: int, min_frac: float,
                     wrap_frac: float = 0.5) -> tuple[np.ndarray | None, str, int]:
    """Grasp points in the pre-contact view from where the hand lies on the object at contact.

    Fingers close around what is thin enough to wrap (``wrappable`` at ``wrap_frac`` of the hand
    box's shorter side: a handle, not a cup's body that the palm rests against), so the covered
    region is taken in this order, the first that is at least ``min_frac`` of the object: the
    fingers' cover of wrappable parts, the hand's cover of them, the fingers' cover, the hand's.
    Returns (points or None, source, covered px); None where the hand covers too little."""
    need = max(1.0, min_frac * solid.sum())
    width = wrap_frac * min(hand_box[2] - hand_box[0], hand_box[3] - hand_box[1])
    thin = wrappable(solid, width)
    fingers = covered_region(solid, fingers_mask(hand_mask_contact, hand_box), H_contact_to_pre)
    hand = covered_region(solid, hand_mask_contact, H_contact_to_pre)
    for source, region in (("finger_cover_thin", fingers & thin), ("hand_cover_thin", hand & thin),
                           ("finger_cover", fingers), ("hand_cover", hand)):
        if region.sum() >= need:
            pts = grasp_points_in(region, projected, len(projected), erode_px).astype(np.float64)
            return pts, source, int(region.sum())
    return None, "none", 0


def enclosed_holes(image: np.ndarray, mask: np.ndarray, clear_tau: float) -> np.ndarray:
    """The pixels of ``mask`` unlike the object's own colours (``object_coloured`` with ``clear_tau``)
    that those colours enclose: a cup handle's loop, which GrabCut fills and the see-through test keeps
    (the table's colour is then among the mask's). A part coloured like the table at the object's end
    is not enclosed. None of ``mask`` where ``clear_tau`` <= 0."""
    if clear_tau <= 0:
        return np.zeros_like(np.asarray(mask, bool))
    own = object_coloured(image, mask, clear_tau=clear_tau)
    return fill_holes(own) & ~own


def grip_region(image: np.ndarray, mask: np.ndarray, solid: np.ndarray, clear_tau: float) -> np.ndarray:
    """Where the grasp points may lie: ``solid`` without the holes the object's own colours enclose
    (``enclosed_holes``; ``clear_tau`` 0: ``solid`` itself). A handle coloured like the table is not
    enclosed, and keeps its points."""
    return solid & ~enclosed_holes(image, mask, clear_tau)


@dataclass
class ObjectGrasp:
    """The object as the grasp points see it, and the points (``grasp_on_object``)."""

    solid: np.ndarray  # the object without the table seen through it (object_coloured)
    grip: np.ndarray  # where grasp points may lie (grip_region)
    points: np.ndarray
    moved: np.ndarray  # which points moved from their projection
    source: str  # finger_cover_thin | hand_cover_thin | finger_cover | hand_cover | snapped_contour
    covered_px: int


def grasp_on_object(image: np.ndarray, mask: np.ndarray, hand_mask_contact: np.ndarray, hand_box: Box,
                    H_contact_to_pre: np.ndarray, projected: np.ndarray, *, clear_tau: float, erode_px: int,
                    min_frac: float, centre_px: int) -> ObjectGrasp:
    """The grasp points on the object ``mask`` of the pre-contact view ``image``: where the fingers lie
    on it at contact (``grasp_points``), on its own colours and never in a hole they enclose."""
    solid = object_coloured(image, mask)  # not the table seen through a ring handle; the blob is kept too
    grip = grip_region(image, mask, solid, clear_tau)
    pts, moved, source, covered = grasp_points(grip, hand_mask_contact, hand_box, H_contact_to_pre, projected,
                                               erode_px=erode_px, min_frac=min_frac, centre_px=centre_px)
    return ObjectGrasp(solid, grip, pts, moved, source, covered)


def grasp_points(solid: np.ndarray, hand_mask_contact: np.ndarray, hand_box: Box, H_contact_to_pre: np.ndarray,
                 projected: np.ndarray, *, erode_px: int, min_frac: float,
                 centre_px: int = 0) -> tuple[np.ndarray, np.ndarray, str, int]:
    """The grasp points in the pre-contact view: from the hand's cover of the object
    (``grasp_from_cover``), else the projected contour points snapped into the object; then each
    moved onto the middle of the part within ``centre_px`` (``centre_on_part``; 0: not). Returns
    (points, which points moved, source, covered px)."""
    pts, source, covered = grasp_from_cover(solid, hand_mask_contact, hand_box, H_contact_to_pre, projected,
                                            erode_px=erode_px, min_frac=min_frac)
    if pts is not None:
        moved = np.ones(len(pts), bool)
    else:
        pts, moved = snap_into_mask(projected, solid, erode_px)
        source = "snapped_contour"
    anchor = tuple(np.asarray(pts, np.float64).reshape(-1, 2).mean(0)) if len(pts) else None
    return centre_on_part(pts, solid, centre_px, anchor), moved, source, covered
