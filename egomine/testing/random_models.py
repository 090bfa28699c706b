"""Randomly initialised model folders for the transformers backends (tests, and the backend benchmark).

The ``build_*`` functions write a model folder (``save_pretrained``) of the real transformers class
with random weights: tiny by default (tests, CPU), or, where ``real_size`` is given, the released
architecture (SAM ViT-B, DINOv2 ViT-B/14) to time a GPU. Nothing is downloaded.
"""

from __future__ import annotations

import string
from pathlib import Path
from typing import Any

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
