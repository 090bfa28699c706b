"""Canonical JSON and ``jsonable``: what a record's bytes and a store key are made from."""

from __future__ import annotations

import math

import numpy as np
import pytest

from egomine.engine.outcome import jsonable
from egomine.fileio import canonical_json


def test_canonical_json_names_the_path_of_a_non_finite_number():
    with pytest.raises(ValueError, match=r"\$\.take\.12\.hands\[1\]\[2\]: non-finite number nan"):
        canonical_json({"take": {"12": {"hands": [[0.0], [1.0, 2.0, math.nan]]}}})
    with pytest.raises(ValueError, match=r"\$\[0\]: non-finite number inf"):
        canonical_json([math.inf])


def test_canonical_json_refuses_a_non_string_key_by_its_path():
    with pytest.raises(ValueError, match=r"\$\.a\[0\]: key 3 is not a string"):
        canonical_json({"a": [{3: "x"}]})


def test_canonical_json_takes_numpy_floats_and_tuples_as_json_does():
    assert canonical_json({"x": (np.float64(0.5), 1), "y": [True, None]}) == b'{"x":[0.5,1],"y":[true,null]}'
    with pytest.raises(ValueError, match="non-finite"):
        canonical_json({"x": [np.float64("nan")]})


def test_jsonable_rounds_converts_and_drops_non_finite_numbers():
    value = {
        1: (0.1234567891, np.float32(0.5), np.int64(3), np.bool_(True), None, "s"),
        "arr": np.array([[1.00000049, math.nan], [math.inf, -2.0]]),
        "nested": [[{"box": [1.23456789, 2]}], ()],
    }
    assert jsonable(value) == {
        "1": [0.123457, 0.5, 3, True, None, "s"],
        "arr": [[1.0, None], [None, -2.0]],
        "nested": [[{"box": [1.234568, 2]}], []],
    }
    out = jsonable(value)
    assert type(out["1"][2]) is int and type(out["1"][3]) is bool  # plain JSON types, not numpy's
