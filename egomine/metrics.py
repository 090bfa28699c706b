"""Evaluation metrics, in numpy (no torch).

Two families, each with the published definition under the plain name and egomine's own variant
under another name:

- Heatmap metrics (affordance grounding; OOAL and LOCATE ``utils/evaluation.py``): :func:`kld`,
  :func:`sim`, :func:`nss` are exactly those functions (``nss(..., std_eps=0.0)`` is LOCATE's, whose
  standardisation has no epsilon); :func:`agd_scores` runs their whole evaluation step (prediction
  resized to the crop and min-max normalised, ground truth /255 and resized). egomine's variants,
  which min-max normalise both maps first (seed eqs. A.1-A.5) and call NSS of an empty fixation
  map NaN, are :func:`kld_normalised`, :func:`sim_normalised`, :func:`nss_normalised`.
- Segmentation metrics (GAT, Aff-Grasp ``affordance-learning/utils/evaluation.py`` and its
  ``train.py``/``test.py``): :func:`gat_predict` (per-image min-max normalisation, then argmax with
  background where every normalised score is below ``td``), :func:`gat_scores` /
  :func:`gat_from_confusion` (``scores(..., ignore_zero=True)``: mIoU over the affordance classes
  present in the ground truth, F1 averaged over all affordance classes with undefined values 0,
  mAcc the mean per-class recall). egomine's variants: :func:`predict_labels` (raw scores against
  ``tau``) and :func:`metrics_from_confusion` (``miou_all`` with background, ``miou_fg`` without).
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


def kld_normalised(pred: np.ndarray, gt: np.ndarray, eps: float = _EPS) -> float:
    """KL divergence KLD(M || P) of eq. A.2, lower is better.

    Both maps are min-max normalised, then divided by their sums (eq. A.1; ``+ eps`` in each
    denominator); then ``sum(M * log(M / (P + eps) + eps))`` as in the public evaluation.
    """
    p, m = _heatmaps(pred, gt)
    p, m = _distribution(p, eps), _distribution(m, eps)
    return float(np.sum(m * np.log(m / (p + eps) + eps)))


def sim_normalised(pred: np.ndarray, gt: np.ndarray, eps: float = _EPS) -> float:
    """Histogram intersection SIM of eq. A.3, higher is better (1 for identical maps).

    Both maps are min-max normalised and divided by their sums, as for :func:`kld_normalised`.
    """
    p, m = _heatmaps(pred, gt)
    return float(np.minimum(_distribution(p, eps), _distribution(m, eps)).sum())


def nss_normalised(pred: np.ndarray, gt: np.ndarray, eps: float = _EPS, fixation_threshold: float = 0.1) -> float:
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


# ---- OOAL / LOCATE ``utils/evaluation.py`` (published definitions) -----------------------------


def kld(pred: np.ndarray, gt: np.ndarray, eps: float = _EPS) -> float:
    """KLD as OOAL/LOCATE compute it: both maps divided by ``sum + eps`` (no min-max), then
    ``sum(M * log(M / (P + eps) + eps))``. Arrays are used in their own dtype, as there."""
    p, m = np.asarray(pred), np.asarray(gt)
    _same_shape(p, m)
    p, m = p / (p.sum() + eps), m / (m.sum() + eps)
    return float(np.sum(m * np.log(m / (p + eps) + eps)))


def sim(pred: np.ndarray, gt: np.ndarray, eps: float = _EPS) -> float:
    """SIM as OOAL/LOCATE compute it: ``sum(min(P / (sum P + eps), M / (sum M + eps)))``."""
    p, m = np.asarray(pred), np.asarray(gt)
    _same_shape(p, m)
    return float(np.sum(np.minimum(p / (p.sum() + eps), m / (m.sum() + eps))))


def nss(pred: np.ndarray, gt: np.ndarray, std_eps: float = _EPS) -> float:
    """NSS as OOAL computes it (``std_eps=0.0``: LOCATE's, which divides by the bare std).

    Both maps /255; the prediction standardised with the population std (``+ std_eps``); fixations
    where ``(M - min) / (max - min + 1e-12) > 0.1``; NSS = ``sum(S * F) / sum(F + 1e-12)``, so a
    ground truth with no fixation scores 0 (not NaN). A constant prediction with ``std_eps=0``
    gives NaN, as LOCATE's does.
    """
    p, m = np.asarray(pred) / 255.0, np.asarray(gt) / 255.0
    _same_shape(p, m)
    with np.errstate(invalid="ignore", divide="ignore"):
        smap = (p - np.mean(p)) / (np.std(p) + std_eps)
        fixation = ((m - np.min(m)) / (np.max(m) - np.min(m) + 1e-12) > 0.1).astype(np.float64)
        return float(np.sum(smap * fixation) / np.sum(fixation + 1e-12))


def agd_normalize_map(pred: np.ndarray, crop_size: int) -> np.ndarray:
    """OOAL/LOCATE ``normalize_map``: resize to crop x crop (OpenCV bilinear), min-max with 1e-10."""
    import cv2

    m = cv2.resize(np.asarray(pred), (crop_size, crop_size))
    return (m - np.min(m)) / (np.max(m) - np.min(m) + 1e-10)


def agd_scores(pred: np.ndarray, gt_png: np.ndarray, crop_size: int = 224, std_eps: float = _EPS) -> dict:
    """One test image scored as OOAL's/LOCATE's ``test.py``: the prediction through
    :func:`agd_normalize_map`, the uint8 GT heatmap /255 and resized (OpenCV bilinear), then
    :func:`kld`, :func:`sim`, :func:`nss` (``std_eps=0.0`` for LOCATE). Average over images."""
    import cv2

    p = agd_normalize_map(pred, crop_size)
    g = cv2.resize(np.asarray(gt_png) / 255.0, (crop_size, crop_size))
    return {"kld": kld(p, g), "sim": sim(p, g), "nss": nss(p, g, std_eps)}


def _same_shape(a: np.ndarray, b: np.ndarray) -> None:
    if a.shape != b.shape or a.ndim != 2:
        raise ValueError(f"heatmaps must be two HxW arrays of one shape, got {a.shape} and {b.shape}")


# ---- GAT (Aff-Grasp affordance-learning/utils/evaluation.py, train.py, test.py) --------------


def gat_predict(scores: np.ndarray, td: float = 0.8) -> np.ndarray:
    """GAT's prediction for one image: scores (A,H,W) min-max normalised over the whole image
    (``(s - min) / (max - min + 1e-10)``), label ``argmax + 1``, 0 where every normalised score is
    below ``td`` (test.py uses 0.8, train.py's validation 0.7). int64 (H,W)."""
    s = np.asarray(scores)
    if s.ndim != 3 or s.shape[0] < 1:
        raise ValueError(f"scores must be (A,H,W) with A >= 1, got shape {s.shape}")
    norm = (s - s.min()) / (s.max() - s.min() + 1e-10)
    labels = norm.argmax(axis=0).astype(np.int64) + 1
    labels[np.all(norm < td, axis=0)] = 0
    return labels


def gat_confusion(label_true: np.ndarray, label_pred: np.ndarray, n_class: int) -> np.ndarray:
    """GAT's ``_fast_hist``: rows truth, columns prediction; truth outside [0, n_class) skipped."""
    t, p = np.asarray(label_true).ravel(), np.asarray(label_pred).ravel()
    if t.shape != p.shape:
        raise ValueError(f"truth {np.shape(label_true)} and prediction {np.shape(label_pred)} differ")
    keep = (t >= 0) & (t < n_class)
    if ((p[keep] < 0) | (p[keep] >= n_class)).any():
        raise ValueError(f"prediction has class indices outside [0, {n_class})")
    idx = n_class * t[keep].astype(np.int64) + p[keep].astype(np.int64)
    return np.bincount(idx, minlength=n_class**2).reshape(n_class, n_class)


def gat_from_confusion(hist: np.ndarray, names: Sequence[str] | None = None, ignore_zero: bool = True) -> dict:
    """GAT's ``scores`` from a summed confusion matrix (fractions; the scripts print x100).

    ``miou``: mean IoU over the classes with ground-truth pixels (``valid = hist.sum(1) > 0``),
    background left out (``ignore_zero``): a class only predicted, or absent from both, does not
    count. ``f1``: per-class F1 from precision and recall, undefined values set to 0, averaged over
    every affordance class. ``macc``: mean per-class recall (NaN classes skipped).
    ``pixel_accuracy``: over all pixels, background included.
    """
    import warnings

    hist = np.asarray(hist, dtype=np.float64)
    n = hist.shape[0]
    names = list(names) if names is not None else [str(i) for i in range(n)]
    if len(names) != n:
        raise ValueError(f"{len(names)} class names for {n} classes")
    first = 1 if ignore_zero else 0
    diag, rows, cols = np.diag(hist), hist.sum(axis=1), hist.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # nanmean of nothing is NaN, as there
        acc = diag.sum() / hist.sum()
        recall = diag / rows
        iu = diag / (rows + cols - diag)
        valid = rows > 0
        precision = diag / cols
        f1 = np.nan_to_num(2 * precision * recall / (precision + recall))
        macc = np.nanmean(recall[first:])
        miou = np.nanmean(iu[first:][valid[first:]])
        mf1 = np.nanmean(f1[first:])
    return {
        "miou": float(miou), "f1": float(mf1), "macc": float(macc), "pixel_accuracy": float(acc),
        "iou": {k: float(v) for k, v in zip(names, iu, strict=True)},
        "f1_per_class": {k: float(v) for k, v in zip(names, f1, strict=True)},
        "classes": names, "pixels": int(hist.sum()),
    }


def gat_scores(label_trues: Sequence[np.ndarray], label_preds: Sequence[np.ndarray], n_class: int,
               names: Sequence[str] | None = None, ignore_zero: bool = True) -> dict:
    """GAT's ``scores(gts, preds, n_class, ignore_zero)``: confusion summed over the images first."""
    hist = np.zeros((n_class, n_class), np.int64)
    for t, p in zip(label_trues, label_preds, strict=True):
        hist += gat_confusion(t, p, n_class)
    return gat_from_confusion(hist, names, ignore_zero)


# ---- egomine's segmentation variants ---------------------------------------------------------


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
    (``nanmean``). ``miou_all``/``f1_all`` average over all classes including background;
    ``miou_fg``/``f1_fg`` over the affordance classes only. These are egomine's variants; GAT's
    published numbers are :func:`gat_from_confusion`. ``accuracy`` is the fraction of valid pixels labelled correctly.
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
        "miou_all": mean(iou),
        "miou_fg": mean(iou[1:]),
        "f1_all": mean(f1),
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
