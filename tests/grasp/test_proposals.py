"""Grasp proposals on an analytic depth image: a box handle and a box blade on a table."""

from __future__ import annotations

import numpy as np
import pytest

from egomine.grasp import Gripper, Intrinsics, backproject, estimate_normals, propose_grasps
from egomine.grasp.gripper import box_dist, gripper_boxes

K = Intrinsics(fx=300.0, fy=300.0, cx=127.5, cy=95.5, width=256, height=192)
CAM = np.array([0.0, -0.25, 0.45])
HANDLE = (np.array([-0.11, -0.011, 0.0]), np.array([-0.01, 0.011, 0.02]))  # 10 x 2.2 x 2 cm


def _cam_rot() -> np.ndarray:
    z = -CAM / np.linalg.norm(CAM)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def render(boxes: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Z-depth and labels (0 table, i+1 box i) of axis-aligned world boxes on the table z=0, by slab tests."""
    v, u = np.mgrid[0 : K.height, 0 : K.width]
    rays = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones(u.shape)], -1) @ _cam_rot().T
    depth = np.where(rays[..., 2] < 0, -CAM[2] / np.minimum(rays[..., 2], -1e-9), np.inf)  # table plane
    labels = np.zeros(u.shape, np.int64)
    with np.errstate(divide="ignore", invalid="ignore"):
        for i, (lo, hi) in enumerate(boxes):
            t1, t2 = (lo - CAM) / rays, (hi - CAM) / rays
            tn, tf = np.minimum(t1, t2).max(-1), np.maximum(t1, t2).min(-1)
            hit = (tn <= tf) & (tn > 0) & (tn < depth)
            depth[hit], labels[hit] = tn[hit], i + 1
    return depth, labels


def to_world(p: np.ndarray) -> np.ndarray:
    return p @ _cam_rot().T + CAM


def in_box(p: np.ndarray, box: tuple[np.ndarray, np.ndarray], tol: float = 0.004) -> bool:
    return bool(((p >= box[0] - tol) & (p <= box[1] + tol)).all())


def blade(width: float, height: float) -> tuple[np.ndarray, np.ndarray]:
    return np.array([-0.01, -width / 2, 0.0]), np.array([0.14, width / 2, height])


def test_backproject_reprojects_to_its_pixels():
    depth = np.random.default_rng(0).uniform(0.3, 1.0, (K.height, K.width))
    depth[5, 7] = 0.0
    mask = np.zeros(depth.shape, bool)
    mask[5:9, 7:12] = True
    pts = backproject(depth, K, mask)
    assert pts.shape == (19, 3)
    u = pts[:, 0] * K.fx / pts[:, 2] + K.cx
    v = pts[:, 1] * K.fy / pts[:, 2] + K.cy
    np.testing.assert_allclose(u, np.tile(np.arange(7, 12), 4)[1:], atol=1e-9)
    np.testing.assert_allclose(v, np.repeat(np.arange(5, 9), 5)[1:], atol=1e-9)


def test_normals_of_plane_and_sphere():
    rng = np.random.default_rng(1)
    plane = np.c_[rng.uniform(0, 0.1, (2000, 2)), np.zeros(2000)] @ np.linalg.qr(rng.normal(size=(3, 3)))[0]
    n_true = np.cross(plane[1] - plane[0], plane[2] - plane[0])
    n_true /= np.linalg.norm(n_true)
    assert np.abs(estimate_normals(plane) @ n_true).min() > 0.99
    sphere = rng.normal(size=(3000, 3))
    sphere /= np.linalg.norm(sphere, axis=1, keepdims=True)
    normals = estimate_normals(sphere * 0.05)
    assert np.median(np.abs((normals * sphere).sum(1))) > 0.98


def test_task_grasps_are_on_the_handle_and_antipodal():
    depth, labels = render([HANDLE, blade(0.03, 0.012)])
    grasps = propose_grasps(depth, K, labels > 0, labels == 1, mode="task", seed=3)
    assert len(grasps) >= 3
    for g in grasps:
        c = to_world(g.contacts)
        assert in_box(c[0], HANDLE) and in_box(c[1], HANDLE)
        axis = (c[1] - c[0]) / np.linalg.norm(c[1] - c[0])
        # The handle's side faces are the antipodal pair: closing along world y, within the cone.
        assert abs(axis[1]) > np.cos(np.radians(25))
        assert g.width == pytest.approx(0.022, abs=0.005)
        assert np.allclose(g.rotation.T @ g.rotation, np.eye(3), atol=1e-9)
        approach = _cam_rot() @ g.rotation[:, 2]
        assert approach[2] < -0.3  # comes down towards the table, not through it
        assert 0.0 <= g.score <= 1.0
    assert [g.score for g in grasps] == sorted((g.score for g in grasps), reverse=True)


def test_only_the_handle_fits_the_gripper():
    # The blade is wider than the gripper opens: even sampling on the whole object, grasps are on the handle.
    depth, labels = render([HANDLE, blade(0.11, 0.015)])
    grasps = propose_grasps(depth, K, labels > 0, None, mode="baseline", seed=0)
    assert grasps
    assert all(in_box(to_world(g.contacts[i]), HANDLE) for g in grasps for i in (0, 1))


def test_baseline_grasps_anywhere_task_only_on_handle():
    thick = blade(0.03, 0.015)
    depth, labels = render([HANDLE, thick])
    hits = {"handle": 0, "blade": 0}
    for seed in range(2):
        for g in propose_grasps(depth, K, labels > 0, None, mode="baseline", seed=seed, max_grasps=50):
            mid = to_world(g.contacts).mean(0)
            hits["blade" if mid[0] > 0.0 else "handle"] += 1
    assert hits["handle"] > 0 and hits["blade"] > 0
    task = propose_grasps(depth, K, labels > 0, labels == 1, mode="task", seed=0, max_grasps=50)
    assert task and all(to_world(g.contacts).mean(0)[0] < -0.005 for g in task)


def test_handover_grasps_the_functional_part_and_keeps_off_the_handle():
    thick = blade(0.03, 0.015)
    depth, labels = render([HANDLE, thick])
    g = Gripper()
    grasps = propose_grasps(depth, K, labels > 0, labels == 2, g, mode="handover", avoid_mask=labels == 1)
    assert grasps
    for gr in grasps:
        c = to_world(gr.contacts)
        assert in_box(c[0], thick) and in_box(c[1], thick)
        # Every handle point stays 1 cm clear of the gripper's finger and palm boxes.
        local = (backproject(depth, K, labels == 1) - gr.position) @ gr.rotation
        assert box_dist(local, gripper_boxes(g, gr.width)).min() >= 0.01
        assert gr.part == "functional"


def test_deterministic_for_a_seed_and_clear_errors():
    depth, labels = render([HANDLE, blade(0.03, 0.012)])
    a = propose_grasps(depth, K, labels > 0, labels == 1, seed=5)
    b = propose_grasps(depth, K, labels > 0, labels == 1, seed=5)
    assert [g.score for g in a] == [g.score for g in b]
    assert all(np.array_equal(x.contacts, y.contacts) for x, y in zip(a, b, strict=True))
    with pytest.raises(ValueError, match="region_mask"):
        propose_grasps(depth, K, labels > 0, None, mode="task")
    with pytest.raises(ValueError, match="object_mask"):
        propose_grasps(depth, K, (labels > 0)[:-1], labels == 1)
    with pytest.raises(ValueError, match="mode"):
        propose_grasps(depth, K, labels > 0, labels == 1, mode="pinch")
    assert propose_grasps(depth, K, labels > 0, np.zeros_like(labels, bool)) == []


def test_without_background_the_support_plane_can_be_given():
    depth, labels = render([HANDLE, blade(0.03, 0.015)])
    depth[labels == 0] = np.nan  # nothing but the tool is measured: no plane to fit
    assert isinstance(propose_grasps(depth, K, labels > 0, labels == 1), list)  # no crash, no plane
    n = _cam_rot().T @ np.array([0.0, 0.0, 1.0])
    plane = np.append(n, -n @ (_cam_rot().T @ -CAM))
    grasps = propose_grasps(depth, K, labels > 0, labels == 1, support_plane=plane)
    assert grasps and all(in_box(to_world(g.contacts[i]), HANDLE) for g in grasps for i in (0, 1))
    with pytest.raises(ValueError, match="support_plane"):
        propose_grasps(depth, K, labels > 0, labels == 1, support_plane=-plane)
