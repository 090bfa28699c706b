"""The calibrated quality: a logistic of the scored factors' geometric mean (or of each factor's
logarithm), fitted on synthetic ground truth (``egomine bench quality-fit``) and shipped as ``egomine/data/quality_calibration.json``."""

from __future__ import annotations

import json
import math
from functools import lru_cache
from pathlib import Path

from egomine.quality.factors import FLOOR, NEUTRAL, geometric_quality, scored


def quality(f: dict[str, float], calibration: dict | None = None) -> float:
    """The probability that the sample is right (both part masks IoU >= 0.5 with the truth): a
    logistic model of the factors' logarithms fitted on synthetic ground truth
    (``calibration``, default the shipped ``egomine/data/quality_calibration.json``; see
    ``fit_calibration``). Without a calibration: the weighted geometric mean of the scored factors
    (``egomine.quality.factors.scored``)."""
    if not f:
        return 0.0
    cal = load_calibration() if calibration is None else calibration
    if not cal:
        return geometric_quality(scored(f))
    if "slope" in cal:  # a logistic of the geometric mean's logarithm (two parameters: cannot overfit)
        z = cal["bias"] + cal["slope"] * math.log(max(FLOOR, geometric_quality(scored(f))))
    else:
        z = cal["bias"] + sum(w * math.log(max(FLOOR, f.get(k, NEUTRAL))) for k, w in cal["weights"].items())
    return round(1.0 / (1.0 + math.exp(-max(-50.0, min(50.0, z)))), 4)


CALIBRATION_FILE = Path(__file__).parent.parent / "data" / "quality_calibration.json"


@lru_cache(maxsize=1)
def load_calibration() -> dict | None:
    """The shipped calibration ({"bias", "weights", ...}), or None where none is shipped."""
    try:
        return json.loads(CALIBRATION_FILE.read_text())
    except FileNotFoundError:
        return None


def fit_calibration(rows: list[tuple[dict[str, float], bool]], l2: float = 1.0, iters: int = 50,
                    per_factor: bool = False) -> dict:
    """L2-regularised logistic regression of "right" (Newton steps; numpy only). ``rows``: (factors,
    right) per sample. By default on the log of the scored factors' geometric mean alone ({"bias",
    "slope"}: what ``egomine bench quality-fit`` ships); ``per_factor``: a weight per factor's
    logarithm ({"bias", "weights"}), which ranked the bench's samples no better
    (egomine.bench.quality_fit)."""
    import numpy as np

    if not per_factor:
        g = [({"geometric": geometric_quality(scored(f))}, r) for f, r in rows]
        cal = fit_calibration(g, l2=l2, iters=iters, per_factor=True)
        return {"bias": cal["bias"], "slope": cal["weights"]["geometric"], "n": cal["n"], "n_right": cal["n_right"]}
    names = sorted({k for f, _ in rows for k in f})
    X = np.array([[math.log(max(FLOOR, f.get(k, NEUTRAL))) for k in names] for f, _ in rows], np.float64)
    y = np.array([float(r) for _, r in rows])
    X1 = np.hstack([np.ones((len(X), 1)), X])
    w = np.zeros(X1.shape[1])
    reg = l2 * np.eye(X1.shape[1])
    reg[0, 0] = 0.0  # the bias is not shrunk
    for _ in range(iters):
        p = 1.0 / (1.0 + np.exp(-np.clip(X1 @ w, -50, 50)))
        grad = X1.T @ (p - y) + reg @ w
        hess = X1.T @ (X1 * (p * (1 - p))[:, None]) + reg + 1e-9 * np.eye(len(w))
        step = np.linalg.solve(hess, grad)
        w -= step
        if np.abs(step).max() < 1e-8:
            break
    return {"bias": round(float(w[0]), 6), "weights": {k: round(float(v), 6) for k, v in zip(names, w[1:], strict=True)},
            "n": len(rows), "n_right": int(y.sum())}


# Default of --min-quality for export, ShardDataset and train: samples whose meta["quality"] is below
# it are dropped. The shipped calibration's threshold (egomine.bench.quality_fit: it keeps 90 % of the right
# samples of its calibration set); 0.0, keeping everything, where no calibration is shipped.
DEFAULT_MIN_QUALITY: float = float((load_calibration() or {}).get("min_quality", 0.0))
