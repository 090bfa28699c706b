import numpy as np
import pytest

from egomine.geometry.features import available_methods, default_method, detect_and_describe, match_features
from tests.geometry.synthetic import texture


def test_methods():
    methods = available_methods()
    assert {"sift", "orb"} <= set(methods)
    assert default_method() in methods
    assert ("surf" in methods) == (default_method() == "surf")


@pytest.mark.parametrize("method,dim,dtype", [("sift", 128, np.float32), ("orb", 32, np.uint8)])
def test_detect_respects_mask_and_shapes(method, dim, dtype):
    img = texture(seed=3)
    mask = np.zeros(img.shape[:2], bool)
    mask[40:200, 100:300] = True
    f = detect_and_describe(img, mask, method=method, max_features=500)
    assert 50 < len(f) <= 500
    assert f.points.dtype == np.float32 and f.points.shape == (len(f), 2)
    assert f.descriptors.shape == (len(f), dim) and f.descriptors.dtype == dtype
    xs, ys = np.rint(f.points).astype(int).T
    assert mask[ys, xs].all()


@pytest.mark.parametrize("method", ["sift", "orb"])
def test_match_shifted_image(method):
    img = texture(seed=4)
    shifted = np.roll(img, (5, 9), axis=(0, 1))
    fa, fb = detect_and_describe(img, method=method), detect_and_describe(shifted, method=method)
    plain = match_features(fa, fb, ratio=0.75, mutual=False)
    mutual = match_features(fa, fb, ratio=0.75, mutual=True)
    assert len(mutual) > 100 and len(mutual) <= len(plain)
    assert {tuple(p) for p in mutual} <= {tuple(p) for p in plain}
    d = fb.points[mutual[:, 1]] - fa.points[mutual[:, 0]]
    tol = 1.0 if method == "sift" else 3.0  # ORB's coarse pyramid levels quantise positions
    assert np.mean(np.all(np.abs(d - [9, 5]) < tol, axis=1)) > 0.9


def test_empty_and_bad_inputs():
    flat = np.full((64, 64, 3), 128, np.uint8)
    f = detect_and_describe(flat)
    assert len(f) == 0 and f.descriptors.shape == (0, 128)
    assert match_features(f, detect_and_describe(texture(64, 64))).shape == (0, 2)
    with pytest.raises(ValueError, match="uint8"):
        detect_and_describe(flat.astype(np.float32))
    with pytest.raises(ValueError, match="mask shape"):
        detect_and_describe(flat, np.ones((10, 10), bool))
    with pytest.raises(ValueError, match="unknown"):
        detect_and_describe(flat, method="akaze")
    with pytest.raises(ValueError, match="cannot match"):
        match_features(detect_and_describe(flat, method="orb"), f)
