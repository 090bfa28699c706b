"""Per-sample quality in [0, 1] from evidence in the store: the factors and their geometric mean
(``factors``), the calibration that turns it into the probability that the sample is right
(``calibration``), and the checks the ``quality`` stage recomputes from stored data (``evidence``,
imported from there: it needs OpenCV and the mining code, which readers of ``DEFAULT_MIN_QUALITY``
do not)."""

from egomine.quality.calibration import (
    CALIBRATION_FILE,
    DEFAULT_MIN_QUALITY,
    fit_calibration,
    load_calibration,
    quality,
)
from egomine.quality.factors import FLOOR, NEUTRAL, SCORED, WEIGHTS, factors, geometric_quality, scored

__all__ = ["CALIBRATION_FILE", "DEFAULT_MIN_QUALITY", "FLOOR", "NEUTRAL", "SCORED", "WEIGHTS", "factors",
           "fit_calibration", "geometric_quality", "load_calibration", "quality", "scored"]
