"""Top-down outline grasps on video-like depth: a flat two-part tool raised over a table with no side walls."""

from __future__ import annotations

import numpy as np
import pytest

from egomine.grasp import Gripper, Intrinsics, backproject, propose_grasps
from egomine.grasp.gripper import box_dist, gripper_boxes
from egomine.grasp.pose import gripper_boxes_3d, quat_xyzw

K = Intrinsics(fx=300.0, fy=300.0, cx=127.5, cy=95.5, width=256, height=192)
CAM = np.array([0.0, -0.25, 0.45])
HANDLE = (np.array([-0.11, -0.011, 0.0]), np.array([-0.01, 0.011, 0.015]))  # 10 x 2.2 cm


def _cam_rot() -> np.ndarray:
    z = -CAM / np.linalg.norm(CAM)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def _rays() -> np.ndarray:
    v, u = np.mgrid[0 : K.height, 0 : K.width]
    return np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones(u.shape)], -1)


def flat_scene(parts: list[tuple[np.ndarray, np.ndarray]], raise_m: float = 0.015) -> tuple[np.ndarray, np.ndarray]:
    """Pseudo-depth of a table (z-depth of the plane z=0) with the parts' footprints raised towards the
    camera by ``raise_m``: the top surface only, no side walls (what a video depth prior gives).
    Labels: 0 table, i+1 part i."""
    rays = _rays() @ _cam_rot().T
    t = -CAM[2] / np.minimum(rays[..., 2], -1e-9)
    hit = CAM + t[..., None] * rays  # where each ray meets the table
    labels = np.zeros(t.shape, np.int64)
    for i, (lo, hi) in enumerate(parts):
        inside = (hit[..., 0] >= lo[0]) & (hit[..., 0] <= hi[0]) & (hit[..., 1] >= lo[1]) & (hit[..., 1] <= hi[1])
        labels[inside] = i + 1
    depth = t * (_cam_rot().T @ rays.reshape(-1, 3).T)[2].reshape(t.shape)
    depth[labels > 0] -= raise_m
    return depth, labels


def to_world(p: np.ndarray) -> np.ndarray:
    return p @ _cam_rot().T + CAM


def blade(width: float) -> tuple[np.ndarray, np.ndarray]:
    return np.array([-0.01, -width / 2, 0.0]), np.array([0.14, width / 2, 0.01])


def _labels_at(labels: np.ndarray, px: np.ndarray) -> np.ndarray:
    q = np.rint(px).astype(int)
    return labels[q[:, 1], q[:, 0]]


def test_outline_grasps_on_a_flat_tool_are_in_the_mask_antipodal_and_fit():
    depth, labels = flat_scene([HANDLE, blade(0.03)])
    stats: dict[str, int] = {}
    g = Gripper()
    grasps = propose_grasps(depth, K, labels > 0, labels == 1, g, mode="task", search="outline", stats=stats)
    assert len(grasps) >= 5, stats
    scene = backproject(depth, K)
    for gr in grasps:
        assert (_labels_at(labels, gr.pixels) == 1).all()  # both contact pixels on the handle
        axis = to_world(gr.contacts[1]) - to_world(gr.contacts[0])
        axis /= np.linalg.norm(axis)
        assert abs(axis[1]) > np.cos(np.radians(25))  # closes across the handle
        assert gr.scores["antipodal"] >= 0.0
        assert gr.width == pytest.approx(0.022, abs=0.006) and gr.width <= g.max_opening_m
        assert np.allclose(gr.rotation.T @ gr.rotation, np.eye(3), atol=1e-9)
        assert (_cam_rot() @ gr.rotation[:, 2])[2] < -0.5  # comes down towards the table
        # Contacts below the top (15 mm raised) and above the table; fingers clear of every point.
        h = to_world(gr.contacts)[:, 2]
        assert ((h > 0.002) & (h < 0.013)).all(), h
        local = (scene - gr.position) @ gr.rotation
        assert box_dist(local, gripper_boxes(g, gr.width, sweep=0.0)).min() >= 1e-3
    assert [gr.score for gr in grasps] == sorted((gr.score for gr in grasps), reverse=True)


def test_only_the_handle_fits_so_baseline_grasps_the_handle():
    depth, labels = flat_scene([HANDLE, blade(0.11)])  # the blade is wider than the gripper opens
    grasps = propose_grasps(depth, K, labels > 0, None, mode="baseline", search="outline", seed=1)
    assert grasps
    assert all((_labels_at(labels, gr.pixels) == 1).all() for gr in grasps)


def test_handover_grasps_the_blade_and_keeps_off_the_handle():
    depth, labels = flat_scene([HANDLE, blade(0.04)])
    g = Gripper()
    grasps = propose_grasps(depth, K, labels > 0, labels == 2, g, mode="handover", avoid_mask=labels == 1,
                            search="outline")
    assert grasps
    handle = backproject(depth, K, labels == 1)
    for gr in grasps:
        assert (_labels_at(labels, gr.pixels) == 2).all()
        assert gr.width == pytest.approx(0.04, abs=0.008)
        assert box_dist((handle - gr.position) @ gr.rotation, gripper_boxes(g, gr.width)).min() >= 0.01


def test_non_planar_video_depth_uses_a_local_support_plane():
    # A vertical ramp (the classical depth prior) is no plane over the frame; around the tool it nearly is.
    _, labels = flat_scene([HANDLE, blade(0.03)])
    ramp = np.repeat(np.linspace(0.9, 0.35, K.height)[:, None], K.width, 1)
    ramp[labels > 0] -= 0.02
    grasps = propose_grasps(ramp, K, labels > 0, labels == 1, search="outline")
    assert grasps and all((_labels_at(labels, gr.pixels) == 1).all() for gr in grasps)
    # No plane fits the frame, so the surface search has no walls and finds no opposite contact.
    stats: dict[str, int] = {}
    assert propose_grasps(ramp, K, labels > 0, labels == 1, search="surface", stats=stats) == []
    assert stats["no_opposite"] > stats["sampled"] / 2


def test_too_thin_to_pinch_and_search_modes():
    depth, labels = flat_scene([HANDLE, blade(0.03)], raise_m=0.003)
    stats: dict[str, int] = {}
    assert propose_grasps(depth, K, labels > 0, labels == 1, search="outline", stats=stats) == []
    assert stats["outline_too_thin"] == stats["outline_candidates"] > 0
    depth, labels = flat_scene([HANDLE, blade(0.03)])
    both = propose_grasps(depth, K, labels > 0, labels == 1, search="both", max_grasps=50)
    outline = propose_grasps(depth, K, labels > 0, labels == 1, search="outline", max_grasps=50)
    assert len(both) >= len(outline) > 0
    with pytest.raises(ValueError, match="search"):
        propose_grasps(depth, K, labels > 0, labels == 1, search="sideways")


def test_deterministic_for_a_seed():
    depth, labels = flat_scene([HANDLE, blade(0.03)])
    a = propose_grasps(depth, K, labels > 0, labels == 1, search="outline", seed=4)
    b = propose_grasps(depth, K, labels > 0, labels == 1, search="outline", seed=4)
    assert a and [x.score for x in a] == [y.score for y in b]
    assert all(np.array_equal(x.pixels, y.pixels) for x, y in zip(a, b, strict=True))


def test_gripper_boxes_for_drawing():
    rng = np.random.default_rng(0)
    for _ in range(20):
        R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        R *= np.sign(np.linalg.det(R))
        x, y, z, w = quat_xyzw(R)
        R2 = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                       [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                       [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        np.testing.assert_allclose(R2, R, atol=1e-9)
    centres, half, quats = gripper_boxes_3d(np.zeros(3), np.eye(3), 0.03)
    assert centres.shape == half.shape == (3, 3) and quats.shape == (3, 4)
    # Fingers either side of the closing axis, outside the object's width; the palm behind them.
    assert centres[0, 0] > 0.015 + half[0, 0] - 1e-9 and centres[1, 0] < -0.015
    assert centres[2, 2] < centres[0, 2]
