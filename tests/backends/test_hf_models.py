"""OWLv2 detection, Depth Anything and CLIP text backends on tiny random models."""

from __future__ import annotations

import os

import cv2
import numpy as np
import pytest

os.environ["HF_HUB_OFFLINE"] = "1"
pytest.importorskip("torch")
pytest.importorskip("transformers")

from egomine.backends.depth.hf import DepthAnythingEstimator, input_shape  # noqa: E402
from egomine.backends.detect.hf import Owlv2Detector, boxes_to_frame, nms  # noqa: E402
from egomine.backends.hf_common import CLIP_MEAN, CLIP_STD, depth_to_png16, png16_to_depth  # noqa: E402
from egomine.backends.registry import BackendError  # noqa: E402
from egomine.backends.text.hf import ClipTextEmbedder  # noqa: E402
from egomine.testing.random_models import build_clip, build_depth_anything, build_owlv2  # noqa: E402

H, W = 90, 160


@pytest.fixture(scope="module")
def frame():
    return np.random.default_rng(5).integers(0, 255, (H, W, 3), dtype=np.uint8)


@pytest.fixture(scope="module")
def owl(tmp_path_factory):
    return Owlv2Detector(str(build_owlv2(tmp_path_factory.mktemp("owl"))), device="cpu", nms_iou=None)


def test_owl_boxes_are_scaled_by_the_padded_square():
    # Frame 160 wide, 90 high: OWLv2 saw a 160x160 square, so y is normalised by 160, not 90.
    b = boxes_to_frame(np.array([[0.5, 0.25, 0.5, 0.25]]), H, W)[0]
    np.testing.assert_allclose(b, [40 - 0.5, 20 - 0.5, 120 - 0.5, 60 - 0.5])
    clipped = boxes_to_frame(np.array([[0.5, 0.5, 1.0, 1.0]]), H, W)[0]  # reaches into the padding
    np.testing.assert_allclose(clipped, [-0.5, -0.5, W - 0.5, H - 0.5])


def test_owl_input_is_padded_bottom_right(owl, frame):
    x = owl.preprocess(frame)
    assert x.shape == (3, 64, 64)
    grey = (128 / 255 - np.array(CLIP_MEAN)) / np.array(CLIP_STD)
    rows = int(64 * H / W)  # image rows in the resized square
    np.testing.assert_allclose(
        x[:, rows + 2 :, :], np.broadcast_to(grey[:, None, None], x[:, rows + 2 :].shape), atol=1e-5
    )
    assert np.abs(x[:, : rows - 2] - grey[:, None, None]).max() > 0.5  # the picture is at the top


def test_owl_detections_are_raw_predictions_in_frame_pixels(owl, frame):
    queries = ["knife", "cutting board"]
    scores, boxes = owl.raw(frame, queries)
    assert scores.shape == (16, 2) and boxes.shape == (16, 4)  # 4x4 patches, 2 queries
    dets = owl.detect(frame, queries, threshold=0.0)
    expected = boxes_to_frame(boxes, H, W)
    assert dets  # threshold 0: every patch whose box is not wholly in the padding
    assert [d.score for d in dets] == sorted((d.score for d in dets), reverse=True)
    for d in dets:
        i = int(np.argmin(np.abs(expected - np.array(d.box)).sum(axis=1)))
        np.testing.assert_allclose(d.box, expected[i], atol=1e-6)
        assert d.label == queries[int(scores[i].argmax())] and d.score == pytest.approx(scores[i].max())
        assert -0.5 <= d.box[0] < d.box[2] <= W - 0.5 and -0.5 <= d.box[1] < d.box[3] <= H - 0.5
    assert owl.detect(frame, queries, threshold=1.0) == []
    with pytest.raises(ValueError, match="queries"):
        owl.detect(frame, [], 0.1)


def test_nms_keeps_the_best_of_overlapping_boxes():
    boxes = np.array([[0, 0, 10, 10], [1, 1, 11, 11], [20, 20, 30, 30]], float)
    assert nms(boxes, np.array([0.5, 0.9, 0.4]), 0.5).tolist() == [1, 2]
    assert nms(boxes, np.array([0.5, 0.9, 0.4]), 0.9).tolist() == [1, 0, 2]


@pytest.fixture(scope="module")
def depth(tmp_path_factory):
    return DepthAnythingEstimator(
        str(build_depth_anything(tmp_path_factory.mktemp("depth"))), device="cpu", input_size=56
    )


def test_input_shape_lower_bound_multiple_of_patch():
    for h, w in [(90, 160), (256, 456), (1080, 1920), (300, 200)]:
        ih, iw = input_shape(h, w, 518, 14)
        assert ih % 14 == 0 and iw % 14 == 0 and min(ih, iw) >= 518
        assert abs(iw / ih - w / h) < 0.05
    assert input_shape(256, 456, 518, 14) == (518, 924)


def test_depth_is_frame_sized_and_farther_is_larger(depth, frame):
    d = depth.predict(frame)
    assert d.shape == (H, W) and d.dtype == np.float32
    assert d.min() == pytest.approx(0.0) and d.max() == pytest.approx(1.0)
    disparity = depth.raw(frame)
    assert disparity.shape == (H, W) and disparity.std() > 0
    # Relative models predict disparity: the nearest point (largest disparity) gets depth 0.
    assert d.flat[int(np.argmax(disparity))] == pytest.approx(0.0)
    assert d.flat[int(np.argmin(disparity))] == pytest.approx(1.0)


def test_png16_round_trip():
    d = np.linspace(0.2, 3.7, 12, dtype=np.float32).reshape(3, 4)
    png = depth_to_png16(d)
    q = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_UNCHANGED)
    assert q.dtype == np.uint16 and q.min() == 0 and q.max() == 65535
    np.testing.assert_allclose(png16_to_depth(png), (d - 0.2) / 3.5, atol=1 / 65535)
    np.testing.assert_allclose(png16_to_depth(depth_to_png16(d, scale=1000), scale=1000), d, atol=5e-4)
    with_nan = d.copy()
    with_nan[0, 0] = np.nan
    assert png16_to_depth(depth_to_png16(with_nan))[0, 0] == 0.0
    with pytest.raises(ValueError, match="HxW"):
        depth_to_png16(np.zeros((2, 2, 3)))


@pytest.fixture(scope="module")
def clip_dir(tmp_path_factory):
    return str(build_clip(tmp_path_factory.mktemp("clip")))


def test_text_embeddings_are_unit_and_batch_independent(clip_dir):
    e = ClipTextEmbedder(clip_dir, device="cpu")
    names = ["cut", "grasp", "scoop", "stir"]
    emb = e.embed(names)
    assert emb.shape == (4, 24) and emb.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(emb, axis=1), 1.0, atol=1e-5)
    np.testing.assert_allclose(e.embed(["grasp"])[0], emb[1], atol=1e-5)  # padding does not leak in
    assert not np.allclose(emb[0], emb[1])
    raw = ClipTextEmbedder(clip_dir, device="cpu", template="{}")
    np.testing.assert_allclose(raw.embed(["somewhere to cut"])[0], emb[0], atol=1e-5)
    assert e.embed([]).shape == (0, 24)


def test_text_template_needs_a_slot(clip_dir):
    with pytest.raises(BackendError, match="template"):
        ClipTextEmbedder(clip_dir, device="cpu", template="somewhere to")
