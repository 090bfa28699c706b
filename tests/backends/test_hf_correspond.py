"""DINOv2 correspondence on a tiny random model: geometry, self-matching, shifts, the mutual check."""

from __future__ import annotations

import copy
import os

import cv2
import numpy as np
import pytest

os.environ["HF_HUB_OFFLINE"] = "1"
pytest.importorskip("torch")
pytest.importorskip("transformers")

from egomine.backends.correspond.hf import CropGeometry, Dinov2Corresponder  # noqa: E402
from egomine.testing.random_models import build_dinov2  # noqa: E402

BOX = (30.0, 20.0, 150.0, 100.0)


@pytest.fixture(scope="module")
def dino(tmp_path_factory):
    return Dinov2Corresponder(str(build_dinov2(tmp_path_factory.mktemp("dino"))), device="cpu", crop_size=112)


@pytest.fixture(scope="module")
def frame():
    noise = np.random.default_rng(2).integers(0, 255, (120, 200, 3), dtype=np.uint8)
    return cv2.GaussianBlur(noise, (5, 5), 0)


def test_features_shape_norm_and_aspect(dino, frame):
    f, g = dino.features(frame, BOX)
    assert (g.x0, g.y0, g.width, g.height) == (30, 20, 121, 81)
    assert (g.grid_w, g.grid_h) == (8, round(81 * 8 / 121))  # longest side 112 px = 8 patches of 14
    assert f.shape[:2] == (g.grid_h, g.grid_w) and f.shape[2] == 32
    np.testing.assert_allclose(np.linalg.norm(f, axis=2), 1.0, atol=1e-5)


def test_grid_round_trip():
    g = CropGeometry(x0=10, y0=5, width=30, height=20, grid_w=3, grid_h=2)
    assert g.to_grid((10 + 4.5, 5 + 4.5)) == pytest.approx((0.0, 0.0))  # centre of the first patch
    for p in [(12.3, 7.7), (38.9, 24.0)]:
        assert g.to_frame(*g.to_grid(p)) == pytest.approx(p)


def test_identical_crops_map_points_to_themselves(dino, frame):
    _, g = dino.features(frame, BOX)
    for j, i in [(0, 0), (3, 2), (7, 4), (5, 1)]:  # patch centres: the query is exactly one patch
        p = g.to_frame(j, i)
        r = dino.match_point(frame, BOX, p, frame, BOX)
        assert np.hypot(r.point[0] - p[0], r.point[1] - p[1]) < 0.5 * g.patch_px
        assert r.extra["mutual_ok"] and r.score > 0.9
    pts = np.random.default_rng(3).uniform([32, 22], [148, 98], (20, 2))
    err = [np.hypot(*np.subtract(dino.match_point(frame, BOX, tuple(p), frame, BOX).point, p)) for p in pts]
    assert np.mean(np.array(err) < g.patch_px) >= 0.9


def test_shifted_copy_maps_points_by_the_shift(dino, frame):
    dx, dy = 13, 7
    shifted = cv2.warpAffine(frame, np.float32([[1, 0, dx], [0, 1, dy]]), (200, 120))
    dst_box = (BOX[0] + dx, BOX[1] + dy, BOX[2] + dx, BOX[3] + dy)
    _, g = dino.features(frame, BOX)
    pts = np.random.default_rng(4).uniform([32, 22], [148, 98], (20, 2))
    res = [dino.match_point(frame, BOX, tuple(p), shifted, dst_box) for p in pts]
    field = dino.correspondence(frame, BOX, shifted, dst_box)  # both patch fields once, for every point
    assert field.evidence and 0 <= field.score <= 1 and [field.map(tuple(p)) for p in pts] == res
    err = np.array(
        [np.hypot(r.point[0] - p[0] - dx, r.point[1] - p[1] - dy) for r, p in zip(res, pts, strict=True)]
    )
    assert np.mean(err < g.patch_px) >= 0.9 and np.median(err) < 0.6 * g.patch_px
    for r in res:
        assert (
            dst_box[0] - 0.5 <= r.point[0] <= dst_box[2] + 1
            and dst_box[1] - 0.5 <= r.point[1] <= dst_box[3] + 1
        )


def test_mutual_check_lowers_the_score(dino, frame):
    """Hand-made feature maps: the best target patch maps back to a different source patch."""
    e = np.eye(3, dtype=np.float32)
    src = e[None]  # 1x3 grid, one-hot patches
    geo = CropGeometry(x0=0, y0=0, width=30, height=10, grid_w=3, grid_h=1)

    def with_dst(mid: np.ndarray) -> Dinov2Corresponder:
        mid = mid / np.linalg.norm(mid)
        dst = np.stack([e[1], mid, e[1]])[None]
        d = copy.copy(dino)
        d.features = lambda image, box: (src, geo) if box == "src" else (dst, geo)
        return d

    query = geo.to_frame(0, 0)  # source patch 0: feature e0
    ok = with_dst(np.array([0.8, 0.0, 0.6])).match_point(frame, "src", query, frame, "dst")
    bad = with_dst(np.array([0.6, 0.0, 0.8])).match_point(frame, "src", query, frame, "dst")
    for r in (ok, bad):
        assert r.point == pytest.approx(geo.to_frame(1, 0))  # best target patch: the middle one
    assert ok.extra["mutual_ok"] and ok.score == pytest.approx(0.8, abs=1e-5)
    # The middle target patch is closer to source patch 2 (0.8) than to patch 0 (0.6): 2 patches away.
    assert not bad.extra["mutual_ok"] and bad.extra["mutual_error_px"] == pytest.approx(20.0)
    assert bad.score == pytest.approx(0.6 * dino.mutual_penalty, abs=1e-5)


def test_bad_boxes_are_refused(dino, frame):
    with pytest.raises(ValueError, match="under 2x2"):
        dino.features(frame, (500.0, 500.0, 600.0, 600.0))
    with pytest.raises(ValueError, match="invalid box"):
        dino.features(frame, (50.0, 50.0, 10.0, 60.0))
