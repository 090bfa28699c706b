"""Randomly initialised model folders for the transformers backends, and a latency benchmark on them.

The ``build_*`` functions write a model folder (``save_pretrained``) of the real transformers class
with random weights: tiny by default (tests, CPU), or, where ``real_size`` is given, the released
architecture (SAM ViT-B, DINOv2 ViT-B/14) to time a GPU. Nothing is downloaded.
"""

from __future__ import annotations

import string
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

_TXT = dict(
    hidden_size=32,
    intermediate_size=64,
    num_hidden_layers=2,
    num_attention_heads=2,
    max_position_embeddings=16,
)


def build_tokenizer(path: Path) -> dict[str, int]:
    """A tiny character-level CLIP tokenizer (a-z, no merges) saved in ``path``; returns its vocab."""
    from transformers import CLIPTokenizer

    vocab = {"!": 0}  # id 0 is the pad id OWL-ViT checks for empty queries, so no real token may use it
    for suffix in ("", "</w>"):
        for c in string.ascii_lowercase:
            vocab[c + suffix] = len(vocab)
    for special in ("<|startoftext|>", "<|endoftext|>"):
        vocab[special] = len(vocab)
    CLIPTokenizer(vocab=vocab, merges=[]).save_pretrained(str(path))
    return vocab


def _text_config(vocab: dict[str, int]) -> dict[str, Any]:
    return dict(
        _TXT,
        vocab_size=len(vocab),
        bos_token_id=vocab["<|startoftext|>"],
        eos_token_id=vocab["<|endoftext|>"],
        pad_token_id=vocab["<|endoftext|>"],
    )


def build_sam(path: Path, *, hq: bool = False, real_size: bool = False, seed: int = 0) -> Path:
    """SamModel (or SamHQModel): 128-pixel input, 8x8 embedding; ``real_size``: ViT-B at 1024."""
    import torch
    import transformers as tf

    torch.manual_seed(seed)
    if real_size:
        vc, pc, mc = {}, {}, {}  # the config defaults are SAM ViT-B
    else:
        vc = dict(
            hidden_size=32,
            num_hidden_layers=2,
            num_attention_heads=2,
            mlp_dim=64,
            image_size=128,
            patch_size=16,
            output_channels=32,
            window_size=4,
            global_attn_indexes=[1],
            num_pos_feats=16,
        )
        pc = dict(hidden_size=32, image_size=128, patch_size=16, mask_input_channels=4)
        mc = dict(
            hidden_size=32, num_hidden_layers=2, num_attention_heads=2, mlp_dim=64, iou_head_hidden_dim=32
        )
    if hq:
        mc = dict(mc, vit_dim=vc.get("hidden_size", 768))
        model = tf.SamHQModel(
            tf.SamHQConfig(vision_config=vc, prompt_encoder_config=pc, mask_decoder_config=mc)
        )
    else:
        model = tf.SamModel(tf.SamConfig(vision_config=vc, prompt_encoder_config=pc, mask_decoder_config=mc))
    model.save_pretrained(str(path))
    return path


def build_dinov2(path: Path, *, real_size: bool = False, seed: int = 0) -> Path:
    """Dinov2Model with patch 14: 2 layers of width 32; ``real_size``: ViT-B/14."""
    import torch
    from transformers import Dinov2Config, Dinov2Model

    torch.manual_seed(seed)
    cfg = (
        Dinov2Config()
        if real_size
        else Dinov2Config(
            hidden_size=32,
            num_hidden_layers=2,
            num_attention_heads=2,
            intermediate_size=64,
            image_size=56,
            patch_size=14,
        )
    )
    Dinov2Model(cfg).save_pretrained(str(path))
    return path


def build_owlv2(path: Path, *, seed: int = 0) -> Path:
    """Owlv2ForObjectDetection with a 64-pixel input (4x4 patches) and the tiny tokenizer."""
    import torch
    from transformers import Owlv2Config, Owlv2ForObjectDetection

    torch.manual_seed(seed)
    vocab = build_tokenizer(path)
    vision = dict(
        hidden_size=32,
        intermediate_size=64,
        num_hidden_layers=2,
        num_attention_heads=2,
        image_size=64,
        patch_size=16,
    )
    cfg = Owlv2Config(text_config=_text_config(vocab), vision_config=vision, projection_dim=32)
    Owlv2ForObjectDetection(cfg).save_pretrained(str(path))
    return path


def build_depth_anything(path: Path, *, seed: int = 0) -> Path:
    """DepthAnythingForDepthEstimation on a 4-layer DINOv2 backbone of width 32."""
    import torch
    from transformers import DepthAnythingConfig, DepthAnythingForDepthEstimation, Dinov2Config

    torch.manual_seed(seed)
    backbone = Dinov2Config(
        hidden_size=32,
        num_hidden_layers=4,
        num_attention_heads=2,
        intermediate_size=64,
        image_size=56,
        patch_size=14,
        out_indices=[1, 2, 3, 4],
        reshape_hidden_states=False,
    )
    cfg = DepthAnythingConfig(
        backbone_config=backbone,
        reassemble_hidden_size=32,
        neck_hidden_sizes=[8, 16, 32, 32],
        fusion_hidden_size=16,
        head_hidden_size=8,
        patch_size=14,
    )
    model = DepthAnythingForDepthEstimation(cfg)
    with torch.no_grad():  # default init leaves the ReLU head almost silent; spread it so outputs vary
        for p in model.head.parameters():
            p.normal_(0.0, 0.5)
    model.save_pretrained(str(path))
    return path


def build_clip(path: Path, *, seed: int = 0) -> Path:
    """CLIPModel with a 2-layer text tower (projection 24) and the tiny tokenizer."""
    import torch
    from transformers import CLIPConfig, CLIPModel

    torch.manual_seed(seed)
    vocab = build_tokenizer(path)
    vision = dict(
        hidden_size=32,
        intermediate_size=64,
        num_hidden_layers=1,
        num_attention_heads=2,
        image_size=32,
        patch_size=16,
    )
    CLIPModel(
        CLIPConfig(text_config=_text_config(vocab), vision_config=vision, projection_dim=24)
    ).save_pretrained(str(path))
    return path


def _time(fn: Callable[[], Any], repeat: int, sync: Callable[[], None]) -> float:
    """Median seconds per call of ``fn`` after one warm-up call."""
    fn()
    sync()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        sync()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def run_backend_bench(device: str = "cpu", real_size: bool = False) -> list[dict]:
    """Per-call latency and throughput of each backend on random weights (tiny, or SAM/DINOv2 real size).

    Rows: ``{backend, op, size, device, latency_ms, per_s, unit}``; ``unit`` says what ``per_s`` counts.
    """
    import torch

    def sync() -> None:
        if device.startswith("cuda"):
            torch.cuda.synchronize()

    # Random weights drive activations into float32 denormals (SAM ViT-B hidden states ~1e-9), which
    # run ~10x slower on CPUs; trained weights do not, so flush them to time what a real model costs.
    flush = torch.set_flush_denormal(True)
    try:
        return _bench(device, real_size, sync)
    finally:
        if flush:
            torch.set_flush_denormal(False)


def _bench(device: str, real_size: bool, sync: Callable[[], None]) -> list[dict]:
    from egomine.backends.correspond.hf import Dinov2Corresponder
    from egomine.backends.depth.hf import DepthAnythingEstimator
    from egomine.backends.detect.hf import Owlv2Detector
    from egomine.backends.segment.hf import SamSegmenter
    from egomine.backends.text.hf import ClipTextEmbedder

    rng = np.random.default_rng(0)
    h, w = (1080, 1920) if real_size else (256, 456)
    frame = rng.integers(0, 255, (h, w, 3), dtype=np.uint8)
    box = (w * 0.3, h * 0.3, w * 0.6, h * 0.7)
    repeat = 5 if real_size else 3
    rows: list[dict] = []

    def add(backend: str, op: str, seconds: float, items: int, unit: str) -> None:
        size = "real" if real_size and backend in ("sam", "dinov2") else "tiny"  # only these have a real size
        rows.append(
            {
                "backend": backend,
                "op": op,
                "size": size,
                "device": device,
                "latency_ms": seconds * 1e3,
                "per_s": items / seconds,
                "unit": unit,
            }
        )

    with tempfile.TemporaryDirectory(prefix="egomine-bench-") as tmp:
        root = Path(tmp)
        sam = SamSegmenter(str(build_sam(root / "sam", real_size=real_size)), device=device)
        add("sam", "set_image", _time(lambda: sam.set_image(frame), repeat, sync), 1, "frames")
        pts = rng.uniform([box[0], box[1]], [box[2], box[3]], (16, 2))
        add(
            "sam",
            "predict",
            _time(lambda: sam.predict(pts[:2], np.array([1, 0])), repeat, sync),
            1,
            "prompts",
        )
        prompts = [{"points": pts[i : i + 2], "labels": np.array([1, 0])} for i in range(0, 16, 2)]
        add("sam", "predict_batch8", _time(lambda: sam.predict_batch(prompts), repeat, sync), 8, "prompts")

        dino = Dinov2Corresponder(str(build_dinov2(root / "dino", real_size=real_size)), device=device)
        add("dinov2", "features", _time(lambda: dino.features(frame, box), repeat, sync), 1, "crops")
        centre = ((box[0] + box[2]) / 2, (box[1] + box[3]) / 2)
        add(
            "dinov2",
            "match_point",
            _time(lambda: dino.match_point(frame, box, centre, frame, box), repeat, sync),
            1,
            "points",
        )

        owl = Owlv2Detector(str(build_owlv2(root / "owl")), device=device)
        add(
            "owlv2",
            "detect",
            _time(lambda: owl.detect(frame, ["knife", "spoon"], 0.1), repeat, sync),
            1,
            "frames",
        )
        depth = DepthAnythingEstimator(
            str(build_depth_anything(root / "depth")), device=device, input_size=112
        )
        add("depth_anything", "predict", _time(lambda: depth.predict(frame), repeat, sync), 1, "frames")
        clip = ClipTextEmbedder(str(build_clip(root / "clip")), device=device)
        names = ["cut", "grasp", "scoop", "stir", "pour", "screw", "stick", "hold"]
        add("clip", "embed8", _time(lambda: clip.embed(names), repeat, sync), 8, "texts")
    return rows
