"""A small LoRA adapter for ``nn.Linear`` (Hu et al.; W0 + B A with B zero at start)."""

from __future__ import annotations

import math

import torch
from torch import nn

# Attribute names of the query/key/value projections in transformers' Dinov2 attention
# (``q_proj``... in transformers 5, ``query``... inside ``attention.attention`` before).
_QKV_NAMES = (("q_proj", "k_proj", "v_proj"), ("query", "key", "value"))


class LoRALinear(nn.Module):
    """``base(x) + (alpha / rank) * B(A(dropout(x)))``; ``base`` is frozen, A and B are trained.

    B starts at zero so the wrapped layer computes exactly what ``base`` did.
    """

    def __init__(self, base: nn.Linear, rank: int, alpha: float, dropout: float = 0.0):
        super().__init__()
        if rank < 1:
            raise ValueError(f"LoRA rank must be >= 1, got {rank}")
        self.base = base
        for p in self.base.parameters():
            p.requires_grad_(False)
        self.lora_a = nn.Parameter(torch.empty(rank, base.in_features))
        self.lora_b = nn.Parameter(torch.zeros(base.out_features, rank))
        nn.init.kaiming_uniform_(self.lora_a, a=math.sqrt(5))
        self.scaling = alpha / rank
        self.dropout = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        delta = self.dropout(x) @ self.lora_a.t() @ self.lora_b.t()
        return self.base(x) + self.scaling * delta


def add_lora_to_qkv(layers: nn.ModuleList, rank: int, alpha: float, dropout: float = 0.0) -> int:
    """Wrap the query, key and value projections of every attention module in ``layers``.

    Returns the number of wrapped projections; raises if a layer has none (unknown layout).
    """
    count = 0
    for i, layer in enumerate(layers):
        found = 0
        for module in list(layer.modules()):
            for names in _QKV_NAMES:
                if all(isinstance(getattr(module, n, None), nn.Linear) for n in names):
                    for n in names:
                        setattr(module, n, LoRALinear(getattr(module, n), rank, alpha, dropout))
                    found += len(names)
        if found == 0:
            raise ValueError(f"backbone layer {i} has no query/key/value projections to adapt")
        count += found
    return count
