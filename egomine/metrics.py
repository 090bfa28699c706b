"""Evaluation metrics of the seed, in numpy (no torch).

Heatmap metrics (affordance grounding; seed appendix A.2, eqs. A.1-A.5, and the public
LOCATE evaluation): ``kld``, ``sim``, ``nss``. Segmentation metrics (GAT; seed chapter 5.3 and
appendix C.2): per-class IoU, mIoU, macro F1 and pixel accuracy, with the implicit background
of GAT: a pixel is background when *all* its affordance scores are below ``tau``. egomine uses
one ``tau`` for validation during training and for testing (the public release did not).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

_EPS = 1e-12


def _heatmaps(pred: np.ndarray, gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pred = np.asarray(pred, dtype=np.float64)
    gt = np.asarray(gt, dtype=np.float64)
    if pred.shape != gt.shape or pred.ndim != 2:
        raise ValueError(f"heatmaps must be two HxW arrays of one shape, got {pred.shape} and {gt.shape}")
    if not (np.isfinite(pred).all() and np.isfinite(gt).all()):
        raise ValueError("heatmaps contain NaN or infinite values")
    return pred, gt


def min_max(x: np.ndarray, eps: float = _EPS) -> np.ndarray:
    """``(x - min) / (max - min + eps)``: maps a heatmap to [0, 1]; a constant map becomes 0."""
    x = np.asarray(x, dtype=np.float64)
    return (x - x.min()) / (x.max() - x.min() + eps)


def _distribution(x: np.ndarray, eps: float) -> np.ndarray:
    x = min_max(x, eps)
    return x / (x.sum() + eps)


def kld(pred: np.ndarray, gt: np.ndarray, eps: float = _EPS) -> float:
    """KL divergence KLD(M || P) of eq. A.2, lower is better.

    Both maps are min-max normalised, then divided by their sums (eq. A.1; ``+ eps`` in each
    denominator); then ``sum(M * log(M / (P + eps) + eps))`` as in the public evaluation.
    """
    p, m = _heatmaps(pred, gt)
    p, m = _distribution(p, eps), _distribution(m, eps)
    return float(np.sum(m * np.log(m / (p + eps) + eps)))


def sim(pred: np.ndarray, gt: np.ndarray, eps: float = _EPS) -> float:
    """Histogram intersection SIM of eq. A.3, higher is better (1 for identical maps).

    Both maps are min-max normalised and divided by their sums, as for :func:`kld`.
    """
    p, m = _heatmaps(pred, gt)
    return float(np.minimum(_distribution(p, eps), _distribution(m, eps)).sum())


def nss(pred: np.ndarray, gt: np.ndarray, eps: float = _EPS, fixation_threshold: float = 0.1) -> float:
    """Normalised scanpath saliency of eqs. A.4-A.5, higher is better.

    The prediction is standardised, ``(P - mean) / (std + eps)`` with the population std; the
    fixation map is ``min_max(M) > 0.1``; NSS is the mean standardised prediction over fixations.
    Returns NaN when the GT has no fixation pixel (the metric is undefined there).
    """
    p, m = _heatmaps(pred, gt)
    fixation = min_max(m, eps) > fixation_threshold
    if not fixation.any():
        return float("nan")
    standard = (p - p.mean()) / (p.std() + eps)
    return float(standard[fixation].mean())


def predict_labels(scores: np.ndarray, tau: float) -> np.ndarray:
    """Label map (H,W) int64 from affordance scores (A,H,W): ``argmax + 1``, 0 where every score < tau."""
    scores = np.asarray(scores)
    if scores.ndim != 3 or scores.shape[0] < 1:
        raise ValueError(f"scores must be (A,H,W) with A >= 1, got shape {scores.shape}")
    labels = scores.argmax(axis=0).astype(np.int64) + 1
    labels[scores.max(axis=0) < tau] = 0
    return labels


def confusion_matrix(
    pred: np.ndarray, gt: np.ndarray, num_classes: int, ignore_index: int | None = 255
) -> np.ndarray:
    """(C,C) int64 counts, rows = GT class, columns = predicted class; ``ignore_index`` pixels skipped.

    Raises ValueError for a GT value outside ``[0, num_classes)`` that is not ``ignore_index``.
    """
    pred = np.asarray(pred)
    gt = np.asarray(gt)
    if pred.shape != gt.shape:
        raise ValueError(f"prediction {pred.shape} and GT {gt.shape} differ in shape")
    valid = np.ones(gt.shape, bool) if ignore_index is None else gt != ignore_index
    bad = valid & ((gt < 0) | (gt >= num_classes))
    if bad.any():
        raise ValueError(
            f"GT has class indices outside [0, {num_classes}): {sorted(set(gt[bad].tolist()))[:5]}"
        )
    if ((pred < 0) | (pred >= num_classes)).any():
        raise ValueError(f"prediction has class indices outside [0, {num_classes})")
    idx = gt[valid].astype(np.int64) * num_classes + pred[valid].astype(np.int64)
    return np.bincount(idx, minlength=num_classes * num_classes).reshape(num_classes, num_classes)


def metrics_from_confusion(conf: np.ndarray, names: Sequence[str] | None = None) -> dict:
    """IoU, F1 per class, their means and pixel accuracy from a confusion matrix (class 0 = background).

    A class absent from both GT and prediction has IoU and F1 NaN and does NOT count in the means
    (``nanmean``). ``miou``/``f1`` average over all classes including background (as the
    semantic-segmentation ``scores`` of the public release); ``miou_fg``/``f1_fg`` over the
    affordance classes only. ``accuracy`` is the fraction of valid pixels labelled correctly.
    """
    conf = np.asarray(conf, dtype=np.float64)
    tp = np.diag(conf)
    fp = conf.sum(axis=0) - tp
    fn = conf.sum(axis=1) - tp
    with np.errstate(invalid="ignore", divide="ignore"):
        iou = np.where(tp + fp + fn > 0, tp / (tp + fp + fn), np.nan)
        f1 = np.where(2 * tp + fp + fn > 0, 2 * tp / (2 * tp + fp + fn), np.nan)
    names = list(names) if names is not None else [str(i) for i in range(len(tp))]
    if len(names) != len(tp):
        raise ValueError(f"{len(names)} class names for {len(tp)} classes")
    total = conf.sum()

    def mean(x: np.ndarray) -> float:
        return float(np.nanmean(x)) if np.isfinite(x).any() else float("nan")

    return {
        "classes": names,
        "iou": {n: float(v) for n, v in zip(names, iou, strict=True)},
        "f1_per_class": {n: float(v) for n, v in zip(names, f1, strict=True)},
        "miou": mean(iou),
        "miou_fg": mean(iou[1:]),
        "f1": mean(f1),
        "f1_fg": mean(f1[1:]),
        "accuracy": float(tp.sum() / total) if total > 0 else float("nan"),
        "pixels": int(total),
    }


def segmentation_metrics(
    scores: np.ndarray,
    gt: np.ndarray,
    tau: float = 0.8,
    ignore_index: int | None = 255,
    names: Sequence[str] | None = None,
) -> dict:
    """Metrics of one image: scores (A,H,W) in [0,1], GT (H,W) class indices (0 = background).

    The prediction is :func:`predict_labels` (argmax, background where all scores < ``tau``);
    the result is :func:`metrics_from_confusion` over A+1 classes. ``names`` are the A+1 class
    names, background first. For a data set, sum :func:`confusion_matrix` over images instead.
    """
    scores = np.asarray(scores)
    gt = np.asarray(gt)
    if gt.ndim != 2 or scores.ndim != 3 or scores.shape[1:] != gt.shape:
        raise ValueError(
            f"scores must be (A,H,W) and GT (H,W) of the same H,W, got {scores.shape} and {gt.shape}"
        )
    num_classes = scores.shape[0] + 1
    conf = confusion_matrix(predict_labels(scores, tau), gt, num_classes, ignore_index)
    return metrics_from_confusion(conf, names)
