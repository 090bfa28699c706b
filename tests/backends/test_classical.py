import cv2
import numpy as np
import pytest

from egomine.backends import BackendSpec, available, create, identity
from egomine.backends.base import Corresponder, DepthEstimator, Segmenter
from egomine.backends.correspond.classical import normalised_position
from egomine.geometry.masks import mask_box, mask_iou
from tests.geometry.synthetic import draw_tool


def _centre(mask):
    ys, xs = np.nonzero(mask)
    return np.array([xs.mean(), ys.mean()])


@pytest.fixture(scope="module")
def tool():
    return draw_tool(seed=0, angle_deg=15.0)


def test_registered_without_weights():
    for cap in ("segment", "correspond", "depth"):
        assert "classical" in available(cap)
        assert identity(cap, BackendSpec("classical"))["weights_sha256"] is None


def test_segmenter_prompts(tool):
    img, handle, blade = tool
    seg = create("segment", BackendSpec("classical", config={"iters": 4, "margin_px": 4}))
    assert isinstance(seg, Segmenter)
    with pytest.raises(RuntimeError):
        type(seg)().predict(box=(0, 0, 10, 10))
    seg.set_image(img)
    obj = handle | blade
    box = mask_box(obj)
    r = seg.predict(box=box)
    assert mask_iou(r.mask, obj) >= 0.85 and 0 <= r.score <= 1
    pts = np.stack([_centre(handle), _centre(blade)])
    grasp = seg.predict(pts, np.array([1, 0]), box=box)
    func = seg.predict(pts, np.array([0, 1]), box=box)
    assert mask_iou(grasp.mask, handle) >= 0.85 and mask_iou(func.mask, blade) >= 0.85
    assert not (grasp.mask & func.mask).any()
    only_points = seg.predict(pts[:1], np.array([1]))
    x, y = np.rint(pts[0]).astype(int)
    assert only_points.mask[y, x]
    with pytest.raises(ValueError, match="labels"):
        seg.predict(pts, np.array([1]), box=box)
    with pytest.raises(ValueError):
        seg.predict()


def test_correspond_known_affine(tool):
    img, handle, blade = tool
    obj = handle | blade
    h, w = obj.shape
    A = cv2.getRotationMatrix2D((w / 2, h / 2), 12.0, 0.9)
    A[:, 2] += (10, -6)
    dst = cv2.warpAffine(img, A, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    dst_obj = cv2.warpAffine(obj.astype(np.uint8), A, (w, h), flags=cv2.INTER_NEAREST) > 0
    cor = create("correspond", BackendSpec("classical", config={"ratio": 0.75, "min_inliers": 8}))
    assert isinstance(cor, Corresponder)
    for p in (_centre(blade), _centre(handle)):
        r = cor.match_point(img, mask_box(obj), tuple(p), dst, mask_box(dst_obj))
        expected = A @ np.r_[p, 1.0]
        assert r.method in ("homography", "affine")
        assert np.linalg.norm(np.array(r.point) - expected) < 3.0 and 0 < r.score <= 1


def test_correspond_fallback(tool):
    img, handle, blade = tool
    obj = handle | blade
    cor = create("correspond", BackendSpec("classical"))
    flat = np.full_like(img, 127)
    src_box, dst_box = mask_box(obj), (50.0, 20.0, 250.0, 120.0)
    r = cor.match_point(img, src_box, tuple(_centre(blade)), flat, dst_box)
    assert r.method == "normalised_position" and r.extra["transposed"] is False
    assert dst_box[0] <= r.point[0] <= dst_box[2] and dst_box[1] <= r.point[1] <= dst_box[3]
    with pytest.raises(ValueError, match="dst_box"):
        cor.match_point(img, src_box, (0, 0), flat, (5, 5, 1, 1))


def test_normalised_position_transposes_turned_tools():
    # A landscape tool box whose point sits at 80% along its length; the tool turned upright.
    p, transposed = normalised_position((0, 0, 100, 20), (80, 10), (10, 10, 30, 110))
    assert transposed and p == pytest.approx((20, 90))
    p, transposed = normalised_position((0, 0, 100, 100), (25, 75), (0, 0, 10, 10))
    assert not transposed and p == pytest.approx((2.5, 7.5))


def test_classical_depth_is_a_vertical_prior():
    dep = create("depth", BackendSpec("classical"))
    assert isinstance(dep, DepthEstimator)
    d = dep.predict(np.zeros((48, 64, 3), np.uint8))
    assert d.shape == (48, 64) and d.dtype == np.float32
    assert d[0, 0] == 1.0 and d[-1, 0] == 0.0 and np.all(np.diff(d[:, 5]) < 0)
