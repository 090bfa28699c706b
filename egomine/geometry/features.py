"""Local features and their matching: SIFT and ORB always, SURF only where a non-free build has it.

Points are ``(N, 2)`` float32 pixels of the image (OpenCV centre-of-top-left-pixel origin).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from egomine.timing import timed

_DESCRIPTOR_SHAPES = {"sift": (128, np.float32), "surf": (64, np.float32), "orb": (32, np.uint8)}


@dataclass
class Features:
    points: np.ndarray  # (N, 2) float32, x y
    descriptors: np.ndarray  # (N, D): float32 for SIFT/SURF, uint8 for ORB
    method: str

    def __len__(self) -> int:
        return len(self.points)


@lru_cache(maxsize=1)
def _surf_works() -> bool:
    # Builds without the non-free module either lack xfeatures2d or raise on SURF_create.
    try:
        surf = cv2.xfeatures2d.SURF_create()  # type: ignore[attr-defined]
        surf.detect(np.zeros((32, 32), np.uint8), None)
        return True
    except (AttributeError, cv2.error):
        return False


def available_methods() -> list[str]:
    """Feature methods this OpenCV build provides."""
    return ["sift", "orb"] + (["surf"] if _surf_works() else [])


def default_method() -> str:
    """SURF where available (the seed method), else SIFT."""
    return "surf" if _surf_works() else "sift"


def _to_gray(image: np.ndarray) -> np.ndarray:
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8:
        raise ValueError("image must be a uint8 numpy array")
    if image.ndim == 2:
        return image
    if image.ndim == 3 and image.shape[2] == 3:
        return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    if image.ndim == 3 and image.shape[2] == 1:
        return image[:, :, 0]
    raise ValueError(f"image must be HxW or HxWx3, got shape {image.shape}")


def _make(method: str, max_features: int):
    if method == "sift":
        return cv2.SIFT_create(nfeatures=max_features)
    if method == "orb":
        return cv2.ORB_create(nfeatures=max_features)
    if method == "surf" and _surf_works():
        return cv2.xfeatures2d.SURF_create(hessianThreshold=300)  # type: ignore[attr-defined]
    raise ValueError(f"unknown or unavailable feature method {method!r}; available: {available_methods()}")


def detect_and_describe(
    image: np.ndarray, mask: np.ndarray | None = None, method: str = "sift", max_features: int = 4000
) -> Features:
    """Keypoints and descriptors of ``image``; ``mask`` (bool HxW, True = may use) limits where."""
    gray = _to_gray(image)
    m = None
    if mask is not None:
        if mask.shape != gray.shape:
            raise ValueError(f"mask shape {mask.shape} does not match image shape {gray.shape}")
        m = mask.astype(np.uint8) * 255
    det = _make(method, max_features)
    with timed("features"):
        kps, desc = det.detectAndCompute(gray, m)
    dim, dtype = _DESCRIPTOR_SHAPES[method]
    if desc is None or not kps:
        return Features(np.zeros((0, 2), np.float32), np.zeros((0, dim), dtype), method)
    if method == "surf" and len(kps) > max_features:
        # SURF has no feature cap: keep the strongest responses.
        order = np.argsort([-k.response for k in kps], kind="stable")[:max_features]
        kps, desc = [kps[i] for i in order], desc[order]
    pts = np.array([k.pt for k in kps], np.float32).reshape(-1, 2)
    return Features(pts, desc.astype(dtype, copy=False), method)


@timed("matching")
def match_features(a: Features, b: Features, ratio: float = 0.75, mutual: bool = True) -> np.ndarray:
    """Index pairs ``(i_a, i_b)`` passing Lowe's ratio test (kNN, k=2) and, optionally, a mutual check."""
    if a.method != b.method:
        raise ValueError(f"cannot match {a.method} features against {b.method} features")
    empty = np.zeros((0, 2), np.int64)
    if len(a) == 0 or len(b) < 2:
        return empty  # the ratio test needs a second neighbour
    norm = cv2.NORM_HAMMING if a.method == "orb" else cv2.NORM_L2
    bf = cv2.BFMatcher(norm, crossCheck=False)
    pairs = []
    for m in bf.knnMatch(a.descriptors, b.descriptors, k=2):
        if len(m) == 2 and m[0].distance < ratio * m[1].distance:
            pairs.append((m[0].queryIdx, m[0].trainIdx))
    if not pairs:
        return empty
    out = np.array(pairs, np.int64)
    if mutual:
        back = bf.match(b.descriptors, a.descriptors)
        best_a = np.full(len(b), -1, np.int64)
        for m in back:
            best_a[m.queryIdx] = m.trainIdx
        out = out[best_a[out[:, 1]] == out[:, 0]]
    return out
