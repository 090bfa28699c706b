"""Contact pairs that passed the pair checks (opposite contact, region, width, friction), before collisions."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from egomine.grasp.occupancy import Heightmap, Scene, cast_through
from egomine.grasp.outline import OutlineContacts
from egomine.grasp.pointcloud import nearest
from egomine.grasp.types import Gripper, Intrinsics, Mode


@dataclass
class Candidates:
    """Contact pairs that passed the pair checks, from either search, before the collision check."""

    c0: np.ndarray  # (M, 3)
    c1: np.ndarray
    axis: np.ndarray  # (M, 3) unit closing axis, c0 to c1
    width: np.ndarray  # (M,) metres
    antipodal: np.ndarray  # (M,) in [0, 1]
    centred: np.ndarray
    prefer: np.ndarray  # (M, 3) preferred approach direction
    pixels: np.ndarray  # (M, 2, 2) contact pixels (u, v); NaN: project the 3D contacts
    outline: np.ndarray  # (M,) bool: from the outline search (for the stats)

    @staticmethod
    def empty() -> Candidates:
        z, z3 = np.zeros(0), np.zeros((0, 3))
        return Candidates(z3, z3, z3, z, z, z, z3, np.zeros((0, 2, 2)), np.zeros(0, bool))

    @staticmethod
    def from_outline(oc: OutlineContacts) -> Candidates:
        axis = oc.contacts[:, 1] - oc.contacts[:, 0]
        width = np.linalg.norm(axis, axis=1)
        axis /= np.maximum(width, 1e-12)[:, None]
        return Candidates(oc.contacts[:, 0], oc.contacts[:, 1], axis, width, oc.antipodal, oc.centred,
                          oc.approach, oc.pixels, np.ones(len(width), bool))

    def concat(self, o: Candidates) -> Candidates:
        return Candidates(*(np.concatenate([a, b]) for a, b in zip(self.__dict__.values(), o.__dict__.values(),
                                                                   strict=True)))


def surface_candidates(
    pts: np.ndarray,
    flags: np.ndarray,
    normals: np.ndarray,
    scene: Scene | Heightmap,
    K: Intrinsics,
    region: np.ndarray,
    mode: Mode,
    gripper: Gripper,
    n_samples: int,
    rng: np.random.Generator,
    cos_fc: float,
    voxel_m: float,
    prefer: np.ndarray,
    count: dict[str, int],
) -> Candidates | None:
    """Pairs from sampled surface contacts cast through the solid; None when no contact can be sampled."""
    usable = flags[:, 0] & (np.linalg.norm(normals, axis=1) > 0.5)
    if mode != "baseline":
        usable &= ~flags[:, 1]
    cand = np.nonzero(usable)[0]
    if len(cand) == 0:
        return None
    sel = rng.choice(cand, size=min(n_samples, len(cand)), replace=False)
    p1, n1 = pts[sel], normals[sel]
    guess, has_exit = cast_through(scene, p1, n1, gripper.max_opening_m + 0.01, voxel_m, K.fx)
    dt = cv2.distanceTransform(region.astype(np.uint8), cv2.DIST_L2, 5)
    dt_max = max(float(dt.max()), 1e-6)

    # Vectorised pair checks: opposite contact, region, width, friction cone.
    count.update(sampled=len(sel), no_exit=int((~has_exit).sum()))
    i_ok = np.nonzero(has_exit)[0]
    j_of, d_of = nearest(pts, guess[i_ok])
    steps = [("no_opposite", d_of <= 2.5 * voxel_m)]
    steps.append(("outside_region", flags[j_of, 0] & ((mode == "baseline") | ~flags[j_of, 1])))
    axis = pts[j_of] - p1[i_ok]
    width = np.linalg.norm(axis, axis=1)
    steps.append(("width", (width >= 0.003) & (width <= gripper.max_opening_m - 0.005)))
    axis /= np.maximum(width, 1e-12)[:, None]
    anti = np.minimum(-(n1[i_ok] * axis).sum(1), (normals[j_of] * axis).sum(1))
    steps.append(("friction", anti >= cos_fc))
    alive = np.ones(len(i_ok), bool)
    for name, ok in steps:
        count[name] = int((alive & ~ok).sum())
        alive &= ok
    centre = (p1[i_ok] + pts[j_of]) / 2
    ui = np.clip(np.rint(K.fx * centre[:, 0] / centre[:, 2] + K.cx), 0, K.width - 1).astype(np.int64)
    vi = np.clip(np.rint(K.fy * centre[:, 1] / centre[:, 2] + K.cy), 0, K.height - 1).astype(np.int64)
    anti_s = (anti - cos_fc) / (1 - cos_fc)
    centred = dt[vi, ui] / dt_max
    a = np.nonzero(alive)[0]
    n = len(a)
    return Candidates(p1[i_ok[a]], pts[j_of[a]], axis[a], width[a], anti_s[a], centred[a], np.tile(prefer, (n, 1)),
                      np.full((n, 2, 2), np.nan), np.zeros(n, bool))
