"""GAT, the Geometry-guided Affordance Transformer of the seed (chapter 5.2.2, appendix C.2).

DINOv2 (``transformers.Dinov2Model``, frozen) with LoRA on every query/key/value projection;
a depth feature injector (DFI: a three-conv stem on the 1-channel depth, then cross-attention
from image tokens to depth tokens with a learnable per-channel scale beta initialised to zero)
at the start of four evenly spaced blocks; an MLP embedder on the patch tokens, 4x upsampling,
and a cosine-similarity classifier against learnable (or fixed CLIP text) embeddings. There is
no background embedding: a pixel is background when all its scores are below ``tau``.

The cosine similarity, clamped to [1e-4, 1 - 1e-4], is used directly as the per-affordance
probability of the focal and dice losses (as in the public release). Depth is optional at
every call: without it the injectors are skipped, so a model trained with depth runs on RGB.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn

from egomine.errors import ManifestError
from egomine.train.lora import add_lora_to_qkv

IGNORE_INDEX = 255
_PROB_CLAMP = 1e-4
_IMAGENET_MEAN = (0.485, 0.456, 0.406)
_IMAGENET_STD = (0.229, 0.224, 0.225)


@dataclass
class GATConfig:
    """Everything that defines a GAT model and its training objective.

    Exactly one of ``backbone`` (a local DINOv2 folder, loaded with ``local_files_only``) and
    ``tiny_backbone`` (``Dinov2Config`` keyword arguments, randomly initialised; for tests).
    """

    affordances: list[str]
    backbone: str | None = None
    tiny_backbone: dict | None = None
    lora_rank: int = 8
    lora_alpha: float = 4.0  # r=8, alpha=4 as in the public release; the seed gives no values
    lora_dropout: float = 0.0
    use_depth: bool = True  # build the DFI and feed depth during training
    num_injectors: int = 4
    tau: float = 0.8  # implicit-background threshold, the seed's default
    alpha: float = 1.0  # L = alpha * focal + dice; the seed's best alpha is 1
    gamma: float = 2.0
    dice_eps: float = 1.0
    image_size: int = 448  # the network input side; inputs are resized to it and back
    embed_dim: int | None = None  # embedder output size; None = backbone hidden size
    fixed_embeddings: bool = False  # True: classifier rows are given (e.g. CLIP text embeddings)
    lr: float = 1e-3
    weight_decay: float = 0.01
    flip: bool = True  # random h/v flips in training; False if the data set augments (ShardDataset)

    def __post_init__(self) -> None:
        if not self.affordances or len(set(self.affordances)) != len(self.affordances):
            raise ManifestError(
                "affordances", f"need a non-empty list of distinct names, got {self.affordances}"
            )
        if (self.backbone is None) == (self.tiny_backbone is None):
            raise ManifestError("backbone", "give exactly one of backbone (a local path) and tiny_backbone")
        if not 0.0 < self.tau <= 1.0:
            raise ManifestError("tau", f"must be in (0, 1], got {self.tau}")
        if self.lora_rank < 1:
            raise ManifestError("lora_rank", f"must be >= 1, got {self.lora_rank}")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> GATConfig:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ManifestError(sorted(unknown)[0], "unknown GAT config field")
        return cls(**data)


def _build_backbone(config: GATConfig, backbone_config: dict | None) -> nn.Module:
    from transformers import Dinov2Config, Dinov2Model

    if backbone_config is not None or config.tiny_backbone is not None:
        cfg = Dinov2Config(**(backbone_config or config.tiny_backbone))
        return Dinov2Model(cfg)
    path = Path(config.backbone)
    if not path.exists():
        raise ManifestError("backbone", f"DINOv2 weights folder {path} does not exist")
    return Dinov2Model.from_pretrained(str(path), local_files_only=True)


class DepthStem(nn.Module):
    """Three 3x3 convolutions (stride 2) and a 1x1 projection to the token width, pooled to the grid."""

    def __init__(self, width: int):
        super().__init__()
        c = max(8, width // 4)
        self.convs = nn.Sequential(
            nn.Conv2d(1, c, 3, stride=2, padding=1),
            nn.GELU(),
            nn.Conv2d(c, 2 * c, 3, stride=2, padding=1),
            nn.GELU(),
            nn.Conv2d(2 * c, 4 * c, 3, stride=2, padding=1),
            nn.GELU(),
        )
        self.proj = nn.Conv2d(4 * c, width, 1)

    def forward(self, depth: torch.Tensor, grid: tuple[int, int]) -> torch.Tensor:
        x = F.adaptive_avg_pool2d(self.proj(self.convs(depth)), grid)
        return x.flatten(2).transpose(1, 2)  # (B, N, C)


class DepthInjector(nn.Module):
    """Eq. 5.1-5.2: ``F_i + beta * softmax(q(F_i) k(F_d)^T / sqrt(d)) v(F_d)``, beta = 0 at start."""

    def __init__(self, width: int):
        super().__init__()
        self.q = nn.Linear(width, width)
        self.k = nn.Linear(width, width)
        self.v = nn.Linear(width, width)
        self.beta = nn.Parameter(torch.zeros(width))

    def forward(self, image_tokens: torch.Tensor, depth_tokens: torch.Tensor) -> torch.Tensor:
        attended = F.scaled_dot_product_attention(
            self.q(image_tokens), self.k(depth_tokens), self.v(depth_tokens)
        )
        return image_tokens + self.beta * attended


def injector_layers(num_layers: int, num_injectors: int) -> list[int]:
    """Indices of the blocks whose start gets an injector: ``num_injectors`` evenly spaced (or all)."""
    k = max(1, min(num_injectors, num_layers))
    return sorted({round(i * num_layers / k) for i in range(k)})


class GAT(nn.Module):
    """GAT: ``forward(image (B,3,H,W) RGB in [0,1], depth (B,1,H,W) | None) -> scores (B,A,H,W)``."""

    def __init__(
        self,
        config: GATConfig,
        text_embeddings: torch.Tensor | None = None,
        backbone_config: dict | None = None,
    ):
        super().__init__()
        self.config = config
        self.backbone = _build_backbone(config, backbone_config)
        for p in self.backbone.parameters():
            p.requires_grad_(False)
        add_lora_to_qkv(self.backbone.encoder.layer, config.lora_rank, config.lora_alpha, config.lora_dropout)
        width = self.backbone.config.hidden_size
        self.patch = self.backbone.config.patch_size
        if config.image_size % self.patch:
            raise ManifestError(
                "image_size", f"{config.image_size} is not a multiple of the patch size {self.patch}"
            )
        n_aff = len(config.affordances)
        if config.fixed_embeddings:
            if text_embeddings is None or text_embeddings.shape[0] != n_aff or text_embeddings.ndim != 2:
                raise ManifestError("fixed_embeddings", f"need a ({n_aff}, D) tensor of text embeddings")
            if config.embed_dim not in (None, text_embeddings.shape[1]):
                raise ManifestError("embed_dim", "differs from the text embeddings' width")
            self.register_buffer("text_embeddings", text_embeddings.detach().float().clone())
            embed_dim = text_embeddings.shape[1]
        else:
            embed_dim = config.embed_dim or width
            self.prototypes = nn.Parameter(torch.randn(n_aff, embed_dim) * 0.02)
        self.embedder = nn.Sequential(
            nn.LayerNorm(width), nn.Linear(width, 4 * width), nn.GELU(), nn.Linear(4 * width, embed_dim)
        )
        n_layers = len(self.backbone.encoder.layer)
        self.dfi_at = injector_layers(n_layers, config.num_injectors) if config.use_depth else []
        self.depth_stem = DepthStem(width) if config.use_depth else None
        self.injectors = nn.ModuleDict({str(i): DepthInjector(width) for i in self.dfi_at})
        self.register_buffer("mean", torch.tensor(_IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(_IMAGENET_STD).view(1, 3, 1, 1), persistent=False)

    def classifier(self) -> torch.Tensor:
        """The (A, D) unit-norm classifier rows."""
        rows = self.text_embeddings if self.config.fixed_embeddings else self.prototypes
        return F.normalize(rows, dim=-1)

    def forward(self, image: torch.Tensor, depth: torch.Tensor | None = None) -> torch.Tensor:
        if image.ndim != 4 or image.shape[1] != 3:
            raise ValueError(f"image must be (B,3,H,W), got {tuple(image.shape)}")
        b, _, h, w = image.shape
        side = self.config.image_size
        grid = (side // self.patch, side // self.patch)
        x = (
            F.interpolate(image, size=(side, side), mode="bilinear", align_corners=False)
            if (h, w) != (side, side)
            else image
        )
        tokens = self.backbone.embeddings((x - self.mean) / self.std)
        depth_tokens = None
        if depth is not None and self.depth_stem is not None:
            d = F.interpolate(depth, size=(side, side), mode="bilinear", align_corners=False)
            depth_tokens = self.depth_stem(d, grid)
        for i, layer in enumerate(self.backbone.encoder.layer):
            if depth_tokens is not None and str(i) in self.injectors:
                # The CLS token attends to depth as well; it is dropped before the head.
                tokens = self.injectors[str(i)](tokens, depth_tokens)
            out = layer(tokens)
            tokens = out[0] if isinstance(out, tuple) else out
        patches = self.backbone.layernorm(tokens)[:, 1:]
        feat = self.embedder(patches).transpose(1, 2).reshape(b, -1, *grid)
        feat = F.interpolate(feat, scale_factor=4, mode="bilinear", align_corners=False)
        scores = torch.einsum("bdhw,ad->bahw", F.normalize(feat, dim=1), self.classifier())
        scores = F.interpolate(scores, size=(h, w), mode="bilinear", align_corners=False)
        return scores.clamp(_PROB_CLAMP, 1.0 - _PROB_CLAMP)

    def loss(self, scores: torch.Tensor, label: torch.Tensor) -> dict[str, torch.Tensor]:
        """Eq. 5.3 ``alpha * focal + dice`` for label maps (B,H,W): 0 background, i+1 affordance i."""
        n_aff = scores.shape[1]
        valid = label != IGNORE_INDEX
        classes = torch.arange(1, n_aff + 1, device=label.device).view(1, -1, 1, 1)
        target = (label.unsqueeze(1) == classes).float()
        focal = focal_loss(scores, target, valid, self.config.gamma)
        dice = dice_loss(scores, target, valid, self.config.dice_eps)
        return {"loss": self.config.alpha * focal + dice, "focal": focal, "dice": dice}


def _valid_mask(prob: torch.Tensor, valid: torch.Tensor | None) -> torch.Tensor:
    if valid is None:
        return torch.ones_like(prob)
    return valid.unsqueeze(1).expand_as(prob).to(prob.dtype)


def focal_loss(
    prob: torch.Tensor, target: torch.Tensor, valid: torch.Tensor | None = None, gamma: float = 2.0
) -> torch.Tensor:
    """Eq. C.1, the binary focal loss on probabilities, averaged over valid pixels x affordances.

    ``-[(1-p)^g t log p + p^g (1-t) log(1-p)]``: the modulating factors use the prediction p
    (Lin et al.); eq. C.1 as printed puts the GT there, which makes it vanish for binary targets.
    ``prob`` and ``target`` are (B,A,H,W); ``valid`` (B,H,W) masks ignored pixels.
    """
    w = _valid_mask(prob, valid)
    p = prob.clamp(_PROB_CLAMP, 1.0 - _PROB_CLAMP)
    per = (1 - p) ** gamma * target * torch.log(p) + p**gamma * (1 - target) * torch.log(1 - p)
    return -(per * w).sum() / w.sum().clamp_min(1.0)


def dice_loss(
    prob: torch.Tensor, target: torch.Tensor, valid: torch.Tensor | None = None, eps: float = 1.0
) -> torch.Tensor:
    """Eq. C.2, ``1 - (2 sum(p t) + eps) / (sum(p) + sum(t) + eps)`` over all valid outputs, eps = 1."""
    w = _valid_mask(prob, valid)
    inter = (prob * target * w).sum()
    return 1 - (2 * inter + eps) / ((prob * w).sum() + (target * w).sum() + eps)
