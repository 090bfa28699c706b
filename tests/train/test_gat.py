"""The reference GAT trainer on a tiny random DINOv2 and a synthetic two-part tool."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from torch import nn

from egomine.errors import InputError, ManifestError
from egomine.train import (
    GAT,
    GATConfig,
    GatEvalSplit,
    dice_loss,
    evaluate_gat,
    focal_loss,
    load_gat,
    train_gat,
)
from egomine.train.data import collate
from egomine.train.lora import LoRALinear

TINY = dict(
    hidden_size=32,
    num_hidden_layers=2,
    num_attention_heads=2,
    intermediate_size=64,
    patch_size=14,
    image_size=56,
)
SIZE = 56
GRASP_RGB, CUT_RGB = (0.9, 0.2, 0.1), (0.1, 0.3, 0.9)


def tiny_config(**kw) -> GATConfig:
    return GATConfig(**{"affordances": ["grasp", "cut"], "tiny_backbone": TINY, "image_size": SIZE, **kw})


def synthetic_tool(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A bar on a grey table: left half (red) "grasp" = 1, right half (blue) "cut" = 2; depth = bar."""
    image = np.full((3, SIZE, SIZE), rng.uniform(0.2, 0.4), np.float32)
    label = np.zeros((SIZE, SIZE), np.int64)
    y0, x0, w = int(rng.integers(8, 30)), int(rng.integers(4, 12)), int(rng.integers(30, 40))
    for value, rgb, (a, b) in ((1, GRASP_RGB, (x0, x0 + w // 2)), (2, CUT_RGB, (x0 + w // 2, x0 + w))):
        image[:, y0 : y0 + 14, a:b] = np.array(rgb, np.float32)[:, None, None]
        label[y0 : y0 + 14, a:b] = value
    depth = (label > 0).astype(np.float32)[None]
    return image, label, depth


class ToolSet(torch.utils.data.Dataset):
    def __init__(self, n: int, seed: int = 0):
        rng = np.random.default_rng(seed)
        self.items = []
        for _ in range(n):
            image, label, depth = synthetic_tool(rng)
            self.items.append(
                {
                    "image": torch.from_numpy(image),
                    "label": torch.from_numpy(label),
                    "depth": torch.from_numpy(depth),
                }
            )

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, i: int) -> dict:
        return self.items[i]


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    # Tiny models gain nothing from intra-op threads, and they thrash when other tests share the CPUs.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def trained(tmp_path_factory, one_thread):
    out = tmp_path_factory.mktemp("gat")
    return train_gat(ToolSet(16), tiny_config(), out, steps=30, batch_size=8, seed=0)


def test_training_reduces_the_loss_and_logs_it(trained):
    first, last = np.mean(trained.losses[:5]), np.mean(trained.losses[-5:])
    assert len(trained.losses) == 30
    assert last < 0.7 * first, (first, last)
    lines = [json.loads(x) for x in trained.log.read_text().splitlines()]
    assert [x["step"] for x in lines] == list(range(1, 31))
    assert {"loss", "focal", "dice"} <= set(lines[0])


def test_trained_model_segments_the_two_parts_better_than_at_init(trained):
    data = ToolSet(4, seed=7)
    torch.manual_seed(0)
    before = evaluate_gat(GAT(tiny_config()), data, tau=0.5)
    after = evaluate_gat(load_gat(trained.checkpoint), data, tau=0.5)
    ego_before, ego_after = before["egomine"]["miou_fg"], after["egomine"]["miou_fg"]
    assert ego_after > ego_before + 0.2, (ego_before, ego_after)
    assert after["miou"] > before["miou"], (before["miou"], after["miou"])  # GAT's published mIoU


def test_only_lora_dfi_and_head_train_and_the_backbone_stays_frozen(trained):
    torch.manual_seed(0)  # train_gat seeds the same way before building its model
    init = GAT(tiny_config())
    heads = ("prototypes", "embedder.", "depth_stem.", "injectors.")
    trainable = [n for n, p in init.named_parameters() if p.requires_grad]
    assert trainable and all(".lora_" in n or n.startswith(heads) for n in trainable)
    assert sum(".lora_" in n for n in trainable) == 2 * 3 * TINY["num_hidden_layers"]  # A, B for q, k, v
    final = load_gat(trained.checkpoint).state_dict()
    for name, value in init.state_dict().items():
        if name.startswith("backbone.") and ".lora_" not in name:
            assert torch.equal(value, final[name]), name
    assert not torch.equal(
        init.state_dict()["backbone.encoder.layer.0.attention.q_proj.lora_b"],
        final["backbone.encoder.layer.0.attention.q_proj.lora_b"],
    )


def test_lora_starts_as_the_wrapped_layer():
    torch.manual_seed(0)
    base = nn.Linear(6, 4)
    lora = LoRALinear(base, rank=2, alpha=4.0)
    x = torch.randn(3, 6)
    assert torch.equal(lora(x), base(x))
    with torch.no_grad():
        lora.lora_b.fill_(0.1)
    assert not torch.allclose(lora(x), base(x))


def test_depth_injector_starts_at_zero_and_is_optional():
    torch.manual_seed(0)
    model = GAT(tiny_config()).eval()
    assert len(model.injectors) == TINY["num_hidden_layers"]  # fewer than 4 blocks: one per block
    assert all(torch.count_nonzero(inj.beta) == 0 for inj in model.injectors.values())
    image, depth = torch.rand(2, 3, SIZE, SIZE), torch.rand(2, 1, SIZE, SIZE)
    with torch.no_grad():
        assert torch.equal(model(image), model(image, depth))


def test_trained_injector_uses_depth(trained):
    model = load_gat(trained.checkpoint)
    image, depth = torch.rand(1, 3, SIZE, SIZE), torch.rand(1, 1, SIZE, SIZE)
    with torch.no_grad():
        assert not torch.allclose(model(image), model(image, depth))


def test_checkpoint_round_trip_gives_identical_outputs(trained, tmp_path):
    a, b = load_gat(trained.checkpoint), load_gat(trained.checkpoint / "model.safetensors")
    image, depth = torch.rand(2, 3, 70, 84), torch.rand(2, 1, 70, 84)  # any input size works
    with torch.no_grad():
        out = a(image)
        assert out.shape == (2, 2, 70, 84)
        assert torch.equal(out, b(image)) and torch.equal(a(image, depth), b(image, depth))
    with pytest.raises(InputError, match="gat_config.json"):
        load_gat(tmp_path)


def test_fixed_text_embeddings_are_kept_and_not_trained(tmp_path):
    text = torch.randn(2, 16)
    cfg = tiny_config(fixed_embeddings=True, use_depth=False)
    result = train_gat(
        ToolSet(4),
        cfg,
        tmp_path,
        steps=2,
        batch_size=4,
        text_embeddings=text,
        val_dataset=ToolSet(2),
        val_every=1,
    )
    assert [v["step"] for v in result.validation] == [1, 2] and result.validation[0]["tau"] == cfg.tau
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "gat_config.json",
        "model.safetensors",
        "train_log.jsonl",
    ]
    model = load_gat(result.checkpoint)
    assert torch.equal(model.text_embeddings, text)
    assert not any(p is model.text_embeddings for p in model.parameters())
    with pytest.raises(ManifestError, match="fixed_embeddings"):
        GAT(cfg)


def test_losses_by_hand():
    half = torch.full((1, 1, 1, 2), 0.5)
    # focal, p = .5, gamma 2: each of the two outputs costs .25 * ln 2 whether t is 1 or 0.
    assert focal_loss(half, torch.tensor([[[[1.0, 0.0]]]])).item() == pytest.approx(
        0.25 * np.log(2), rel=1e-5
    )
    # dice: p = [.5, .5], t = [1, 0]: 1 - (2 * .5 + 1) / (1 + 1 + 1) = 1/3; perfect p = t gives 0.
    t = torch.tensor([[[[1.0, 0.0]]]])
    assert dice_loss(half, t).item() == pytest.approx(1 / 3)
    assert dice_loss(t, t).item() == pytest.approx(0.0)
    # Ignored pixels do not count: only the first output (p .5, t 1) remains -> 1 - 2/2.5.
    assert dice_loss(half, t, torch.tensor([[[True, False]]])).item() == pytest.approx(1 - 2 / 2.5)


def write_eval_split(root: Path, n: int = 3) -> Path:
    """The exporter's GAT layout: labels over [background, grasp, cut, scoop, pound, ...]."""
    rng = np.random.default_rng(3)
    (root / "eval" / "JPEGImages").mkdir(parents=True)
    (root / "eval" / "SegmentationClassNpy").mkdir()
    (root / "eval" / "depth" / "depth_gray").mkdir(parents=True)
    for i in range(n):
        image, label, depth = synthetic_tool(rng)
        label[:4, :4] = 4  # a "pound" corner that the two-affordance model does not know
        bgr = (image.transpose(1, 2, 0)[:, :, ::-1] * 255).round().astype(np.uint8)
        cv2.imwrite(str(root / "eval" / "JPEGImages" / f"s{i}.jpg"), bgr)
        np.save(root / "eval" / "SegmentationClassNpy" / f"s{i}.npy", label.astype(np.uint8))
        cv2.imwrite(
            str(root / "eval" / "depth" / "depth_gray" / f"s{i}_graydepth.png"),
            (depth[0] * 255).astype(np.uint8),
        )
    return root


def test_gat_eval_split_maps_classes_and_evaluates(trained, tmp_path):
    root = write_eval_split(tmp_path)
    split = GatEvalSplit(root, affordances=["grasp", "cut"])
    item = split[0]
    raw = np.load(root / "eval" / "SegmentationClassNpy" / "s0.npy")
    assert item["image"].shape == (3, SIZE, SIZE) and item["depth"].shape == (1, SIZE, SIZE)
    assert torch.equal(item["label"], torch.from_numpy(np.where(raw == 4, 255, raw).astype(np.int64)))
    swapped = GatEvalSplit(root / "eval", affordances=["cut", "grasp"])[0]["label"].numpy()
    assert ((swapped == 1) == (raw == 2)).all() and ((swapped == 2) == (raw == 1)).all()

    result = evaluate_gat(load_gat(trained.checkpoint), split, tau=0.8)
    assert result["images"] == 3 and result["tau"] == 0.8
    assert result["pixels"] == 3 * SIZE * SIZE - 3 * 16  # the pound corners are ignored
    assert set(result["iou"]) == {"background", "grasp", "cut"}
    assert 0.0 <= result["miou"] <= 1.0 and 0.0 <= result["accuracy"] <= 1.0
    with pytest.raises(ValueError, match="differ"):
        evaluate_gat(load_gat(trained.checkpoint), GatEvalSplit(root))  # 8 affordances vs the model's 2


def test_gat_eval_split_reports_the_bad_file(tmp_path):
    root = write_eval_split(tmp_path, n=1)
    bad = root / "eval" / "SegmentationClassNpy" / "s0.npy"
    np.save(bad, np.zeros((5, 5), np.uint8))
    with pytest.raises(InputError, match="s0.npy"):
        GatEvalSplit(root)[0]
    np.save(bad, np.full((SIZE, SIZE), 9, np.uint8))
    with pytest.raises(InputError, match="outside"):
        GatEvalSplit(root)[0]
    with pytest.raises(InputError, match="JPEGImages"):
        GatEvalSplit(tmp_path / "nowhere")


def test_config_errors_name_the_field():
    with pytest.raises(ManifestError, match="backbone"):
        GATConfig(affordances=["grasp"])
    with pytest.raises(ManifestError, match="backbone"):
        GAT(GATConfig(affordances=["grasp"], backbone="/no/such/dinov2"))
    with pytest.raises(ManifestError, match="image_size"):
        GAT(tiny_config(image_size=50))


def test_collate_remaps_shard_labels_onto_the_model_affordances():
    # A shard sample labels over its own list: 1 = cut, 2 = scoop; the model knows [grasp, cut].
    item = {
        "image": torch.zeros(3, 1, 4),
        "label": torch.tensor([[0, 1, 2, 255]]),
        "meta": {"affordances": ["cut", "scoop"]},
    }
    plain = {"image": torch.zeros(3, 1, 4), "label": torch.tensor([[0, 1, 2, 0]])}
    batch = collate([item, plain], affordances=["grasp", "cut"])
    assert batch["label"].tolist() == [[[0, 2, 255, 255]], [[0, 1, 2, 0]]]
    assert "depth" not in batch and "meta" not in batch
    with pytest.raises(ValueError, match="outside"):
        collate([{"image": torch.zeros(3, 1, 1), "label": torch.tensor([[3]])}], affordances=["grasp", "cut"])
    with pytest.raises(ValueError, match="one size"):
        collate([plain, {"image": torch.zeros(3, 2, 4), "label": torch.zeros(2, 4, dtype=torch.long)}])


def test_trains_and_evaluates_on_a_shard_dataset(tmp_path):
    # Shard samples label over their own affordance lists; the trainer maps them onto the model's.
    from egomine.shards.dataset import ShardDataset
    from egomine.shards.index import write_indexed_shards
    from egomine.shards.sample import encode_sample, make_label_map

    rng = np.random.default_rng(5)
    samples = []
    for k, functional in enumerate(["cut", "scoop", "cut", "scoop"]):
        image, label, depth = synthetic_tool(rng)
        bgr = (image.transpose(1, 2, 0)[:, :, ::-1] * 255).astype(np.uint8)
        labels = make_label_map(label.shape, [label == 1, label == 2])
        meta = {"noun": "knife", "affordances": ["grasp", functional], "quality": 0.9}
        samples.append(encode_sample(f"s{k}", meta, bgr, labels, (depth[0] * 65535).astype(np.uint16), None))
    index = write_indexed_shards(samples, tmp_path / "shards")
    data = ShardDataset(index)
    cfg = tiny_config(affordances=["grasp", "scoop", "cut"], flip=False)
    result = train_gat(data, cfg, tmp_path / "gat", steps=2, batch_size=4)
    metrics = evaluate_gat(load_gat(result.checkpoint), data)
    assert len(result.losses) == 2 and metrics["pixels"] == 4 * SIZE * SIZE


def test_gat_eval_split_resizes_as_gat_test_does(tmp_path):
    root = write_eval_split(tmp_path, n=1)
    raw = np.load(root / "eval" / "SegmentationClassNpy" / "s0.npy")
    item = GatEvalSplit(root, size=20)[0]
    assert item["image"].shape == (3, 20, 20) and item["depth"].shape == (1, 20, 20)
    # nearest as torch's F.interpolate: output pixel i takes input pixel floor(i * in / out)
    rows = (np.arange(20) * raw.shape[0] / 20).astype(int)
    cols = (np.arange(20) * raw.shape[1] / 20).astype(int)
    assert torch.equal(item["label"], torch.from_numpy(raw[rows][:, cols].astype(np.int64)))
