"""Pinhole camera under smooth egocentric motion, and the homographies of world planes it induces.

World frame: metres, table plane z = 0, x right, y away from the wearer, z up. Camera frame
(OpenCV): x right, y down, z forward; a world point X maps to ``K @ R @ (X - C)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

WIDTH, HEIGHT = 456, 256
FOCAL_PX = 300.0
K = np.array([[FOCAL_PX, 0.0, (WIDTH - 1) / 2], [0.0, FOCAL_PX, (HEIGHT - 1) / 2], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Pose:
    R: np.ndarray  # world -> camera rotation
    C: np.ndarray  # camera centre in the world

    def project(self, X: np.ndarray) -> np.ndarray:
        """Pixels (N, 2) of world points X (N, 3)."""
        p = (K @ (self.R @ (np.atleast_2d(X) - self.C).T)).T
        return p[:, :2] / p[:, 2:3]


def _rot(axis: int, deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    i, j = [(1, 2), (0, 2), (0, 1)][axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def look_at(C: np.ndarray, target: np.ndarray) -> np.ndarray:
    """World -> camera rotation of a camera at C looking at ``target`` with no roll."""
    z = target - C
    z = z / np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z])


@dataclass(frozen=True)
class Trajectory:
    """Head motion: a sum of slow sinusoids on position and rotation (seeded phases and rates)."""

    C0: np.ndarray
    target: np.ndarray
    amp_t: float
    amp_r: float
    freqs: np.ndarray  # (6,) Hz
    phases: np.ndarray  # (6,) rad
    # Sharp head turns: (start s, duration s, pan deg, tilt deg); each turn stays (the head looks elsewhere).
    jerks: tuple[tuple[float, float, float, float], ...] = ()

    @staticmethod
    def sample(rng: np.random.Generator, amp_t: float, amp_r: float) -> Trajectory:
        C0 = np.array([rng.uniform(-0.04, 0.04), rng.uniform(-0.34, -0.28), rng.uniform(0.40, 0.46)])
        target = np.array([rng.uniform(-0.03, 0.03), rng.uniform(0.13, 0.18), 0.0])
        return Trajectory(C0, target, amp_t, amp_r, rng.uniform(0.15, 0.6, 6), rng.uniform(0, 2 * np.pi, 6))

    def pose(self, t: float) -> Pose:
        w = np.sin(2 * np.pi * self.freqs * t + self.phases)
        C = self.C0 + self.amp_t * w[:3]
        R = _rot(2, self.amp_r * w[5]) @ _rot(0, self.amp_r * w[3]) @ _rot(1, self.amp_r * w[4]) @ look_at(
            self.C0, self.target)
        if self.jerks:
            pan = tilt = 0.0
            for t0, dur, dp, dt in self.jerks:
                x = min(1.0, max(0.0, (t - t0) / dur))
                s = x * x * (3 - 2 * x)
                pan, tilt = pan + s * dp, tilt + s * dt
            R = _rot(1, pan) @ _rot(0, tilt) @ R
        return Pose(R, C)


@dataclass(frozen=True)
class Plane:
    """A textured rectangle in the world: texture pixel (u, v) sits at ``origin + u*s*e1 + v*s*e2``."""

    name: str
    origin: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    m_per_px: float

    def to_image(self, pose: Pose) -> np.ndarray:
        """Homography texture pixels -> image pixels under ``pose``."""
        s = self.m_per_px
        H = K @ np.column_stack([pose.R @ self.e1 * s, pose.R @ self.e2 * s, pose.R @ (self.origin - pose.C)])
        return H / H[2, 2]

    def world(self, uv: np.ndarray) -> np.ndarray:
        uv = np.atleast_2d(uv)
        return self.origin + self.m_per_px * (uv[:, :1] * self.e1 + uv[:, 1:2] * self.e2)


def horizontal_plane(name: str, x0: float, y0: float, z: float, m_per_px: float, yaw: float = 0.0) -> Plane:
    """A plane parallel to the table at height z, its texture origin at (x0, y0), rotated by yaw (rad)."""
    c, s = np.cos(yaw), np.sin(yaw)
    # Texture rows run towards the wearer (-y) so an upright texture reads upright in the image.
    return Plane(name, np.array([x0, y0, z]), np.array([c, s, 0.0]), np.array([s, -c, 0.0]), m_per_px)


def relative_homography(H_a: np.ndarray, H_b: np.ndarray) -> np.ndarray:
    """H_ab (image a -> image b) of one plane from its texture->image homographies in frames a and b."""
    H = H_b @ np.linalg.inv(H_a)
    return H / H[2, 2]
