"""Ranges of stage parameters, checked before any work (``egomine run`` and ``egomine check``).

Every effective parameter (default or manifest value) of a stage passes, in this order:

- its entry in ``PARAM_RANGES`` (keyed ``"stage.param"``), or in the stage module's own optional
  ``PARAM_RANGES = {"param": Range(...)}``;
- otherwise rules by name and type: a float must be finite (no NaN, no inf, anywhere, lists
  included); a number whose default is not negative must not be negative (counts, sizes,
  seconds, pixels); a name ending in ``_frac``, ``_score``, ``_iou`` or starting ``min_`` and
  ending ``_ratio`` or ``_agreement`` lies in [0, 1].

Values outside raise ``ManifestError`` naming ``stages.<stage>.<param>``, the manifest file, the
value and the range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from egomine import vocab
from egomine.errors import ManifestError


@dataclass(frozen=True)
class Range:
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False  # lo itself excluded
    hi_open: bool = False
    choices: tuple[Any, ...] | None = None  # allowed values (for a list parameter: of each element)

    def check(self, v: Any) -> str | None:
        """Why ``v`` is out of range, or None."""
        if self.choices is not None:
            vals = v if isinstance(v, list | tuple) else [v]
            bad = [x for x in vals if x not in self.choices]
            return f"{bad[0]!r} is not one of {', '.join(map(str, self.choices))}" if bad else None
        vals = v if isinstance(v, list | tuple) else [v]
        for x in vals:
            if isinstance(x, bool) or not isinstance(x, int | float):
                continue
            if self.lo is not None and (x < self.lo or (self.lo_open and x == self.lo)):
                return f"{x!r} is out of range: {self.describe()}"
            if self.hi is not None and (x > self.hi or (self.hi_open and x == self.hi)):
                return f"{x!r} is out of range: {self.describe()}"
        return None

    def describe(self) -> str:
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        return f"{'(' if self.lo_open or self.lo is None else '['}{lo}, {hi}{')' if self.hi_open or self.hi is None else ']'}"


UNIT = Range(0, 1)
NONNEG = Range(0)
POSITIVE = Range(0, lo_open=True)
AT_LEAST_1 = Range(1)


def _tools() -> tuple[str, ...]:
    return tuple(vocab.TOOLS)


def _estimators() -> tuple[str, ...]:
    from egomine.geometry.homography import ESTIMATORS

    return tuple(ESTIMATORS)


# Entries that the rules by name and type cannot know. Names that no stage has are ignored.
PARAM_RANGES: dict[str, Range] = {
    "contact.n_sample": AT_LEAST_1,
    "contact.n_keep": AT_LEAST_1,
    "contact.min_contour_points": Range(3),
    "correspond.inset_frac": Range(0, 0.5, hi_open=True),
    "grasp_eval.near_m": POSITIVE,
    "grasp_eval.far_m": POSITIVE,
    "grasp_eval.hfov_deg": Range(0, 180, lo_open=True, hi_open=True),
    "grasp_eval.n_samples": AT_LEAST_1,
    "grasp_eval.max_grasps": AT_LEAST_1,
    "grasp_eval.search": Range(choices=("outline", "surface", "both")),
    "precontact.max_area_ratio": AT_LEAST_1,
    "precontact.max_candidates": AT_LEAST_1,
    "precontact.sharpness_tolerance": UNIT,
    "precontact.features": Range(choices=("sift", "orb", "surf")),
    "precontact.ratio": Range(0, 1, lo_open=True),
    "precontact.threshold_px": POSITIVE,
    "precontact.region_scale": POSITIVE,
    "precontact.box_fuse_s": NONNEG,
    "precontact.grip_clear_tau": NONNEG,
    "contact.box_fuse_s": NONNEG,
    "contact.offset_tolerance": NONNEG,
    "precontact.min_inliers": Range(4),
    "precontact.max_reproj_px": POSITIVE,
    "precontact.max_scale_change": AT_LEAST_1,
    "precontact.plate_region_scale": POSITIVE,
    "precontact.plate_min_diff": Range(0, 255),
    "quality.neighbour_offsets": Range(),  # frame offsets: either sign
    "segment.colour_clusters": AT_LEAST_1,
    "shard.jpeg_quality": Range(1, 100),
    "shard.samples_per_shard": AT_LEAST_1,
    "shard.crop_margin": Range(0, 10),
    "tooluse.iou_below": UNIT,
}
# Checked lazily (their modules import OpenCV): the values the code accepts.
_LAZY_CHOICES = {"clips.tools": _tools, "precontact.estimator": _estimators}
# Pairs that must be ordered: (stage, smaller, larger).
ORDERED = [("grasp_eval", "near_m", "far_m")]


def rule_for(stage: str, name: str, default: Any, module_ranges: dict[str, Any] | None = None) -> Range | None:
    """The range a parameter is checked against (None: only finiteness)."""
    if module_ranges and name in module_ranges:
        r = module_ranges[name]
        return r if isinstance(r, Range) else Range(*r)
    key = f"{stage}.{name}"
    if key in PARAM_RANGES:
        return PARAM_RANGES[key]
    if key in _LAZY_CHOICES:
        return Range(choices=_LAZY_CHOICES[key]())
    if name.endswith(("_frac", "_score", "_iou")) or (name.startswith("min_") and name.endswith(("_ratio", "_agreement"))) \
            or name == "min_agreement":
        return UNIT
    vals = default if isinstance(default, list | tuple) else [default]
    nums = [x for x in vals if isinstance(x, int | float) and not isinstance(x, bool)]
    if nums and all(x >= 0 for x in nums):
        return NONNEG
    return None


def _non_finite(v: Any) -> bool:
    if isinstance(v, float):
        return not math.isfinite(v)
    if isinstance(v, list | tuple):
        return any(_non_finite(x) for x in v)
    if isinstance(v, dict):
        return any(_non_finite(x) for x in v.values())
    return False


def validate_params(stage: str, params: dict[str, Any], spec: Any, path: Path | str | None) -> None:
    """Raise ``ManifestError`` for the first parameter of ``stage`` outside its range."""
    defaults = spec.params
    module_ranges = getattr(spec.module, "PARAM_RANGES", None) if getattr(spec, "module", None) else None
    for name, v in params.items():
        field = f"stages.{stage}.{name}"
        if _non_finite(v):
            raise ManifestError(field, f"{v!r} is not a finite number", path)
        rule = rule_for(stage, name, defaults.get(name), module_ranges)
        why = rule.check(v) if rule is not None else None
        if why:
            raise ManifestError(field, why, path)
        if isinstance(defaults.get(name), list | tuple) and isinstance(v, list | tuple):
            kinds = {type(x) for x in defaults[name]}
            if kinds == {int} and any(isinstance(x, bool) or not isinstance(x, int) for x in v):
                raise ManifestError(field, f"expected a list of integers, got {v!r}", path)
    for st, lo, hi in ORDERED:
        if st == stage and lo in params and hi in params and not params[lo] < params[hi]:
            raise ManifestError(f"stages.{stage}.{hi}", f"must be greater than {lo} ({params[lo]!r}), "
                                f"got {params[hi]!r}", path)
