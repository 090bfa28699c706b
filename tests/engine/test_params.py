"""Parameter ranges: every stage's defaults pass them, and the rules refuse what they should."""

from __future__ import annotations

import types

import pytest

from egomine.engine.params import PARAM_RANGES, Range, validate_params
from egomine.engine.stage import StageSpec, discover
from egomine.errors import ManifestError


def spec(params: dict, module_ranges: dict | None = None) -> StageSpec:
    mod = types.ModuleType("fake")
    if module_ranges is not None:
        mod.PARAM_RANGES = module_ranges
    return StageSpec("fake", 1, (), (), params, (), "item", lambda ctx: None, None, mod)


def test_every_stage_default_is_inside_its_range():
    for name, s in discover().items():
        validate_params(name, dict(s.params), s, None)


def test_central_table_names_stages_that_exist():
    specs = discover()
    stages = {k.split(".")[0] for k in PARAM_RANGES}
    assert stages <= set(specs)


@pytest.mark.parametrize("params,bad", [
    ({"n": -1}, "stages.fake.n"),                           # a count whose default is not negative
    ({"w": float("nan")}, "stages.fake.w"),                 # NaN anywhere
    ({"xs": [1, float("inf")]}, "stages.fake.xs"),          # inf inside a list
    ({"keep_frac": 1.5}, "stages.fake.keep_frac"),          # fractions in [0, 1]
    ({"hand_score": -0.1}, "stages.fake.hand_score"),
    ({"min_inlier_ratio": 2.0}, "stages.fake.min_inlier_ratio"),
    ({"offsets": [1.5]}, "stages.fake.offsets"),            # a list of integers stays one
])
def test_rules_by_name_and_type(params, bad):
    defaults = {"n": 3, "w": 1.0, "xs": [1.0], "keep_frac": 0.5, "hand_score": 0.5, "min_inlier_ratio": 0.2,
                "offsets": [-4], "shift": -2}
    with pytest.raises(ManifestError, match=bad.replace(".", r"\.")):
        validate_params("fake", params, spec(defaults), "m.yaml")
    validate_params("fake", {"shift": -7, "offsets": [3, -3]}, spec(defaults), "m.yaml")  # negative defaults


def test_a_stage_may_declare_its_own_ranges():
    s = spec({"k": 5}, {"k": Range(2, 8)})
    validate_params("fake", {"k": 8}, s, None)
    with pytest.raises(ManifestError, match=r"9 is out of range: \[2, 8\]"):
        validate_params("fake", {"k": 9}, s, None)
    with pytest.raises(ManifestError, match="not one of a, b"):
        validate_params("fake", {"k": "c"}, spec({"k": "a"}, {"k": Range(choices=("a", "b"))}), None)
