"""SAM / SAM-HQ backends on tiny random models: coordinates, prompts, upsampling, batching."""

from __future__ import annotations

import copy
import os
from types import SimpleNamespace

import numpy as np
import pytest

os.environ["HF_HUB_OFFLINE"] = "1"
torch = pytest.importorskip("torch")
pytest.importorskip("transformers")

from egomine.backends import BackendSpec, create  # noqa: E402
from egomine.backends.segment.hf import SamSegmenter, resized_shape  # noqa: E402
from egomine.testing.random_models import build_sam  # noqa: E402

H, W = 90, 160  # a non-square frame: the longest side (W) maps to the model's 128


@pytest.fixture(scope="module")
def sam_dir(tmp_path_factory):
    return str(build_sam(tmp_path_factory.mktemp("sam")))


@pytest.fixture(scope="module")
def frame():
    return np.random.default_rng(1).integers(0, 255, (H, W, 3), dtype=np.uint8)


@pytest.fixture(scope="module")
def sam(sam_dir, frame):
    s = SamSegmenter(sam_dir, device="cpu")
    s.set_image(frame)
    return s


@pytest.fixture
def seen(sam):
    """The keyword arguments the prompt encoder receives on the next predictions."""
    got: dict = {}

    def hook(_module, _args, kwargs):
        got.update({k: v.clone() if torch.is_tensor(v) else v for k, v in kwargs.items()})

    handle = sam.model.prompt_encoder.register_forward_pre_hook(hook, with_kwargs=True)
    yield got
    handle.remove()


def test_resized_shape_follows_resize_longest_side():
    assert resized_shape(90, 160, 128) == (72, 128)
    assert resized_shape(1080, 1920, 1024) == (576, 1024)
    assert resized_shape(101, 50, 1024) == (1024, int(50 * 1024 / 101 + 0.5))


def test_point_prompt_reaches_the_model_at_model_resolution(sam, seen):
    pts = np.array([[40.0, 30.0], [100.0, 50.0]])
    r = sam.predict(pts, np.array([1, 0]))
    got = seen["input_points"][0, 0].numpy()
    np.testing.assert_allclose(got, pts * [128 / 160, 72 / 90], atol=1e-5)
    assert seen["input_labels"][0, 0].tolist() == [1, 0]  # the negative point stays negative
    assert seen["input_boxes"] is None
    assert r.mask.shape == (H, W) and r.mask.dtype == bool
    assert r.low_res_logits.shape == (32, 32)  # 128 / 4
    assert 0.0 <= r.score <= 1.0


def test_box_prompt_is_scaled_like_points(sam, seen):
    sam.predict(box=(10.0, 20.0, 80.0, 60.0))
    np.testing.assert_allclose(seen["input_boxes"][0, 0].numpy(), [8.0, 16.0, 64.0, 48.0], atol=1e-5)
    assert seen["input_points"] is None


def test_matches_the_reference_sam_processor(sam, frame):
    from PIL import Image
    from transformers import SamImageProcessorPil, SamProcessor

    proc = SamProcessor(
        image_processor=SamImageProcessorPil(
            size={"longest_edge": 128}, pad_size={"height": 128, "width": 128}
        )
    )
    ref = proc(
        images=Image.fromarray(frame[..., ::-1].copy()),
        input_points=[[[[40.0, 30.0], [101.0, 57.0]]]],
        input_boxes=[[[10.0, 20.0, 80.0, 60.0]]],
        return_tensors="pt",
    )
    np.testing.assert_allclose(sam.preprocess(frame), ref["pixel_values"][0].numpy(), atol=1e-5)
    assert tuple(ref["reshaped_input_sizes"][0].tolist()) == sam.input_size
    np.testing.assert_allclose(
        sam.to_model_coords(np.array([[40.0, 30.0], [101.0, 57.0]])), ref["input_points"][0, 0].numpy()
    )


def _fake_decoder(s: SamSegmenter, low: np.ndarray, iou: list[float]) -> SamSegmenter:
    """A copy of ``s`` (same embedding) whose model returns given low-res logits (m, s, s) and IoUs."""

    def fake(**kw):
        k = kw["input_points"].shape[1] if kw.get("input_points") is not None else kw["input_boxes"].shape[1]
        masks = torch.as_tensor(low, dtype=torch.float32)[None, None].repeat(1, k, 1, 1, 1)
        return SimpleNamespace(pred_masks=masks, iou_scores=torch.tensor(iou)[None, None].repeat(1, k, 1))

    s = copy.copy(s)
    s.model = fake
    return s


def test_best_mask_by_iou_is_upsampled_onto_the_frame(sam):
    lowres = 32
    valid_w, valid_h = 128 / 4, 72 / 4  # the unpadded part of the low-res grid
    low = -np.ones((3, lowres, lowres), np.float32)
    low[1, :, : int(valid_w / 2)] = 1.0  # mask 1: left half of the frame
    low[0, : int(valid_h / 2), :] = 1.0  # mask 0: top half
    low[2] = 1.0
    r = _fake_decoder(sam, low, [0.2, 0.9, 0.5]).predict(np.array([[5.0, 5.0]]))
    assert r.extra["mask_index"] == 1 and r.score == pytest.approx(0.9)
    cols = np.flatnonzero(r.mask.all(axis=0))
    # Left half of the 160-px frame; a missing crop of the padding would squeeze or stretch it.
    assert r.mask.any(axis=1).all() and abs(cols.max() + 1 - W / 2) <= 2
    assert not r.mask[:, W // 2 + 3 :].any()
    np.testing.assert_array_equal(r.low_res_logits, low[1])

    rows = np.flatnonzero(
        _fake_decoder(sam, low, [0.9, 0.1, 0.1]).predict(np.array([[5.0, 5.0]])).mask.all(axis=1)
    )
    assert abs(rows.max() + 1 - H / 2) <= 2  # top half of the 90-px frame (padding is below it)


def test_negative_point_changes_the_prediction(sam):
    pos = sam.predict(np.array([[40.0, 30.0], [100.0, 50.0]]), np.array([1, 1]))
    neg = sam.predict(np.array([[40.0, 30.0], [100.0, 50.0]]), np.array([1, 0]))
    assert not np.allclose(pos.low_res_logits, neg.low_res_logits)


def test_bad_prompts_are_refused(sam, sam_dir):
    with pytest.raises(ValueError, match="labels must be 1"):
        sam.predict(np.array([[1.0, 2.0]]), np.array([2]))
    with pytest.raises(ValueError, match="2 points but 1 labels"):
        sam.predict(np.array([[1.0, 2.0], [3.0, 4.0]]), np.array([1]))
    with pytest.raises(ValueError, match="at least one point or a box"):
        sam.predict()
    with pytest.raises(RuntimeError, match="set_image"):
        SamSegmenter(sam_dir, device="cpu").predict(np.array([[1.0, 2.0]]))
    with pytest.raises(ValueError, match="uint8 BGR"):
        sam.set_image(np.zeros((4, 4), np.uint8))


def test_batch_equals_one_by_one(sam):
    prompts = [
        {"points": [[40.0, 30.0]]},
        {"points": [[40.0, 30.0], [120.0, 70.0]], "labels": [1, 0]},
        {"box": (10.0, 10.0, 90.0, 70.0)},
        {"points": [[50.0, 40.0]], "labels": [1], "box": (20.0, 15.0, 100.0, 80.0)},
        {"points": [[130.0, 20.0]]},
        {"points": [[60.0, 60.0], [10.0, 10.0]], "labels": [0, 1]},
    ]
    batch = sam.predict_batch(prompts)
    for p, b in zip(prompts, batch, strict=True):
        one = sam.predict(p.get("points"), p.get("labels"), p.get("box"))
        np.testing.assert_allclose(b.low_res_logits, one.low_res_logits, atol=1e-5)
        assert b.score == pytest.approx(one.score, abs=1e-6)
        assert b.extra["mask_index"] == one.extra["mask_index"]
        assert b.mask.shape == (H, W)


def test_sam_hq_through_the_registry(tmp_path, frame):
    path = str(build_sam(tmp_path / "hq", hq=True))
    s = create("segment", BackendSpec("sam_hq", weights=path, config={"device": "cpu"}))
    s.set_image(frame)
    r = s.predict(np.array([[40.0, 30.0], [100.0, 50.0]]), np.array([1, 0]))
    assert r.mask.shape == (H, W) and 0.0 <= r.score <= 1.0
    single = s.predict(np.array([[40.0, 30.0]]), multimask=False)
    assert len(single.extra["iou_predictions"]) == 1
