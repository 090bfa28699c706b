"""One interaction segment: a sampled static scene, a scripted hand and tool, and per-frame rendering.

Local time tau (seconds from the segment start) drives everything: the camera trajectory, the hand
approaching the tool's graspable part (arriving at ``t_grasp``), the lift, and either the carry to
the target and the tool use (touch at ``t_touch``) or the tool carried out of view.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from egomine.synth.assets import (
    DISTRACTORS,
    FUNCTIONAL,
    GRASP,
    SPRITE_M_PER_PX,
    WILD_DISTRACTORS,
    Sprite,
    board_texture,
    make_object,
    make_tool,
    make_wild_tool,
    table_texture,
    wall_texture,
    wild_table_texture,
    wild_wall_texture,
)
from egomine.synth.camera import HEIGHT, WIDTH, Plane, Pose, Trajectory, horizontal_plane
from egomine.synth.presets import Preset
from egomine.synth.render import (
    HandPose,
    Layer,
    cast_shadow,
    composite,
    finish,
    hand_parts,
    paint_skin,
    vignette,
    warp_label,
)
from egomine.types import Box

TABLE_M_PER_PX = 0.002
WALL_Y = 0.6
GAP_S = 0.25  # hand-free lead-in of a segment (the "short gap" between interactions)
MARKER_OFFSET_M = 0.05  # the test marker sits this far beyond the tool's functional end

# Tool -> (tool-use narration verb, verb class, target noun, target noun class, on the board?).
TOOL_USE = {
    "knife": ("cut", 7, "bread", 33, True),
    "spoon": ("scoop", 16, "food", 34, False),
    "spatula": ("mix", 10, "onion", 16, False),
    "fork": ("mix", 10, "meat", 28, False),
    "cup": ("pour", 9, "water", 27, False),
}
# ``epic_narrations``: tool -> uses as (verb, verb class, target noun, on the board?); the narration
# names the target only ("cut onion"), as EPIC's do.
WILD_USES = {
    "knife": [("cut", 7, "onion", True), ("cut", 7, "bread", True), ("slice", 7, "bread", True)],
    "spoon": [("scoop", 16, "food", False), ("stir", 10, "food", False)],
    "spatula": [("mix", 10, "onion", False), ("stir", 10, "meat", False)],
    "fork": [("mix", 10, "meat", False)],
    "cup": [("pour", 9, "water", False)],
}


def smoothstep(x: float) -> float:
    x = min(1.0, max(0.0, x))
    return x * x * (3 - 2 * x)


def sprite_plane(sprite: Sprite, centre: np.ndarray, yaw: float, name: str) -> Plane:
    """The horizontal plane of a sprite whose texture centre lies at world point ``centre``."""
    w, h = sprite.size
    p = horizontal_plane(name, 0.0, 0.0, float(centre[2]), SPRITE_M_PER_PX, yaw)
    origin = centre - SPRITE_M_PER_PX * ((w - 1) / 2 * p.e1 + (h - 1) / 2 * p.e2)
    return Plane(name, origin, p.e1, p.e2, SPRITE_M_PER_PX)


def box_of(mask: np.ndarray) -> Box | None:
    """Tight pixel box of a mask (x2, y2 inclusive pixel centres + 1), or None when empty."""
    x, y, w, h = cv2.boundingRect(mask.astype(np.uint8))
    return (float(x), float(y), float(x + w), float(y + h)) if w > 0 else None


@dataclass
class FrameTruth:
    """What one rendered frame contains (exact, before any detection noise)."""

    hand_box: Box | None
    second_hand_box: Box | None
    tool_box: Box | None
    target_box: Box | None
    distractor_boxes: list[Box]
    touching: bool  # hand mask overlaps the tool mask
    tool_fully_visible: bool  # whole tool inside the image and covered by no hand or arm
    hand_clear: bool  # hand mask dilated by 2 px does not touch the tool
    func_visible: bool  # whole functional part inside the image and uncovered
    func_on_target: bool  # visible functional part overlaps the target mask
    tool_label: np.ndarray = field(repr=False)  # visible tool labels (0/1/2), full frame
    tool_full: np.ndarray | None = field(default=None, repr=False)  # whole tool's labels, hidden parts too
    settled: bool = True  # the tool rests where it will be grasped (after any bump, before the lift)
    arm_over_tool: bool = False  # a forearm (never inside a hand box) covers tool pixels
    blur_px: float = 0.0  # length of this frame's motion blur
    fingers_on: tuple[int, int] = (0, 0)  # finger pixels over the (graspable, functional) part


@dataclass
class WildScript:
    """The ``wild`` preset's extra script of one segment (times in seconds of segment time)."""

    reach_over: bool  # the hand first reaches beyond the tool, its forearm over it
    t_over_in: float
    t_over_out: float
    t_wait: float  # the hand waits beside the tool from here ...
    t_approach: float  # ... to here, then closes on the grasp
    bump: tuple[np.ndarray, float] | None  # tool moved (world m) and turned (rad) while the arm is over it
    t_bump: tuple[float, float]
    t_use_end: float | None  # put-down: carried to ``place`` by t_place, released at t_release
    t_place: float | None
    t_release: float | None
    place: np.ndarray | None
    place_yaw: float
    shadow: tuple[int, int]
    shadow_strength: float
    vignette: float
    cast: tuple[float, float, float]


@dataclass
class Segment:
    """A sampled interaction scene; ``render(tau)`` draws it at local time tau."""

    preset: Preset
    tool: str
    with_tool_use: bool
    traj: Trajectory
    planes: list[tuple[Plane, np.ndarray, np.ndarray]]  # (plane, texture, alpha) back to front
    tool_sprite: Sprite
    tool_rest: np.ndarray  # sprite centre on the table
    tool_yaw: float
    target_sprite: Sprite | None
    target_centre: np.ndarray | None
    target_slide: np.ndarray  # m/s
    distractors: list[tuple[Sprite, np.ndarray, float, np.ndarray]]  # sprite, centre, yaw, velocity
    skin: tuple[int, int, int]
    hand_scale: float
    entry: np.ndarray
    second_entry: np.ndarray
    second_hover: np.ndarray
    light_phase: float
    t_enter: float
    t_grasp: float
    t_lift: float
    t_carry: float
    t_touch: float
    t_end: float
    wild: WildScript | None = None
    use_verb: str | None = None  # ``epic_narrations``: the use's verb and target noun (else TOOL_USE's)
    target_noun: str | None = None
    mug: bool = False

    # ------------------------------------------------------------ scripted motion
    def plane(self, name: str) -> Plane:
        for p, _, _ in self.planes:
            if p.name == name:
                return p
        raise KeyError(name)

    def _point(self, centre: np.ndarray, yaw: float, px: tuple[float, float]) -> np.ndarray:
        return sprite_plane(self.tool_sprite, centre, yaw, "tool").world(np.array(px))[0]

    def target_at(self, tau: float) -> np.ndarray | None:
        if self.target_centre is None:
            return None
        return self.target_centre + self.target_slide * min(tau, self.t_carry)

    def _centre_for_func(self, func_world: np.ndarray, yaw: float) -> np.ndarray:
        """Sprite centre that puts the functional point at ``func_world``."""
        return func_world - (self._point(np.zeros(3), yaw, self.tool_sprite.func_px))

    def rest_pose(self, tau: float) -> tuple[np.ndarray, float]:
        """Where the tool rests before the lift at tau (moved by a bump in ``wild``)."""
        w = self.wild
        if w is None or w.bump is None or tau <= w.t_bump[0]:
            return self.tool_rest, self.tool_yaw
        s = smoothstep((tau - w.t_bump[0]) / (w.t_bump[1] - w.t_bump[0]))
        return self.tool_rest + s * w.bump[0], self.tool_yaw + s * w.bump[1]

    def settled(self, tau: float) -> bool:
        w = self.wild
        return tau <= self.t_lift and (w is None or w.bump is None or tau >= w.t_bump[1])

    def tool_pose(self, tau: float) -> tuple[np.ndarray, float]:
        """Tool sprite centre (world) and yaw at tau: resting, lifted, carried, used (and put down)."""
        rest, yaw = self.rest_pose(tau)
        if tau <= self.t_lift:
            return rest, yaw
        w = self.wild
        if w is not None and w.t_use_end is not None and tau > w.t_use_end and self.with_tool_use:
            c0, y0 = self._held_pose(w.t_use_end, rest, yaw)
            s = smoothstep((tau - w.t_use_end) / (w.t_place - w.t_use_end))
            return c0 + s * (w.place - c0), y0 + s * (w.place_yaw - y0)
        return self._held_pose(tau, rest, yaw)

    def _held_pose(self, tau: float, rest: np.ndarray, yaw: float) -> tuple[np.ndarray, float]:
        if not self.with_tool_use:  # carried up and towards the wearer, out of view
            s = smoothstep((tau - self.t_lift) / (self.t_end - self.t_lift))
            return rest + s * np.array([0.05, -0.35, 0.25]), yaw
        tgt = self.target_at(self.t_carry)
        func_rest = self._point(rest, yaw, self.tool_sprite.func_px)
        away = func_rest[:2] - tgt[:2]
        away = away / (np.linalg.norm(away) + 1e-9)
        hover = np.array([*(tgt[:2] + 0.12 * away), tgt[2] + 0.07])
        touch = np.array([*(tgt[:2] + 0.005 * away), tgt[2] + 0.012])
        if tau <= self.t_carry:
            s = smoothstep((tau - self.t_lift) / (self.t_carry - self.t_lift))
            return self._centre_for_func(func_rest + s * (hover - func_rest), yaw), yaw
        if tau <= self.t_touch:
            s = smoothstep((tau - self.t_carry) / (self.t_touch - self.t_carry))
            return self._centre_for_func(hover + s * (touch - hover), yaw), yaw
        # Use: a small back-and-forth along the tool axis (cut, stir, scoop, pour alike).
        w = 0.015 * np.sin(2 * np.pi * 2.5 * (tau - self.t_touch))
        axis = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        return self._centre_for_func(touch + w * axis, yaw), yaw

    def hand_pose(self, tau: float, pose: Pose) -> HandPose | None:
        """The active hand: off-screen before t_enter, approaching the grasp point, then holding it."""
        if tau < self.t_enter:
            return None
        if self.wild is not None:
            return self._wild_hand(tau, pose)
        centre, yaw = self.tool_pose(tau)
        g_px, f_px = self.tool_sprite.grasp_px, self.tool_sprite.func_px
        grasp, func = pose.project(np.stack([self._point(centre, yaw, g_px), self._point(centre, yaw, f_px)]))
        axis = (func - grasp) / (np.linalg.norm(func - grasp) + 1e-9)
        # At the grasp the fingers wrap across the handle (hand axis perpendicular to the tool, from below)
        # and the thumb lies on the handle side, so the hand covers the graspable part, not the functional one.
        across = np.array([axis[1], -axis[0]]) if axis[0] > 0 else np.array([-axis[1], axis[0]])
        start = self.entry + np.array([0.0, 3.0 * self.hand_scale])
        s = smoothstep((tau - self.t_enter) / (self.t_grasp - self.t_enter))
        reach = start + s * (grasp - start)
        d = (1 - s) * (reach - self.entry) / (np.linalg.norm(reach - self.entry) + 1e-9) + s * across
        d = d / (np.linalg.norm(d) + 1e-9)
        thumb = 1.0 if float(np.dot([-d[1], d[0]], axis)) < 0 else -1.0
        palm = reach - self.hand_scale * (0.35 * d + 0.3 * s * axis)
        return HandPose(tuple(palm), tuple(d), self.hand_scale, tuple(self.entry), self.preset.arm_scale, thumb)

    def _grasp_hand(self, tau: float, pose: Pose) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
        """Palm centre, direction and thumb side of the hand holding the tool at tau, and the image
        axis grasp -> functional point. Cups and mugs are held by the handle: fingers across the loop,
        the palm towards the body."""
        centre, yaw = self.tool_pose(tau)
        grasp, func = pose.project(np.stack([self._point(centre, yaw, self.tool_sprite.grasp_px),
                                             self._point(centre, yaw, self.tool_sprite.func_px)]))
        axis = (func - grasp) / (np.linalg.norm(func - grasp) + 1e-9)
        d = np.array([axis[1], -axis[0]]) if axis[0] > 0 else np.array([-axis[1], axis[0]])
        s = self.hand_scale
        if self.tool == "cup":
            palm = grasp - 1.1 * s * d - 0.15 * s * axis
        else:
            palm = grasp - s * (0.35 * d + 0.3 * axis)
        thumb = 1.0 if float(np.dot([-d[1], d[0]], axis)) < 0 else -1.0
        return palm, d, thumb, grasp

    def _tool_corners(self, tau: float, pose: Pose) -> np.ndarray:
        """Image corners (4, 2) of the tool's sprite box at tau."""
        centre, yaw = self.tool_pose(tau)
        w, h = self.tool_sprite.size
        return pose.project(np.stack([self._point(centre, yaw, (x, y)) for x, y in
                                      ((0, 0), (w - 1, 0), (w - 1, h - 1), (0, h - 1))]))

    def _wild_hand(self, tau: float, pose: Pose) -> HandPose:
        """``wild`` hand: enters, maybe reaches over the tool, waits beside it, grasps, maybe releases."""
        w, s = self.wild, self.hand_scale
        g_palm, g_d, thumb, grasp = self._grasp_hand(tau, pose)

        def mk(palm: np.ndarray, d: np.ndarray) -> HandPose:
            return HandPose(tuple(palm), tuple(d / (np.linalg.norm(d) + 1e-9)), s, tuple(self.entry),
                            self.preset.arm_scale, thumb)

        start = self.entry + np.array([0.0, 3.0 * s])
        if tau >= self.t_grasp:
            if w.t_release is None or tau <= w.t_release:
                return mk(g_palm, g_d)
            k = smoothstep((tau - w.t_release) / 0.45)
            return mk(g_palm + k * (start - g_palm), g_d + k * (np.array([0.0, -1.0]) - g_d))
        corners = self._tool_corners(tau, pose)
        keys = [(self.t_enter, start, corners.mean(0) - self.entry)]
        if w.reach_over:
            u = corners.mean(0) - self.entry
            u = u / (np.linalg.norm(u) + 1e-9)
            far = float(((corners - self.entry) @ u).max())
            over = self.entry + (far + 3.0 * s) * u
            keys += [(w.t_over_in, over, u), (w.t_over_out, over, u)]
        wait = np.array([grasp[0] + 0.3 * (self.entry[0] - grasp[0]), corners[:, 1].max() + 2.5 * s])
        d_wait = grasp - wait
        wob = 3.0 * np.array([np.sin(7.0 * tau), np.cos(5.0 * tau)])
        keys += [(w.t_wait, wait, d_wait), (w.t_approach, wait + wob, d_wait), (self.t_grasp, g_palm, g_d)]
        for (t0, p0, d0), (t1, p1, d1) in zip(keys, keys[1:], strict=False):
            if tau <= t1:
                k = smoothstep((tau - t0) / max(t1 - t0, 1e-6))
                n0, n1 = d0 / (np.linalg.norm(d0) + 1e-9), d1 / (np.linalg.norm(d1) + 1e-9)
                return mk(p0 + k * (p1 - p0), n0 + k * (n1 - n0))
        return mk(g_palm, g_d)

    def second_hand_pose(self, tau: float) -> HandPose | None:
        if not self.preset.second_hand:
            return None
        wob = 12.0 * np.array([np.sin(1.3 * tau + 1.0), np.cos(0.9 * tau)])
        palm = self.second_hover + wob
        d = palm - self.second_entry
        d = d / (np.linalg.norm(d) + 1e-9)
        return HandPose(tuple(palm), tuple(d), self.hand_scale * 0.95, tuple(self.second_entry),
                        self.preset.arm_scale)

    # ------------------------------------------------------------ rendering
    def render(self, tau: float, frame_dt: float) -> tuple[np.ndarray, FrameTruth]:
        pose = self.traj.pose(tau)
        canvas = np.zeros((HEIGHT, WIDTH, 3), np.float32)
        for plane, tex, alpha in self.planes:
            composite(canvas, Layer(tex, alpha, plane.to_image(pose)))
        d_boxes = []
        for sprite, c0, yaw, vel in self.distractors:
            H = sprite_plane(sprite, c0 + vel * min(tau, self.t_grasp), yaw, "d").to_image(pose)
            composite(canvas, Layer(sprite.bgr, sprite.alpha, H))
            b = box_of(warp_label(sprite.label, H))
            if b is not None:
                d_boxes.append(b)
        target_mask = None
        if self.target_sprite is not None:
            H = sprite_plane(self.target_sprite, self.target_at(tau), 0.0, "target").to_image(pose)
            composite(canvas, Layer(self.target_sprite.bgr, self.target_sprite.alpha, H))
            target_mask = warp_label(self.target_sprite.label, H) > 0
        centre, yaw = self.tool_pose(tau)
        H_tool = sprite_plane(self.tool_sprite, centre, yaw, "tool").to_image(pose)
        composite(canvas, Layer(self.tool_sprite.bgr, self.tool_sprite.alpha, H_tool))
        tool_label = warp_label(self.tool_sprite.label, H_tool)

        occluder = np.zeros((HEIGHT, WIDTH), np.uint8)
        arms = np.zeros_like(occluder)
        hand_box = second_box = None
        hand = fingers = np.zeros_like(occluder)
        for k, hp in enumerate((self.second_hand_pose(tau), self.hand_pose(tau, pose))):
            if hp is None:
                continue
            hmask, fmask, amask = hand_parts(hp)
            if self.wild is not None:
                cast_shadow(canvas, hmask | amask, self.wild.shadow, self.wild.shadow_strength)
            paint_skin(canvas, amask, tuple(int(c * 0.92) for c in self.skin))
            paint_skin(canvas, hmask, self.skin)
            occluder |= hmask | amask
            arms |= amask
            b = box_of(hmask) if cv2.countNonZero(hmask) >= 30 else None
            if k == 0:
                second_box = b
            else:
                hand, hand_box, fingers = hmask, b, fmask
        gain = 1.0 + self.preset.light_drift * np.sin(2 * np.pi * 0.3 * tau + self.light_phase)
        if self.wild is not None:
            vignette(canvas, self.wild.vignette, self.wild.cast, 0.7)
        blur = self._blur(tau, frame_dt)
        img = finish(canvas, gain, blur)

        tool = tool_label > 0
        func = tool_label == FUNCTIONAL
        # A part is "fully visible" only if it is uncovered and no part of it falls outside the image.
        inside = self._inside(H_tool)
        func_inside = self._inside(H_tool, FUNCTIONAL)
        covered = occluder > 0
        visible_label = np.where(covered, 0, tool_label).astype(np.uint8)
        truth = FrameTruth(
            hand_box=hand_box, second_hand_box=second_box, tool_box=box_of(tool),
            target_box=box_of(target_mask) if target_mask is not None else None,
            distractor_boxes=d_boxes,
            touching=bool((tool & (hand > 0)).any()) and (self.wild is None or tau >= self.wild.t_approach),
            tool_fully_visible=inside and not (tool & covered).any(),
            hand_clear=not (tool & (cv2.dilate(hand, np.ones((5, 5), np.uint8)) > 0)).any(),
            func_visible=func_inside and func.any() and not (func & covered).any(),
            func_on_target=target_mask is not None and bool((visible_label == FUNCTIONAL)[target_mask].any()),
            tool_label=visible_label, tool_full=tool_label, settled=self.settled(tau),
            arm_over_tool=bool((tool & (arms > 0)).any()), blur_px=float(np.hypot(*blur)),
            fingers_on=(int(((tool_label == GRASP) & (fingers > 0)).sum()),
                        int(((tool_label == FUNCTIONAL) & (fingers > 0)).sum())))
        return img, truth

    def _inside(self, H: np.ndarray, label: int | None = None) -> bool:
        lab = self.tool_sprite.label
        ys, xs = np.nonzero(lab > 0 if label is None else lab == label)
        pts = np.stack([xs, ys], 1).astype(np.float64)
        p = cv2.perspectiveTransform(pts[None], H)[0]
        return bool((p[:, 0] >= 0).all() and (p[:, 0] <= WIDTH - 1).all() and (p[:, 1] >= 0).all()
                    and (p[:, 1] <= HEIGHT - 1).all())

    def _blur(self, tau: float, dt: float) -> tuple[float, float]:
        """Motion blur vector: image motion of the image centre's table point over one frame, scaled."""
        p = self.preset
        if p.blur_per_px <= 0:
            return (0.0, 0.0)
        H0 = self.plane("table").to_image(self.traj.pose(tau - dt / 2))
        H1 = self.plane("table").to_image(self.traj.pose(tau + dt / 2))
        c = np.array([[[(WIDTH - 1) / 2, (HEIGHT - 1) / 2]]])
        m = cv2.perspectiveTransform(cv2.perspectiveTransform(c, np.linalg.inv(H0)), H1)[0, 0] - c[0, 0]
        length = float(np.hypot(*m))
        scale = max(p.blur_per_px * length, p.blur_min_px) / max(length, 1e-6)
        return (float(m[0] * scale), float(m[1] * scale)) if length > 1e-6 else (p.blur_min_px, 0.0)


def sample_segment(rng: np.random.Generator, preset: Preset, tool: str, with_tool_use: bool) -> Segment:
    """Sample a scene (planes, textures, objects, hand) and the timing of one interaction."""
    par = preset.parallax
    traj = Trajectory.sample(rng, preset.cam_translation_m, preset.cam_rotation_deg)
    far = WALL_Y if par > 0 else 1.7
    tw, th = int(2.0 / TABLE_M_PER_PX), int((far + 0.3) / TABLE_M_PER_PX)
    table = horizontal_plane("table", -1.0, far, 0.0, TABLE_M_PER_PX)
    varied = preset.varied_scenes
    table_tex = wild_table_texture(rng, tw, th) if varied else table_texture(rng, tw, th, preset.table_speckle)
    yaw = float(np.radians(rng.uniform(60, 150)))
    mug = varied and tool == "cup" and bool(rng.random() < 0.5)
    if varied:  # handles 3.5-4.5 px wide in the image: sized from the image scale across the tool
        tool_rest = np.array([rng.uniform(-0.08, 0.06), rng.uniform(0.11, 0.19), 0.0])
        pose0 = traj.pose(0.0)
        across = np.array([-np.sin(yaw), np.cos(yaw), 0.0]) * SPRITE_M_PER_PX
        px = float(np.linalg.norm(np.diff(pose0.project(np.stack([tool_rest, tool_rest + across])), axis=0)))
        tool_sprite = make_wild_tool(tool, rng, mug, float(rng.uniform(3.5, 4.5)) / px)
    else:
        tool_sprite = make_tool(tool, rng)
        tool_rest = np.array([rng.uniform(-0.08, 0.06), rng.uniform(0.11, 0.19), 0.0])
    planes: list[tuple[Plane, np.ndarray]] = []  # (plane, texture); alphas added at the end
    if par > 0:
        wall = Plane("wall", np.array([-1.0, WALL_Y, 0.8]), np.array([1.0, 0, 0]), np.array([0, 0, -1.0]), 0.004)
        planes.append((wall, (wild_wall_texture if varied else wall_texture)(rng, 500, 200)))
    planes.append((table, table_tex))
    # Raised chopping board (height scales with the parallax knob), to the left or right of the tool.
    side = -1.0 if tool_rest[0] > -0.03 else 1.0
    board_c = np.array([tool_rest[0] + side * rng.uniform(0.2, 0.25), rng.uniform(0.24, 0.32), 0.03 * par])
    board = horizontal_plane("board", board_c[0] - 0.13, board_c[1] + 0.09, board_c[2], 0.002)
    planes.append((board, board_texture(rng, 130, 90)))
    # A raised tray with a busy printed surface on the other side of the tool: features off the table plane.
    tray_c = np.array([tool_rest[0] - side * rng.uniform(0.2, 0.26), rng.uniform(0.22, 0.34), 0.05 * par])
    tray = horizontal_plane("tray", tray_c[0] - 0.12, tray_c[1] + 0.08, tray_c[2], 0.002)
    planes.append((tray, table_texture(rng, 120, 80, 2.0)))

    verb, _, tnoun, _, on_board = TOOL_USE[tool]
    if preset.epic_narrations:
        verb, _, tnoun, on_board = WILD_USES[tool][int(rng.integers(len(WILD_USES[tool])))]
    target_sprite = target_centre = None
    target_slide = np.zeros(3)
    if with_tool_use:
        target_sprite = make_object(tnoun, rng)
        target_centre = board_c.copy() if on_board else np.array(
            [board_c[0], board_c[1] - 0.16, 0.0])
        ang = rng.uniform(0, 2 * np.pi)
        target_slide = preset.target_slide_mps * np.array([np.cos(ang), np.sin(ang), 0.0])
    if preset.table_marker:
        u = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        end = tool_rest + (tool_sprite.size[0] / 2 * SPRITE_M_PER_PX + MARKER_OFFSET_M) * u
        uv = ((end[0] - table.origin[0]) / TABLE_M_PER_PX, (table.origin[1] - end[1]) / TABLE_M_PER_PX)
        cv2.circle(table_tex, (int(round(uv[0])), int(round(uv[1]))), 5, (0, 0, 255), -1)

    distractors = []
    avoid = [(tool_rest, 0.15), (board_c, 0.17), (tray_c, 0.16)] + ([(target_centre, 0.1)] if target_centre is not None else [])
    names = WILD_DISTRACTORS if varied else DISTRACTORS
    for k in range(preset.distractors):
        sprite = make_object(names[int(rng.integers(len(names)))], rng)
        for _ in range(30):  # rejection sampling of a free spot
            c = np.array([rng.uniform(-0.4, 0.4), rng.uniform(0.0, 0.45), 0.0])
            if all(np.linalg.norm(c[:2] - a[:2]) > r for a, r in avoid):
                break
        if varied and sprite.noun == "cloth" and rng.random() < 0.5:  # the tool lies partly on the towel
            ang = rng.uniform(0, 2 * np.pi)
            c = tool_rest + rng.uniform(0.06, 0.1) * np.array([np.cos(ang), np.sin(ang), 0.0])
        avoid.append((c, 0.09))
        vel = np.zeros(3)
        if k == 0 and preset.slide_speed_mps > 0:
            ang = rng.uniform(0, 2 * np.pi)
            vel = preset.slide_speed_mps * np.array([np.cos(ang), np.sin(ang), 0.0])
        distractors.append((sprite, c, float(rng.uniform(0, np.pi)), vel))

    t_enter = GAP_S
    t_grasp = t_enter + rng.uniform(1.0, 1.3)
    t_lift = t_grasp + 0.12
    t_carry = t_lift + rng.uniform(0.7, 0.9) if with_tool_use else t_lift
    t_touch = t_carry + 0.45 if with_tool_use else t_lift
    t_end = t_touch + 0.6 if with_tool_use else t_lift + 0.7
    skin = (int(rng.integers(90, 140)), int(rng.integers(130, 170)), int(rng.integers(180, 225)))
    wild = None
    if preset.reach_over > 0 or preset.put_down or preset.head_jerks > 0 or varied:
        wild, t_enter, t_grasp, t_lift, t_carry, t_touch, t_end = _wild_script(rng, preset, with_tool_use)
        traj = _with_jerks(rng, traj, preset.head_jerks, t_end)
        if varied:  # darker or lighter skin (BGR, red above green above blue)
            r = rng.uniform(110, 235)
            g = r * rng.uniform(0.62, 0.82)
            skin = (int(g * rng.uniform(0.7, 0.9)), int(g), int(r))
    return Segment(
        preset=preset, tool=tool, with_tool_use=with_tool_use, traj=traj,
        planes=[(pl, tex, np.ones(tex.shape[:2], np.float32)) for pl, tex in planes],
        tool_sprite=tool_sprite, tool_rest=tool_rest, tool_yaw=yaw, target_sprite=target_sprite,
        target_centre=target_centre, target_slide=target_slide, distractors=distractors, skin=skin,
        hand_scale=float(rng.uniform(16, 20)), entry=np.array([rng.uniform(0.62, 0.85) * WIDTH, HEIGHT + 30.0]),
        second_entry=np.array([rng.uniform(0.0, 0.2) * WIDTH, HEIGHT + 30.0]),
        second_hover=np.array([rng.uniform(0.15, 0.35) * WIDTH, rng.uniform(0.6, 0.8) * HEIGHT]),
        light_phase=float(rng.uniform(0, 2 * np.pi)), t_enter=t_enter, t_grasp=t_grasp, t_lift=t_lift,
        t_carry=t_carry, t_touch=t_touch, t_end=t_end, wild=wild,
        use_verb=verb if preset.epic_narrations else None, target_noun=tnoun if preset.epic_narrations else None,
        mug=mug)


def _wild_script(rng: np.random.Generator, preset: Preset, with_tool_use: bool
                 ) -> tuple[WildScript, float, float, float, float, float, float]:
    """The ``wild`` hand script and timing: enter, maybe reach over (and bump), wait, grasp, use, put down."""
    t_enter = GAP_S + rng.uniform(0.3, 0.6)
    reach = bool(rng.random() < preset.reach_over)
    t_over_in = t_enter + rng.uniform(0.4, 0.55)
    t_over_out = t_over_in + rng.uniform(0.1, 0.25)
    t_wait = (t_over_out + rng.uniform(0.3, 0.4)) if reach else t_enter + rng.uniform(0.35, 0.5)
    t_approach = t_wait + rng.uniform(0.4, 0.8)
    t_grasp = t_approach + rng.uniform(0.35, 0.5)
    t_lift = t_grasp + rng.uniform(0.1, 0.25)
    bump = None
    if reach and rng.random() < preset.bump:
        ang = rng.uniform(0, 2 * np.pi)
        bump = (rng.uniform(0.01, 0.025) * np.array([np.cos(ang), np.sin(ang), 0.0]),
                float(np.radians(rng.uniform(4, 12) * rng.choice([-1, 1]))))
    t_carry = t_lift + rng.uniform(0.7, 0.9) if with_tool_use else t_lift
    t_touch = t_carry + 0.45 if with_tool_use else t_lift
    t_end = t_touch + 0.6 if with_tool_use else t_lift + 0.7
    t_use_end = t_place = t_release = place = None
    if preset.put_down and with_tool_use:
        t_use_end = t_end
        t_place = t_use_end + rng.uniform(0.45, 0.6)
        t_release = t_place + 0.05
        t_end = t_release + 0.5
        place = np.array([rng.uniform(-0.08, 0.06), rng.uniform(0.1, 0.2), 0.0])
    script = WildScript(
        reach_over=reach, t_over_in=t_over_in, t_over_out=t_over_out, t_wait=t_wait, t_approach=t_approach,
        bump=bump, t_bump=(t_over_in - 0.1, t_over_in + 0.06), t_use_end=t_use_end, t_place=t_place,
        t_release=t_release, place=place, place_yaw=float(np.radians(rng.uniform(60, 150))),
        shadow=(int(rng.integers(-12, 13)), int(rng.integers(4, 12))), shadow_strength=float(rng.uniform(0.2, 0.4)),
        vignette=float(rng.uniform(0.1, 0.4)), cast=tuple(float(v) for v in rng.uniform(0.88, 1.12, 3)))
    return script, t_enter, t_grasp, t_lift, t_carry, t_touch, t_end


def _with_jerks(rng: np.random.Generator, traj: Trajectory, rate: float, t_end: float) -> Trajectory:
    """``traj`` with sharp head turns (Poisson, ``rate`` per second; 1.5-3 degrees in 0.08-0.15 s, most
    of it turned back 0.3-0.7 s later, as a glance is)."""
    jerks, t = [], float(rng.exponential(1 / rate)) if rate > 0 else t_end
    while t < t_end:
        amp, ang, back = rng.uniform(1.5, 3.0), rng.uniform(0, 2 * np.pi), -rng.uniform(0.6, 1.0)
        dp, dt = float(amp * np.cos(ang)), float(amp * np.sin(ang))
        jerks.append((t, float(rng.uniform(0.08, 0.15)), dp, dt))
        jerks.append((t + float(rng.uniform(0.3, 0.7)), float(rng.uniform(0.1, 0.2)), back * dp, back * dt))
        t += float(rng.exponential(1 / rate))
    return replace(traj, jerks=tuple(jerks))
