import cv2
import numpy as np
import pytest

from egomine.backends import BackendSpec, available, create, identity
from egomine.backends.base import Corresponder, DepthEstimator, Segmenter, predict_coarse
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


def test_a_coarse_region_is_segmented_on_a_smaller_crop_and_keeps_its_outline():
    # A hand-sized blob with two 4 px fingers on a textured table, at 456x256.
    rng = np.random.default_rng(3)
    img = rng.integers(90, 130, (256, 456, 3), dtype=np.uint8)
    hand = np.zeros((256, 456), np.uint8)
    cv2.ellipse(hand, (200, 140), (30, 22), 0, 0, 360, 1, -1)
    hand[100:125, 185:189] = 1
    hand[100:125, 205:209] = 1
    img[hand > 0] = (60, 120, 200)
    seg = create("segment", BackendSpec("classical"))
    seg.set_image(img)
    box = mask_box(hand > 0)
    fine, coarse = seg.predict(box=box), seg.predict(box=box, coarse=True)
    assert mask_iou(fine.mask, hand > 0) >= 0.9 and mask_iou(coarse.mask, hand > 0) >= 0.9
    assert coarse.mask[110, 186:188].all()  # a finger is kept
    assert np.array_equal(predict_coarse(seg, box=box).mask, coarse.mask)

    class OldSegmenter:  # a third-party backend written before the keyword
        def predict(self, points=None, labels=None, box=None, multimask=True, mask_prior=None):
            return fine

    assert predict_coarse(OldSegmenter(), box=box) is fine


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
    # One fitted correspondence carries every point the same way, with image evidence behind it.
    corr = cor.correspondence(img, mask_box(obj), dst, mask_box(dst_obj))
    assert corr.evidence and corr.map(tuple(_centre(blade))) == cor.match_point(img, mask_box(obj),
                                                                                 tuple(_centre(blade)), dst, mask_box(dst_obj))


def test_correspond_fallback(tool):
    img, handle, blade = tool
    obj = handle | blade
    cor = create("correspond", BackendSpec("classical"))
    flat = np.full_like(img, 127)
    src_box, dst_box = mask_box(obj), (50.0, 20.0, 250.0, 120.0)
    r = cor.match_point(img, src_box, tuple(_centre(blade)), flat, dst_box)
    assert r.method == "normalised_position" and r.extra["transposed"] is False
    # No model: the correspondence says so before any point is asked of it (the use view's point is
    # then not computed), and every point it maps is a box position with the fallback's score.
    corr = cor.correspondence(img, src_box, flat, dst_box)
    assert not corr.evidence and corr.score == r.score and corr.map((10.0, 10.0)).method == "normalised_position"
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


# -- full-resolution frames ----------------------------------------------------------------------
def _up(img: np.ndarray, masks: list[np.ndarray], width: int = 1920, height: int = 1080):
    """``img`` and its masks scaled to a full-HD frame, as EPIC's videos are."""
    big = cv2.resize(img, (width, height), interpolation=cv2.INTER_LINEAR)
    return big, [cv2.resize(m.astype(np.uint8), (width, height), interpolation=cv2.INTER_NEAREST) > 0 for m in masks]


def _teaspoon_by_yoghurt(width: int, height: int, seed: int = 0):
    """A thin steel teaspoon lying beside a white yoghurt pot on a wooden table; the spoon's box takes
    in part of the pot. Drawn at the size given (so edges are as sharp as a real frame's)."""
    rng = np.random.default_rng(seed)
    s = width / 456
    y, x = np.mgrid[0:height, 0:width].astype(np.float32)
    grain = 12 * np.sin(x / (9 * s) + 3 * np.sin(y / (40 * s))) + rng.normal(0, 4, (height, width))
    img = np.dstack([70 + grain, 110 + grain, 160 + grain])
    pot = np.zeros((height, width), np.uint8)
    cv2.circle(pot, (int(250 * s), int(130 * s)), int(42 * s), 1, -1)
    pot = pot.astype(bool)
    img[pot] = (225, 232, 238)
    img[pot] += rng.normal(0, 3, (pot.sum(), 3))
    spoon = np.zeros((height, width), np.uint8)
    cv2.line(spoon, (int(150 * s), int(180 * s)), (int(205 * s), int(118 * s)), 1, max(1, int(3 * s)))
    cv2.ellipse(spoon, (int(211 * s), int(110 * s)), (int(8 * s), int(5 * s)), -50, 0, 360, 1, -1)
    spoon = spoon.astype(bool) & ~pot
    img[spoon] = (175, 172, 168)
    img[spoon] += rng.normal(0, 5, (spoon.sum(), 3))
    img = cv2.GaussianBlur(np.clip(img, 0, 255).astype(np.uint8), (0, 0), 0.6 * s)
    return img, spoon, pot


def _plain_grabcut(img: np.ndarray, box) -> np.ndarray:
    gc = np.zeros(img.shape[:2], np.uint8)
    x1, y1, x2, y2 = (int(round(v)) for v in box)
    cv2.setRNGSeed(0)
    cv2.grabCut(img, gc, (x1, y1, x2 - x1, y2 - y1), np.zeros((1, 65)), np.zeros((1, 65)), 5,
                cv2.GC_INIT_WITH_RECT)
    return np.isin(gc, (cv2.GC_FGD, cv2.GC_PR_FGD))


def test_full_hd_frame_is_segmented_at_the_working_size_and_masked_at_frame_size(tool):
    img, handle, blade = tool
    big, (bh, bb) = _up(img, [handle, blade])
    s = 1920 / img.shape[1]
    seg = create("segment", BackendSpec("classical"))
    seg.set_image(big)
    box = tuple(v * s for v in mask_box(handle | blade))
    r = seg.predict(box=box)
    assert r.mask.shape == (1080, 1920) and r.extra["work_scale"] < 1
    assert mask_iou(r.mask, bh | bb) >= 0.85
    pts = np.stack([_centre(bh), _centre(bb)])
    grasp = seg.predict(pts, np.array([1, 0]), box=box)
    assert mask_iou(grasp.mask, bh) >= 0.8 and grasp.mask.shape == (1080, 1920)


def test_frames_at_the_working_size_take_the_path_they_always_took(tool):
    img, handle, blade = tool
    box = mask_box(handle | blade)
    pts = np.stack([_centre(handle), _centre(blade)])
    out = []
    for work_side in (640, 100_000):  # 456x256 is below the default working size: nothing scaled
        seg = create("segment", BackendSpec("classical", config={"work_side": work_side}))
        seg.set_image(img)
        out.append([seg.predict(box=box), seg.predict(pts, np.array([1, 0]), box=box)])
    for a, b in zip(*out, strict=True):
        assert np.array_equal(a.mask, b.mask) and a.score == b.score and "work_scale" not in a.extra


@pytest.mark.parametrize("width", [960, 1920])
def test_teaspoon_beside_a_yoghurt_pot_at_full_resolution(width):
    img, spoon, pot = _teaspoon_by_yoghurt(width, round(width * 256 / 456))
    seg = create("segment", BackendSpec("classical"))
    seg.set_image(img)
    m = seg.predict(box=mask_box(spoon)).mask
    assert mask_iou(m, spoon) >= 0.8
    assert (m & pot).sum() <= 0.05 * m.sum()  # the mask does not leak into the pot


def _tray_scene(seed: int = 30) -> tuple[np.ndarray, np.ndarray, tuple]:
    """A box around an object on a tray of nearly its colour, the tray only a little larger than the
    box: GrabCut on the crop around the box takes the object for tray (an empty mask) while plain
    GrabCut with the rectangle, whose background model is the whole frame, finds it."""
    rng = np.random.default_rng(seed)
    w, h = 456, 256
    img = np.zeros((h, w, 3), np.float64)
    img[:] = (160, 120, 90)
    img += rng.normal(0, 8, (h, w, 3))
    x0, y0 = int(rng.integers(120, 260)), int(rng.integers(70, 150))
    tray = tuple(float(v) for v in rng.integers(30, 220, 3))
    pad = int(rng.integers(4, 40))
    cv2.rectangle(img, (x0 - pad, y0 - pad), (x0 + 100 + pad, y0 + 40 + pad), tray, -1)
    img[y0 - pad:y0 + 40 + pad, x0 - pad:x0 + 100 + pad] += rng.normal(0, 10, (40 + 2 * pad, 100 + 2 * pad, 3))
    d = rng.normal(0, 25, 3)
    obj = np.zeros((h, w), np.uint8)
    axes, angle = (int(rng.integers(10, 45)), int(rng.integers(5, 18))), float(rng.uniform(0, 180))
    cv2.ellipse(obj, (x0 + 50, y0 + 20), axes, angle, 0, 360, 1, -1)
    cv2.ellipse(img, (x0 + 50, y0 + 20), axes, angle, 0, 360, tuple(float(v) for v in np.array(tray) + d), -1)
    return np.clip(img, 0, 255).astype(np.uint8), obj > 0, (float(x0), float(y0), float(x0 + 100), float(y0 + 40))


@pytest.mark.parametrize("full_hd", [False, True])
def test_never_an_empty_mask_where_plain_grabcut_finds_one(full_hd):
    from egomine.geometry.segmentation import segment_in_box

    img, obj, box = _tray_scene()
    crop, _ = segment_in_box(img, box, iters=1, margin_px=1, part_gap_px=4,
                             refine={"band_px": 1, "threshold": 0.6, "window_px": 9})
    assert not crop.any()  # the failure this guards against
    if full_hd:
        s = 1920 / img.shape[1]
        img, (obj,) = _up(img, [obj])
        box = tuple(v * s for v in box)
    plain = _plain_grabcut(img, box)
    assert plain.any()
    # Above the working size by default; at EPIC's 456x256 with the option (old output by default).
    seg = create("segment", BackendSpec("classical", config={} if full_hd else {"small_rect_fallback": True}))
    seg.set_image(img)
    m = seg.predict(box=box).mask
    assert m.any() and mask_iou(m, obj) >= mask_iou(plain, obj) - 0.05
