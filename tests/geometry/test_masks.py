import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from egomine.geometry.masks import (
    box_mask,
    closest_point_to_mask,
    dilate,
    erode,
    fill_holes,
    largest_component,
    largest_contour,
    mask_box,
    mask_iou,
    mask_to_png,
    png_to_mask,
)

EMPTY = np.zeros((20, 30), bool)


def test_empty_masks_never_crash():
    assert mask_box(EMPTY) is None
    assert largest_contour(EMPTY).shape == (0, 2)
    assert not largest_component(EMPTY).any() and not fill_holes(EMPTY).any()
    assert not erode(EMPTY, 2).any() and not dilate(EMPTY, 2).any()
    assert mask_iou(EMPTY, EMPTY) == 1.0
    assert closest_point_to_mask(EMPTY, EMPTY) == (None, math.inf)
    assert np.array_equal(png_to_mask(mask_to_png(EMPTY)), EMPTY)


def test_bad_inputs_are_clear():
    with pytest.raises(ValueError, match="2-D"):
        mask_box(np.zeros((3, 3, 3)))
    with pytest.raises(ValueError, match="shapes differ"):
        mask_iou(EMPTY, np.zeros((2, 2), bool))
    with pytest.raises(ValueError, match="PNG"):
        png_to_mask(b"not a png")


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 28), st.integers(0, 18), st.integers(1, 10), st.integers(1, 10))
def test_box_round_trip(x, y, w, h):
    m = np.zeros((20, 30), bool)
    m[y : y + h, x : x + w] = True
    b = mask_box(m)
    assert np.array_equal(box_mask(m.shape, b), m)
    assert (b[2] - b[0]) * (b[3] - b[1]) == m.sum()


def test_png_round_trip_and_iou():
    rng = np.random.default_rng(0)
    m = rng.random((33, 47)) > 0.5
    assert np.array_equal(png_to_mask(mask_to_png(m)), m)
    a, b = box_mask((10, 10), (0, 0, 4, 10)), box_mask((10, 10), (2, 0, 6, 10))
    assert mask_iou(a, b) == pytest.approx(20 / 60)


def test_components_holes_contour():
    m = np.zeros((40, 40), bool)
    m[5:25, 5:25] = True
    m[10:15, 10:15] = False  # a hole
    m[30:33, 30:33] = True  # a small island
    big = largest_component(m)
    assert big[5, 5] and not big[31, 31]
    filled = fill_holes(m)
    assert filled[12, 12] and filled[31, 31] and not filled[0, 0]
    c = largest_contour(m)
    assert c[:, 0].min() == 5 and c[:, 0].max() == 24
    assert erode(m, 1).sum() < m.sum() < dilate(m, 1).sum()


def test_closest_point_to_mask():
    tool = np.zeros((50, 80), bool)
    tool[20:30, 5:40] = True
    target = np.zeros_like(tool)
    target[15:35, 60:75] = True
    (x, y), d = closest_point_to_mask(tool, target, erode_px=3)
    assert tool[int(y), int(x)] and x == 36.0  # the eroded tool's right end
    assert d == pytest.approx(60 - 36, abs=0.01)
    (x, y), d = closest_point_to_mask(np.pad(np.ones((1, 1), bool), ((10, 39), (10, 69))), target, erode_px=3)
    assert (x, y) == (10.0, 10.0)  # erosion would empty a 1-px mask: the mask itself is used


def test_main_components_keeps_large_near_parts_only():
    from egomine.geometry.masks import main_components

    m = np.zeros((50, 100), bool)
    m[10:30, 10:40] = True  # largest (600 px)
    m[10:30, 43:55] = True  # 240 px, 3 px away: a part
    m[40:42, 10:12] = True  # 4 px, near-ish: speck
    m[10:30, 80:95] = True  # 300 px, far away: another object
    out = main_components(m, min_frac=0.15, max_gap_px=4)
    assert out[20, 20] and out[20, 50]
    assert not out[41, 11] and not out[20, 90]
    assert np.array_equal(main_components(m), out & (np.arange(100)[None, :] < 40))
