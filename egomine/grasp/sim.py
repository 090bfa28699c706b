"""Headless MuJoCo trials: a procedural two-part tool on a table, seen by a ray-cast depth camera,
grasped by a floating parallel-jaw gripper, then used on a target or handed over.

World frame: z up, table top at z = 0, metres, kilograms. The depth camera is a pinhole ray cast
(``mj_multiRay``), no OpenGL; the geom each ray hits gives ground-truth part masks. A trial:

1. settle the tool, cast depth and part labels, get masks (ground truth or ``mask_source``);
2. ``propose_grasps`` in the mode's region, take the best grasp, move it to the world frame;
3. approach along the grasp's approach axis, close (25 N per finger), lift 15 cm, hold 0.5 s.
   *correct affordance*: both fingers touch the tool and every finger-tool contact is on the
   mode's intended part (graspable for task and baseline, functional for handover);
   *grasp success*: the tool rose >= 5 cm and both fingers still touch it after the hold;
4. primitive, run only after a successful grasp (the gripper is driven, the tool moves with it):
   - task/baseline ("apply": cut, scoop, pound, scrape, pierce, contain): move the functional
     part's centre over the target box, descend at 5 cm/s; success when the first thing that
     touches the target is a functional geom (not the handle, not a finger), the tool is held,
     and no finger is on the functional part (except for a mug, which may be held by its body);
   - handover: yaw the gripper so the handle points at the person, carry the tool towards them;
     success when the tool is held, no finger touches the handle, and the handle's centre is
     nearer the person than the functional part's and the gripper's.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from egomine.grasp.proposals import propose_grasps
from egomine.grasp.types import Grasp, Gripper, Intrinsics

GRASPABLE, FUNCTIONAL, TARGET, HAND = 1, 2, 3, 4
MaskSource = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]

# Camera: above and in front of the table, looking at its centre (OpenCV axes).
CAM_POS = np.array([0.0, -0.40, 0.50])
CAM_LOOK = np.array([0.0, 0.03, 0.0])
INTRINSICS = Intrinsics(fx=240.0, fy=240.0, cx=127.5, cy=95.5, width=256, height=192)
PERSON = np.array([0.35, -0.05, 0.30])
TARGET_HALF = np.array([0.05, 0.05, 0.02])
GRIP_FORCE_N = 25.0
DEPTH_NOISE_M = 0.0015
_DT = 0.002


@dataclass(frozen=True)
class PartGeom:
    """One MJCF geom of a tool, in the tool frame (x along the tool, z up)."""

    part: int  # GRASPABLE or FUNCTIONAL
    type: str  # box | capsule | ellipsoid | cylinder
    size: tuple[float, ...]
    pos: tuple[float, float, float]
    mass: float


@dataclass(frozen=True)
class Tool:
    kind: str
    verb: str
    geoms: tuple[PartGeom, ...]


@dataclass
class TrialOutcome:
    correct_affordance: bool
    grasp_success: bool
    interaction_success: bool
    details: dict = field(default_factory=dict)


def _g(part: int, type_: str, size, pos, mass: float, s: float) -> PartGeom:
    return PartGeom(
        part, type_, tuple(float(v * s) for v in size), tuple(float(v * s) for v in pos), mass * s**3
    )


def make_tool(kind: str, rng: np.random.Generator) -> Tool:
    """A tool of ``kind`` with sizes jittered by +-10% (lengths 10-30 cm, masses 50-500 g)."""
    s = float(rng.uniform(0.9, 1.1))
    G, F = GRASPABLE, FUNCTIONAL
    if kind == "knife":
        geoms = [
            _g(G, "box", (0.05, 0.011, 0.009), (-0.05, 0, 0), 0.06, s),
            _g(F, "box", (0.075, 0.016, 0.0015), (0.075, 0.004, -0.0065), 0.08, s),
        ]
        verb = "cut"
    elif kind == "spoon":
        geoms = [
            _g(G, "box", (0.065, 0.0075, 0.005), (-0.065, 0, 0), 0.035, s),
            _g(F, "ellipsoid", (0.032, 0.021, 0.01), (0.03, 0, 0.004), 0.03, s),
        ]
        verb = "scoop"
    elif kind == "hammer":
        geoms = [
            _g(G, "box", (0.1, 0.012, 0.011), (-0.1, 0, 0), 0.12, s),
            _g(F, "box", (0.016, 0.05, 0.016), (0.016, 0, 0.004), 0.3, s),
        ]
        verb = "pound"
    elif kind == "spatula":
        geoms = [
            _g(G, "box", (0.07, 0.01, 0.008), (-0.07, 0, 0), 0.05, s),
            _g(F, "box", (0.045, 0.035, 0.002), (0.045, 0, -0.006), 0.04, s),
        ]
        verb = "scrape"
    elif kind == "fork":
        geoms = [
            _g(G, "box", (0.06, 0.008, 0.005), (-0.06, 0, 0), 0.035, s),
            # Tines sit 1 mm below the handle, as a real fork's bend puts them first onto food.
            _g(F, "box", (0.008, 0.012, 0.0025), (0.008, 0, -0.0035), 0.01, s),
        ]
        geoms += [
            _g(F, "box", (0.022, 0.0016, 0.0025), (0.038, y, -0.0035), 0.004, s)
            for y in (-0.0105, -0.0035, 0.0035, 0.0105)
        ]
        verb = "pierce"
    elif kind == "mug":
        geoms = [
            _g(G, "box", (0.008, 0.007, 0.03), (0.05, 0, 0.005), 0.04, s),
            _g(F, "cylinder", (0.038, 0.045), (0, 0, 0), 0.3, s),
        ]
        verb = "contain"
    else:
        raise ValueError(f"unknown tool kind {kind!r}; known: {', '.join(TOOL_KINDS)}")
    return Tool(kind, verb, tuple(geoms))


TOOL_KINDS = ("knife", "spoon", "hammer", "spatula", "fork", "mug")


def _bottom(g: PartGeom) -> float:
    half_z = {"box": g.size[-1], "ellipsoid": g.size[-1], "cylinder": g.size[-1], "capsule": g.size[0]}[
        g.type
    ]
    return g.pos[2] - half_z


def _fmt(v) -> str:
    return " ".join(f"{float(x):.6g}" for x in np.ravel(v))


def _quat(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=np.float64).ravel())
    return q


@dataclass(frozen=True)
class Scene:
    tool: Tool
    pos: np.ndarray  # tool body xy
    yaw: float
    target: np.ndarray  # target box centre


def make_scene(tool_kind: str, seed: int) -> Scene:
    """Tool at a random pose near the table centre; the target where it is farthest from the tool."""
    rng = np.random.default_rng(seed)
    tool = make_tool(tool_kind, rng)
    pos = rng.uniform(-0.04, 0.04, size=2)
    yaw = float(rng.uniform(-np.pi, np.pi))
    c, s = np.cos(yaw), np.sin(yaw)
    pts = np.array(
        [[pos[0] + c * g.pos[0] - s * g.pos[1], pos[1] + s * g.pos[0] + c * g.pos[1]] for g in tool.geoms]
    )
    cands = np.array([[x, y] for x in (-0.2, 0.0, 0.2) for y in (-0.12, 0.17) if not (x == 0 and y < 0)])
    far = np.linalg.norm(cands[:, None] - pts[None], axis=2).min(1)
    tx = cands[int(far.argmax())]
    return Scene(tool, pos, yaw, np.array([tx[0], tx[1], TARGET_HALF[2]]))


def _xml(scene: Scene, grasp_world: tuple[np.ndarray, np.ndarray, float] | None, g: Gripper) -> str:
    geoms = "".join(
        f'<geom name="tool{i}" type="{pg.type}" size="{_fmt(pg.size)}" pos="{_fmt(pg.pos)}" mass="{pg.mass:.6g}"'
        f' friction="0.8 0.01 0.001" rgba="{"0.2 0.2 0.8 1" if pg.part == GRASPABLE else "0.8 0.2 0.2 1"}"/>'
        for i, pg in enumerate(scene.tool.geoms)
    )
    z0 = -min(_bottom(pg) for pg in scene.tool.geoms) + 0.002
    hand = ""
    if grasp_world is not None:
        pos, R, width = grasp_world
        approach = R[:, 2]
        start = pos - 0.08 * approach
        half_open = min(width / 2 + g.open_margin_m, g.max_opening_m / 2)
        ft, fw, fd = g.finger_thickness_m / 2, g.finger_width_m / 2, g.finger_depth_m / 2
        fz = g.tip_margin_m - fd
        axes = "".join(
            f'<joint name="h{n}" type="slide" axis="{_fmt(R.T @ e)}" damping="50"/>'
            for n, e in zip("xyz", np.eye(3), strict=True)
        )
        finger = (
            '<body name="f{i}" pos="{x} 0 {z}" gravcomp="1"><joint name="j{i}" type="slide" axis="{ax} 0 0"'
            ' range="0 0.06" damping="5"/><geom name="finger{i}" type="box" size="{sz}" mass="0.05"'
            ' friction="1.2 0.02 0.001" condim="4" contype="2" conaffinity="0"/></body>'
        )
        hand = (
            f'<body name="hand" pos="{_fmt(start)}" quat="{_fmt(_quat(R))}" gravcomp="1">{axes}'
            f'<joint name="hyaw" type="hinge" axis="{_fmt(R.T @ np.array([0, 0, 1.0]))}" damping="5"/>'
            f'<geom name="palm" type="box" size="{g.max_opening_m / 2 + 2 * ft:.6g} {2 * fw:.6g}'
            f' {g.palm_thickness_m / 2:.6g}" pos="0 0 {g.tip_margin_m - 2 * fd - g.palm_thickness_m / 2:.6g}"'
            ' mass="0.4" contype="2" conaffinity="0"/>'
            + finger.format(
                i=0, x=f"{-half_open - ft:.6g}", z=f"{fz:.6g}", ax=1, sz=f"{ft:.6g} {fw:.6g} {fd:.6g}"
            )
            + finger.format(
                i=1, x=f"{half_open + ft:.6g}", z=f"{fz:.6g}", ax=-1, sz=f"{ft:.6g} {fw:.6g} {fd:.6g}"
            )
            + "</body>"
        )
        acts = "".join(
            f'<position name="a{n}" joint="h{n}" kp="4000" kv="200" forcerange="-300 300"/>' for n in "xyz"
        )
        acts += '<position name="ayaw" joint="hyaw" kp="60" kv="4" forcerange="-20 20"/>'
        acts += "".join(
            f'<position name="a{i}" joint="j{i}" kp="1500" kv="20" forcerange="-{GRIP_FORCE_N} {GRIP_FORCE_N}"/>'
            for i in (0, 1)
        )
        hand += f"</worldbody><actuator>{acts}</actuator><worldbody>"
    return (
        '<mujoco model="grasp_trial"><option timestep="0.002" cone="elliptic" impratio="10"/>'
        '<default><geom contype="1" conaffinity="3" solref="0.004 1"/></default><worldbody>'
        '<geom name="table" type="box" size="0.6 0.6 0.02" pos="0 0 -0.02" friction="0.6 0.005 0.0001"/>'
        f'<geom name="target" type="box" size="{_fmt(TARGET_HALF)}" pos="{_fmt(scene.target)}"/>'
        f'<body name="tool" pos="{scene.pos[0]:.6g} {scene.pos[1]:.6g} {z0:.6g}"'
        f' euler="0 0 {scene.yaw:.6g}"><freejoint name="tool"/>{geoms}</body>'
        f"{hand}</worldbody></mujoco>"
    )


def _camera() -> np.ndarray:
    """Camera-to-world rotation (columns: image right, image down, optical axis)."""
    z = CAM_LOOK - CAM_POS
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def render(m: mujoco.MjModel, d: mujoco.MjData, labels_of_geom: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Z-depth (H, W) in metres (0 where nothing is hit) and per-pixel labels, by ray casting."""
    K = INTRINSICS
    v, u = np.mgrid[0 : K.height, 0 : K.width]
    rays = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones_like(u, dtype=np.float64)], -1).reshape(
        -1, 3
    )
    # Optical-axis component 1 makes the hit distance the z-depth directly.
    vec = np.ascontiguousarray(rays @ _camera().T).ravel()
    n = K.width * K.height
    geomid = np.zeros(n, np.int32)
    dist = np.zeros(n, np.float64)
    mujoco.mj_multiRay(m, d, CAM_POS.astype(np.float64), vec, None, True, -1, geomid, dist, None, n, 5.0)
    hit = geomid >= 0
    depth = np.where(hit, dist, 0.0).reshape(K.height, K.width)
    labels = np.where(hit, labels_of_geom[np.maximum(geomid, 0)], 0).reshape(K.height, K.width)
    return depth, labels


def _labels(m: mujoco.MjModel, tool: Tool) -> np.ndarray:
    lab = np.zeros(m.ngeom, np.int64)
    for gid in range(m.ngeom):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, gid) or ""
        if name.startswith("tool"):
            lab[gid] = tool.geoms[int(name[4:])].part
        elif name == "target":
            lab[gid] = TARGET
        elif name in ("palm", "finger0", "finger1"):
            lab[gid] = HAND
    return lab


class _Runner:
    """Steps a grasp model while driving the hand; records what touches what."""

    def __init__(self, m: mujoco.MjModel, d: mujoco.MjData, lab: np.ndarray):
        self.m, self.d, self.lab = m, d, lab
        self.f = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"finger{i}") for i in (0, 1)]
        self.target = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "target")
        self.ctrl_arm = np.zeros(4)

    def finger_parts(self) -> list[set[int]]:
        out: list[set[int]] = [set(), set()]
        for c in self.d.contact[: self.d.ncon]:
            for i, fg in enumerate(self.f):
                other = c.geom2 if c.geom1 == fg else c.geom1 if c.geom2 == fg else None
                if other is not None and self.lab[other] in (GRASPABLE, FUNCTIONAL):
                    out[i].add(int(self.lab[other]))
        return out

    def target_touch(self) -> int:
        """Label of the first geom touching the target (0 if none); the table does not count."""
        for c in self.d.contact[: self.d.ncon]:
            if self.target in (c.geom1, c.geom2):
                other = c.geom2 if c.geom1 == self.target else c.geom1
                if self.lab[other]:
                    return int(self.lab[other])
        return 0

    def move(
        self, arm: np.ndarray, fingers: float | None, seconds: float, stop_on_target: bool = False
    ) -> int:
        """Ramp the arm controls (dx, dy, dz, yaw) to ``arm`` over ``seconds``; returns a target touch."""
        start = self.ctrl_arm.copy()
        steps = max(1, int(seconds / _DT))
        for k in range(steps):
            self.ctrl_arm = start + (arm - start) * min(1.0, (k + 1) / (0.8 * steps))
            self.d.ctrl[:4] = self.ctrl_arm
            if fingers is not None:
                self.d.ctrl[4:6] = fingers
            mujoco.mj_step(self.m, self.d)
            if stop_on_target and (touch := self.target_touch()):
                return touch
        return 0


def _part_centre(m: mujoco.MjModel, d: mujoco.MjData, lab: np.ndarray, part: int) -> np.ndarray:
    ids = [g for g in range(m.ngeom) if lab[g] == part]
    w = m.geom_rbound[ids] ** 3  # volume-like weight, defined for every geom type
    return (d.geom_xpos[ids] * w[:, None]).sum(0) / w.sum()


def observe(
    scene: Scene, depth_noise_m: float = DEPTH_NOISE_M, seed: int = 0
) -> tuple[mujoco.MjData, np.ndarray, np.ndarray]:
    """Let the tool settle for 0.5 s; return the sim state, the depth image and its part labels.

    Depth gets seeded Gaussian noise of ``depth_noise_m`` (a structured-light sensor at 0.6 m is
    1-2 mm); the labels are exact.
    """
    m = mujoco.MjModel.from_xml_string(_xml(scene, None, Gripper()))
    d = mujoco.MjData(m)
    for _ in range(int(0.5 / _DT)):
        mujoco.mj_step(m, d)
    depth, labels = render(m, d, _labels(m, scene.tool))
    if depth_noise_m > 0:
        noise = np.random.default_rng([seed, 7]).normal(0.0, depth_noise_m, depth.shape)
        depth = np.where(depth > 0, depth + noise, 0.0)
    return d, depth, labels


def run_trial(
    tool_kind: str,
    seed: int,
    mode: str = "task",
    mask_source: str | MaskSource = "gt",
    gripper: Gripper = Gripper(),
    depth_noise_m: float = DEPTH_NOISE_M,
) -> TrialOutcome:
    """One seeded trial (see the module docstring); deterministic for (tool_kind, seed, mode)."""
    if mode not in ("task", "baseline", "handover"):
        raise ValueError(f"mode must be task, baseline or handover, got {mode!r}")
    scene = make_scene(tool_kind, seed)
    details: dict = {"tool": tool_kind, "seed": seed, "mode": mode, "verb": scene.tool.verb}
    d, depth, labels = observe(scene, depth_noise_m, seed)
    obj = (labels == GRASPABLE) | (labels == FUNCTIONAL)
    if mask_source == "gt":
        grasp_mask, func_mask = labels == GRASPABLE, labels == FUNCTIONAL
    elif callable(mask_source):
        grasp_mask, func_mask = (np.asarray(a, bool) for a in mask_source(depth, obj))
    else:
        raise ValueError(f"mask_source must be 'gt' or a callable, got {mask_source!r}")
    region = {"task": grasp_mask, "handover": func_mask, "baseline": None}[mode]
    avoid = grasp_mask if mode == "handover" else None
    t0 = time.perf_counter()
    grasps = propose_grasps(depth, INTRINSICS, obj, region, gripper, mode=mode, seed=seed, avoid_mask=avoid)
    details.update(proposal_s=time.perf_counter() - t0, n_grasps=len(grasps))
    if not grasps:
        details["reason"] = "no_grasp"
        return TrialOutcome(False, False, False, details)
    best: Grasp = grasps[0]
    Rc = _camera()
    pos_w, R_w = Rc @ best.position + CAM_POS, Rc @ best.rotation
    details.update(score=best.score, width=best.width, approach=R_w[:, 2].round(3).tolist())

    m2 = mujoco.MjModel.from_xml_string(_xml(scene, (pos_w, R_w, best.width), gripper))
    d2 = mujoco.MjData(m2)
    tool_q = m2.jnt_qposadr[mujoco.mj_name2id(m2, mujoco.mjtObj.mjOBJ_JOINT, "tool")]
    d2.qpos[tool_q : tool_q + 7] = d.qpos[:7]
    mujoco.mj_forward(m2, d2)
    lab2 = _labels(m2, scene.tool)
    tool_body = mujoco.mj_name2id(m2, mujoco.mjtObj.mjOBJ_BODY, "tool")
    z_start = float(d2.xipos[tool_body, 2])
    run = _Runner(m2, d2, lab2)
    reach = np.append(0.08 * R_w[:, 2], 0.0)
    run.move(reach, 0.0, 0.5)
    close = min(best.width / 2 + gripper.open_margin_m, gripper.max_opening_m / 2) + 0.01
    run.move(reach, close, 0.4)
    parts = run.finger_parts()
    intended = FUNCTIONAL if mode == "handover" else GRASPABLE
    correct = all(p == {intended} for p in parts)
    lifted = reach + np.array([0, 0, 0.15, 0])
    run.move(lifted, close, 0.6)
    run.move(lifted, close, 0.5)
    rise = float(d2.xipos[tool_body, 2]) - z_start
    held = all(run.finger_parts())
    grasp_ok = rise >= 0.05 and held
    details.update(finger_parts=[sorted(p) for p in parts], rise_m=rise)
    if not grasp_ok:
        details["reason"] = "dropped" if rise < 0.05 else "slipped"
        return TrialOutcome(correct, False, False, details)

    primitive = _handover if mode == "handover" else _apply
    ok = primitive(run, scene, pos_w + lifted[:3], lifted, close, details)
    return TrialOutcome(correct, True, ok, details)


def _handover(
    run: _Runner, scene: Scene, tcp: np.ndarray, lifted: np.ndarray, close: float, details: dict
) -> bool:
    """Yaw the handle towards the person and carry the tool halfway there; see the module docstring."""
    m, d, lab = run.m, run.d, run.lab
    g_c, f_c = _part_centre(m, d, lab, GRASPABLE), _part_centre(m, d, lab, FUNCTIONAL)
    want = np.arctan2(*(PERSON - tcp)[1::-1])
    have = np.arctan2(*(g_c - f_c)[1::-1])
    yaw = (want - have + np.pi) % (2 * np.pi) - np.pi
    run.move(np.append(lifted[:3] + 0.5 * (PERSON - tcp) * np.array([1, 1, 0]), yaw), close, 1.2)
    g_c, f_c = _part_centre(m, d, lab, GRASPABLE), _part_centre(m, d, lab, FUNCTIONAL)
    dist = [float(np.linalg.norm(PERSON - p)) for p in (g_c, f_c, d.geom_xpos[run.f].mean(0))]
    parts = run.finger_parts()
    details["person_dist"] = dist
    return bool(all(parts) and GRASPABLE not in set().union(*parts) and dist[0] < min(dist[1:]))


def _apply(
    run: _Runner, scene: Scene, tcp: np.ndarray, lifted: np.ndarray, close: float, details: dict
) -> bool:
    """Bring the functional part over the target and down onto it; see the module docstring."""
    over = lifted.copy()
    over[:2] += scene.target[:2] - _part_centre(run.m, run.d, run.lab, FUNCTIONAL)[:2]
    run.move(over, close, 0.8)
    down = over - np.array([0.0, 0.0, 0.25, 0.0])
    touch = run.move(down, close, 5.0, stop_on_target=True)
    parts = run.finger_parts()
    # A functional part held in the fingers cannot cut, scoop, pound...; a mug may be held by its body.
    covered = FUNCTIONAL in set().union(*parts) and scene.tool.verb != "contain"
    details["target_touch"] = {0: "none", GRASPABLE: "graspable", FUNCTIONAL: "functional", HAND: "gripper"}[
        touch
    ]
    return bool(touch == FUNCTIONAL and all(parts) and not covered)
