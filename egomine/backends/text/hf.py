"""CLIP text embeddings of affordance names (``transformers`` CLIPModel + its tokenizer).

Each name is put into ``template`` (default ``"somewhere to {}"``, the affordance prompt of the
seed's chapter 4) before encoding; the projected text features are L2-normalised.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from egomine.backends.hf_common import first_tensor, load_model, load_tokenizer, placement
from egomine.backends.registry import BackendError, register


class ClipTextEmbedder:
    """``embed(names) -> (N, D)`` float32, unit rows."""

    def __init__(
        self,
        weights: str | None,
        *,
        device: str = "auto",
        dtype: str = "auto",
        template: str = "somewhere to {}",
    ):
        if "{}" not in template:
            raise BackendError(f"backends.text.config.template: {template!r} has no '{{}}' for the name")
        self.where = placement(device, dtype, "text")
        self.model = load_model("CLIPModel", weights, "text", self.where)
        self.tokenizer = load_tokenizer(weights, "text")
        self.template = template
        self.max_len = int(self.model.config.text_config.max_position_embeddings)

    def embed(self, texts: list[str]) -> np.ndarray:
        """L2-normalised embeddings of ``template.format(t)`` for each text, in order."""
        import torch

        if isinstance(texts, str) or not all(isinstance(t, str) for t in texts):
            raise ValueError(f"text.embed: expected a list of strings, got {texts!r}")
        if not texts:
            return np.zeros((0, int(self.model.config.projection_dim)), np.float32)
        tok = self.tokenizer(
            [self.template.format(t) for t in texts],
            padding=True,
            truncation=True,
            max_length=self.max_len,
            return_tensors="pt",
        )
        with torch.inference_mode():
            feats = first_tensor(
                self.model.get_text_features(
                    input_ids=tok["input_ids"].to(self.where.device),
                    attention_mask=tok["attention_mask"].to(self.where.device),
                )
            ).float()
            feats = torch.nn.functional.normalize(feats, dim=-1)
        return feats.cpu().numpy().astype(np.float32)


@register(
    "text", "clip", needs_weights=True, description="CLIP text encoder, L2-normalised prompt embeddings"
)
def make_clip(weights: str | None, **config: Any) -> ClipTextEmbedder:
    return ClipTextEmbedder(weights, **config)
