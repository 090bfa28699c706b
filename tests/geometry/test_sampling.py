import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from egomine.geometry.sampling import (
    farthest_mask_point,
    farthest_point_sampling,
    nearest_to,
    negative_points_rule,
    snap_into_mask,
)

coords = st.floats(-50, 150, allow_nan=False)
point_sets = arrays(np.float64, st.tuples(st.integers(1, 40), st.just(2)), elements=coords)


@settings(max_examples=60, deadline=None)
@given(point_sets, st.integers(1, 50))
def test_fps_distinct_and_spread(pts, k):
    idx = farthest_point_sampling(pts, k)
    assert len(idx) == min(k, len(pts)) and len(set(idx.tolist())) == len(idx) and idx[0] == 0
    if k >= 2 and len(pts) >= 2:
        # The second pick is a point farthest from the first.
        d = np.linalg.norm(pts - pts[0], axis=1)
        assert d[idx[1]] == pytest.approx(d.max())
    assert np.array_equal(idx, farthest_point_sampling(pts, k))


def test_fps_covers_clusters_and_start():
    rng = np.random.default_rng(0)
    centres = np.array([[0, 0], [100, 0], [0, 100], [100, 100]])
    pts = np.concatenate([c + rng.normal(0, 1, (25, 2)) for c in centres])
    idx = farthest_point_sampling(pts, 4, start=30)
    assert idx[0] == 30 and sorted(i // 25 for i in idx) == [0, 1, 2, 3]
    assert len(farthest_point_sampling(pts, 0)) == 0
    with pytest.raises(ValueError):
        farthest_point_sampling(pts, 3, start=100)


def test_nearest_to():
    pts = np.array([[0, 0], [5, 5], [1, 1], [10, 0]], float)
    assert nearest_to(pts, (0.2, 0.2), 2).tolist() == [0, 2]
    assert len(nearest_to(pts, (0, 0), 10)) == 4


masks = arrays(np.bool_, (30, 40), elements=st.booleans())


@settings(max_examples=60, deadline=None)
@given(masks, point_sets, st.integers(0, 3))
def test_snap_lands_inside(mask, pts, erode_px):
    if not mask.any():
        with pytest.raises(ValueError, match="empty"):
            snap_into_mask(pts, mask, erode_px)
        return
    out, moved = snap_into_mask(pts, mask, erode_px)
    xs, ys = np.rint(out).astype(int).T
    assert mask[ys, xs].all()
    assert np.array_equal(out[~moved], pts[~moved])


def test_snap_prefers_eroded_interior():
    mask = np.zeros((50, 50), bool)
    mask[10:40, 10:40] = True
    out, moved = snap_into_mask(np.array([[10.0, 25.0], [25.0, 25.0], [0.0, 0.0]]), mask, erode_px=3)
    assert moved.tolist() == [True, False, True]
    assert out[0].tolist() == [13.0, 25.0] and out[2].tolist() == [13.0, 13.0]


def test_farthest_and_negatives():
    mask = np.zeros((40, 120), bool)
    mask[15:25, 10:110] = True  # a bar; grasp at its left end
    grasp = np.array([[15.0, 20.0], [17.0, 19.0]])
    fx, fy = farthest_mask_point(mask, grasp)
    assert fx == 109.0
    neg = negative_points_rule(mask, grasp, offset_frac=0.15)
    assert neg.shape == (2, 2)
    xs, ys = np.rint(neg).astype(int).T
    assert mask[ys, xs].all()
    assert neg[0, 0] > neg[1, 0] > 80  # the second is a little way back toward the grasp
    with pytest.raises(ValueError, match="empty"):
        farthest_mask_point(np.zeros_like(mask), grasp)


def test_snap_beside_a_thin_handle_stays_on_the_handle():
    # A 3 px handle joined to a thick blade: eroding by 2 would delete the handle and send a point
    # beside it to the blade, 20 px away.
    mask = np.zeros((60, 100), bool)
    mask[28:31, 10:50] = True  # handle
    mask[20:40, 50:90] = True  # blade
    out, moved = snap_into_mask(np.array([[20.0, 32.0], [20.0, 29.0]]), mask, erode_px=2)
    assert moved.tolist() == [True, False]
    assert abs(out[0, 0] - 20) <= 1 and 28 <= out[0, 1] <= 30


def test_far_end_point_is_inside_the_far_end_not_on_its_outline():
    from egomine.geometry.sampling import far_end_point, farthest_mask_point

    # A fork seen from above: handle along x, a head, four 2 px tines with 2 px gaps.
    mask = np.zeros((40, 120), bool)
    mask[18:22, 5:70] = True  # handle
    mask[12:28, 70:80] = True  # head
    for y in (12, 16, 20, 24):
        mask[y : y + 2, 80:100] = True  # tines
    grasp = np.array([[10.0, 20.0]])
    x, y = far_end_point(mask, grasp, far_frac=0.3)
    assert mask[int(y), int(x)] and x >= 70  # on the far end, on the tool
    fx, fy = farthest_mask_point(mask, grasp)
    assert fx == 99  # the extreme is a tine tip
    with pytest.raises(ValueError):
        far_end_point(np.zeros_like(mask), grasp)


def test_points_on_the_edge_of_a_thin_handle_move_to_its_middle_and_stay_distinct():
    from egomine.geometry.sampling import centre_on_part

    m = np.zeros((40, 80), bool)
    m[18:23, 5:75] = True  # a 5 px handle: its middle is row 20
    pts = np.array([[10.0, 18.0], [30.0, 22.0], [31.0, 22.0], [50.0, 20.0]])
    out = centre_on_part(pts, m, 2)
    assert np.all(out[:, 1] == 20)  # every point on the middle row
    assert len({tuple(p) for p in out.tolist()}) == 4  # neighbours do not collapse onto one pixel
    assert np.all(np.abs(out[:, 0] - pts[:, 0]) <= 2)  # along the handle they stay where they were
    far = centre_on_part(np.array([[40.0, 5.0]]), m, 2)  # no mask pixel within 2 px: unchanged
    assert far.tolist() == [[40.0, 5.0]]
    assert centre_on_part(pts, m, 0).tolist() == pts.tolist()


def test_points_snapped_onto_one_pixel_end_up_distinct_on_the_part():
    # Contour points projected beside a thin handle all snap to its nearest pixel; the grasp points
    # a trainer and the grasp stage read must not coincide (five on one pixel is one point).
    from egomine.geometry.sampling import centre_on_part, snap_into_mask

    m = np.zeros((40, 80), bool)
    m[18:23, 5:75] = True
    projected = np.array([[40.0, 30.0], [41.0, 31.0], [40.0, 32.0], [39.0, 31.0], [40.0, 31.0]])
    snapped, _ = snap_into_mask(projected, m, 2)
    assert len({tuple(p) for p in snapped.tolist()}) < len(snapped)  # the case: they coincide
    out = centre_on_part(snapped, m, 2, anchor=tuple(snapped.mean(0)))
    assert len({tuple(p) for p in out.tolist()}) == len(out)
    assert all(m[int(y), int(x)] for x, y in out)
    assert np.abs(out - snapped).max() <= 2  # still where the fingers were


def test_a_point_near_the_outline_of_a_wide_part_moves_inward():
    from egomine.geometry.sampling import centre_on_part

    m = np.zeros((60, 60), bool)
    m[10:50, 10:50] = True
    (x, y), = centre_on_part(np.array([[10.0, 30.0]]), m, 2)
    assert y == 30 and x == 12  # two pixels in from the left edge, the most it may move
