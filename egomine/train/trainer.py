"""Train, save, load and evaluate the reference GAT (seed appendix C.2: AdamW, lr 1e-3, flips).

A checkpoint is a folder with ``model.safetensors`` (the FULL state dict: frozen backbone,
LoRA, DFI, embedder, classifier rows; self-contained, so loading needs no backbone path) and
``gat_config.json`` beside it (the :class:`GATConfig` and the backbone's ``Dinov2Config``).
No pickle is read or written. Training losses go to ``train_log.jsonl``, one line per step.
"""

from __future__ import annotations

import functools
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from safetensors.torch import load_file, save_file
from torch.utils.data import DataLoader, Dataset

from egomine.errors import InputError
from egomine.metrics import (
    confusion_matrix,
    gat_confusion,
    gat_from_confusion,
    gat_predict,
    metrics_from_confusion,
    predict_labels,
)
from egomine.train.data import collate
from egomine.train.gat import GAT, IGNORE_INDEX, GATConfig

WEIGHTS_FILE = "model.safetensors"
CONFIG_FILE = "gat_config.json"
LOG_FILE = "train_log.jsonl"
_FORMAT = "egomine-gat/1"


@dataclass
class TrainResult:
    """Where the checkpoint went, the total loss of every step, and validation results."""

    checkpoint: Path
    log: Path
    losses: list[float]
    validation: list[dict] = field(default_factory=list)


def _flip(batch: dict, gen: torch.Generator) -> dict:
    # Per-sample random horizontal and vertical flips (the seed's augmentation), seeded.
    n = batch["image"].shape[0]
    flips = torch.rand(n, 2, generator=gen) < 0.5
    out = {k: v.clone() for k, v in batch.items()}
    for i in range(n):
        dims = [d for d, on in ((-1, flips[i, 0]), (-2, flips[i, 1])) if on]
        if dims:
            for k in out:
                out[k][i] = torch.flip(out[k][i], dims)
    return out


def train_gat(
    dataset: Dataset,
    config: GATConfig,
    out_dir: Path,
    *,
    steps: int,
    batch_size: int = 8,
    seed: int = 0,
    device: str = "cpu",
    text_embeddings: torch.Tensor | None = None,
    val_dataset: Dataset | None = None,
    val_every: int = 0,
) -> TrainResult:
    """Train GAT for ``steps`` optimiser steps; save the checkpoint in ``out_dir``.

    Validation (if ``val_dataset``) runs every ``val_every`` steps (0: only at the end) with the
    config's ``tau``, the same threshold :func:`evaluate_gat` uses for testing.
    """
    if steps < 1 or batch_size < 1:
        raise ValueError(f"steps and batch_size must be >= 1, got {steps}, {batch_size}")
    if len(dataset) == 0:
        raise ValueError("the training data set is empty")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    model = GAT(config, text_embeddings).to(device)
    trainable = [p for p in model.parameters() if p.requires_grad]
    opt = torch.optim.AdamW(trainable, lr=config.lr, weight_decay=config.weight_decay)
    batches = functools.partial(collate, affordances=config.affordances)
    loader = DataLoader(dataset, batch_size=batch_size, shuffle=True, generator=gen, collate_fn=batches)
    losses: list[float] = []
    validation: list[dict] = []
    log_path = out_dir / LOG_FILE
    step = epoch = 0
    with log_path.open("w") as log:
        while step < steps:
            if hasattr(dataset, "set_epoch"):  # ShardDataset draws its augmentation per epoch
                dataset.set_epoch(epoch)
            epoch += 1
            for batch in loader:
                if config.flip:
                    batch = _flip(batch, gen)
                model.train()
                depth = batch["depth"].to(device) if config.use_depth and "depth" in batch else None
                terms = model.loss(model(batch["image"].to(device), depth), batch["label"].to(device))
                opt.zero_grad()
                terms["loss"].backward()
                opt.step()
                step += 1
                losses.append(float(terms["loss"].detach()))
                log.write(
                    json.dumps({"step": step, **{k: round(float(v.detach()), 6) for k, v in terms.items()}})
                    + "\n"
                )
                if val_dataset is not None and ((val_every and step % val_every == 0) or step == steps):
                    validation.append({"step": step, **evaluate_gat(model, val_dataset, device=device)})
                if step >= steps:
                    break
    save_gat(model, out_dir)
    return TrainResult(checkpoint=out_dir, log=log_path, losses=losses, validation=validation)


def save_gat(model: GAT, out_dir: Path) -> Path:
    """Write ``model.safetensors`` (full state dict) and ``gat_config.json`` into ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    meta = {
        "format": _FORMAT,
        "config": model.config.to_dict(),
        "backbone_config": model.backbone.config.to_dict(),
    }
    # Temp files then renames, so an interrupted save never leaves a checkpoint that half-loads.
    save_file(state, str(out_dir / (WEIGHTS_FILE + ".tmp")), metadata={"format": _FORMAT})
    (out_dir / (CONFIG_FILE + ".tmp")).write_text(json.dumps(meta, indent=2, sort_keys=True))
    os.replace(out_dir / (WEIGHTS_FILE + ".tmp"), out_dir / WEIGHTS_FILE)
    os.replace(out_dir / (CONFIG_FILE + ".tmp"), out_dir / CONFIG_FILE)
    return out_dir


def load_gat(path: Path, device: str = "cpu") -> GAT:
    """Load a checkpoint folder (or its ``model.safetensors``) written by :func:`save_gat`; eval mode."""
    path = Path(path)
    folder = path.parent if path.suffix == ".safetensors" else path
    cfg_path, weights = folder / CONFIG_FILE, folder / WEIGHTS_FILE
    for p in (cfg_path, weights):
        if not p.is_file():
            raise InputError(p, "missing file of a GAT checkpoint")
    try:
        meta = json.loads(cfg_path.read_text())
    except json.JSONDecodeError as e:
        raise InputError(cfg_path, f"not JSON: {e.msg}", e.lineno) from None
    if meta.get("format") != _FORMAT:
        raise InputError(cfg_path, f"not a GAT checkpoint config (format {meta.get('format')!r})")
    config = GATConfig.from_dict(meta["config"])
    state = load_file(str(weights))
    model = GAT(config, state.get("text_embeddings"), backbone_config=meta["backbone_config"])
    missing, unexpected = model.load_state_dict(state, strict=False)
    if missing or unexpected:
        raise InputError(
            weights, f"weights do not match the config: missing {missing[:3]}, unexpected {unexpected[:3]}"
        )
    return model.to(device).eval()


@torch.no_grad()
def evaluate_gat(
    model: GAT,
    dataset: Dataset,
    tau: float | None = None,
    *,
    with_depth: bool = False,
    device: str | None = None,
) -> dict:
    """GAT's published metrics over ``dataset`` (:func:`egomine.metrics.gat_from_confusion`).

    Each image's scores are min-max normalised and thresholded at ``tau`` as GAT's test.py does
    (:func:`~egomine.metrics.gat_predict`); the confusion matrix is summed over images; ``miou``,
    ``f1``, ``macc``, ``pixel_accuracy`` and the per-class ``iou`` are GAT's (fractions, GAT
    prints them x100). ``accuracy`` is ``pixel_accuracy``. egomine's own variant (raw scores
    against ``tau``, means with and without background) is under ``"egomine"``. ``tau`` defaults
    to the model's training ``tau`` (0.8, as GAT's test.py). Depth is fed only with ``with_depth``.
    Pixels labelled 255 (affordances the model lacks) are skipped by both.
    """
    names = ["background", *model.config.affordances]
    ds_aff = getattr(dataset, "affordances", None)
    if ds_aff is not None and list(ds_aff) != list(model.config.affordances):
        raise ValueError(
            f"data set affordances {list(ds_aff)} differ from the model's {model.config.affordances}"
        )
    tau = model.config.tau if tau is None else tau
    device = device or next(model.parameters()).device
    was_training = model.training
    model.eval()
    n = len(names)
    conf = np.zeros((n, n), dtype=np.int64)
    hist = np.zeros((n, n), dtype=np.int64)
    for i in range(len(dataset)):
        batch = collate([dataset[i]], model.config.affordances)  # remaps shard-sample labels
        depth = batch["depth"].to(device) if with_depth and "depth" in batch else None
        scores = model(batch["image"].to(device), depth)[0].cpu().numpy()
        truth = batch["label"][0].numpy()
        conf += confusion_matrix(predict_labels(scores, tau), truth, n, IGNORE_INDEX)
        hist += gat_confusion(truth, gat_predict(scores, tau), n)
    model.train(was_training)
    gat = gat_from_confusion(hist, names)
    return {**gat, "accuracy": gat["pixel_accuracy"], "tau": tau, "images": len(dataset),
            "egomine": metrics_from_confusion(conf, names)}
