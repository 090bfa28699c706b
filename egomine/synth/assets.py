"""Procedural textures and flat object sprites (tools with part labels, targets, distractors).

A sprite is drawn top-down at ``SPRITE_M_PER_PX`` metres per texture pixel with a label map:
0 outside, 1 graspable part, 2 functional part, 3 body of a non-tool object. A tool's texture x
axis runs from its graspable end (left) to its functional end (right).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np

SPRITE_M_PER_PX = 0.002
GRASP, FUNCTIONAL, BODY = 1, 2, 3

# Tool noun -> functional affordance name (the graspable one is always "grasp").
TOOL_AFFORDANCE = {"knife": "cut", "spoon": "scoop", "spatula": "support", "fork": "stick", "cup": "contain"}


@dataclass(frozen=True)
class Sprite:
    noun: str
    bgr: np.ndarray  # (h, w, 3) uint8
    label: np.ndarray  # (h, w) uint8
    grasp_px: tuple[float, float]  # texture point the hand holds
    func_px: tuple[float, float]  # texture point that touches the target

    @cached_property
    def alpha(self) -> np.ndarray:
        """Float coverage of the sprite (1 inside, 0 outside), for compositing."""
        return (self.label > 0).astype(np.float32)

    @property
    def size(self) -> tuple[int, int]:
        return self.bgr.shape[1], self.bgr.shape[0]


def _rand_colour(rng: np.random.Generator, lo: int = 30, hi: int = 230) -> tuple[int, int, int]:
    return tuple(int(v) for v in rng.integers(lo, hi, 3))


def _shade(bgr: np.ndarray, rng: np.random.Generator, amount: float) -> np.ndarray:
    """Low-frequency brightness variation plus fine grain, so surfaces are not flat colour."""
    h, w = bgr.shape[:2]
    low = cv2.resize(rng.normal(0, 1, (max(2, h // 16), max(2, w // 16))).astype(np.float32), (w, h))
    fine = rng.normal(0, 0.35, (h, w)).astype(np.float32)
    out = bgr.astype(np.float32) * (1 + amount * (low + fine))[..., None]
    return np.clip(out, 0, 255).astype(np.uint8)


def table_texture(rng: np.random.Generator, w: int, h: int, speckle: float = 1.0) -> np.ndarray:
    """Wood-like table with printed blobs and strokes (``speckle`` scales their density) and two plain placemats."""
    base = np.array(_rand_colour(rng, 70, 190), np.float32)
    x = np.arange(w, dtype=np.float32)[None, :]
    y = np.arange(h, dtype=np.float32)[:, None]
    grain = np.sin(y * rng.uniform(0.15, 0.3) + 3 * np.sin(x * 0.01 + rng.uniform(0, 6)))
    img = base[None, None, :] * (0.85 + 0.12 * grain)[..., None]
    img = np.clip(img + rng.normal(0, 14, (h, w, 1)), 0, 255).astype(np.uint8)
    for _ in range(int(speckle * w * h / 900)):  # printed pattern: small blobs and strokes of random colour
        c = (int(rng.integers(0, w)), int(rng.integers(0, h)))
        col = _rand_colour(rng, 0, 255)
        if rng.random() < 0.6:
            cv2.circle(img, c, int(rng.integers(1, 5)), col, -1, cv2.LINE_AA)
        else:
            d = rng.integers(-8, 9, 2)
            cv2.line(img, c, (c[0] + int(d[0]), c[1] + int(d[1])), col, 1, cv2.LINE_AA)
    for _ in range(2):  # textureless placemats
        x0, y0 = int(rng.integers(0, w - 80)), int(rng.integers(0, h - 60))
        cv2.rectangle(img, (x0, y0), (x0 + int(rng.integers(50, 90)), y0 + int(rng.integers(40, 70))),
                      _rand_colour(rng, 90, 220), -1)
    return img


def wall_texture(rng: np.random.Generator, w: int, h: int) -> np.ndarray:
    """Mostly plain painted wall (textureless) with a tiled splashback strip and a poster."""
    img = np.full((h, w, 3), _rand_colour(rng, 150, 235), np.uint8)
    img = _shade(img, rng, 0.03)
    tile = int(rng.integers(14, 22))
    y1 = h - int(h * rng.uniform(0.1, 0.16))
    tc = np.array(_rand_colour(rng, 80, 220))
    for ty in range(y1, h, tile):
        for tx in range(0, w, tile):
            jitter = rng.integers(-18, 19, 3)
            cv2.rectangle(img, (tx + 1, ty + 1), (tx + tile - 2, ty + tile - 2),
                          tuple(int(v) for v in np.clip(tc + jitter, 0, 255)), -1)
    px, py = int(rng.integers(10, w - 90)), int(rng.integers(max(5, y1 - 110), max(6, y1 - 70)))
    poster = rng.integers(0, 255, (8, 10, 3), dtype=np.uint8)
    img[py:py + 64, px:px + 80] = cv2.resize(poster, (80, 64), interpolation=cv2.INTER_NEAREST)
    return img


def board_texture(rng: np.random.Generator, w: int, h: int) -> np.ndarray:
    """Chopping board: light wood with knife scratches."""
    img = np.full((h, w, 3), _rand_colour(rng, 120, 210), np.uint8)
    img = _shade(img, rng, 0.06)
    for _ in range(w * h // 300):
        p = rng.integers(0, [w, h])
        d = rng.integers(-10, 11, 2)
        cv2.line(img, tuple(int(v) for v in p), tuple(int(v) for v in p + d), (60, 70, 90), 1, cv2.LINE_AA)
    return img


def _canvas(w: int, h: int) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros((h, w, 3), np.uint8), np.zeros((h, w), np.uint8)


def _fill(bgr, label, draw, colour, lab) -> None:
    """Draw a filled shape into a mask, then paint colour and label through it."""
    m = np.zeros(label.shape, np.uint8)
    draw(m)
    bgr[m > 0] = colour
    label[m > 0] = lab


def make_tool(noun: str, rng: np.random.Generator) -> Sprite:
    """A tool sprite: distinct shape and appearance for the graspable and the functional part."""
    handle = _rand_colour(rng, 20, 200)
    metal = tuple(int(v) for v in rng.integers(150, 200) + rng.integers(-10, 11, 3))
    if noun == "knife":
        bgr, lab = _canvas(128, 20)
        _fill(bgr, lab, lambda m: cv2.rectangle(m, (2, 4), (52, 15), 255, -1), handle, GRASP)
        blade = np.array([[53, 3], [110, 3], [126, 9], [112, 16], [53, 16]], np.int32)
        _fill(bgr, lab, lambda m: cv2.fillPoly(m, [blade], 255), metal, FUNCTIONAL)
        cv2.line(bgr, (55, 15), (112, 15), (240, 240, 240), 1)
        for x in (14, 30, 44):
            cv2.circle(bgr, (x, 9), 2, (210, 210, 210), -1)
        grasp, func = (27.0, 9.5), (100.0, 10.0)
    elif noun == "spoon":
        bgr, lab = _canvas(110, 26)
        _fill(bgr, lab, lambda m: cv2.rectangle(m, (2, 10), (74, 15), 255, -1), handle, GRASP)
        _fill(bgr, lab, lambda m: cv2.ellipse(m, (91, 13), (17, 11), 0, 0, 360, 255, -1), metal, FUNCTIONAL)
        cv2.ellipse(bgr, (93, 13), (10, 6), 0, 0, 360, tuple(min(255, c + 40) for c in metal), -1)
        grasp, func = (30.0, 12.5), (91.0, 13.0)
    elif noun == "spatula":
        bgr, lab = _canvas(116, 40)
        _fill(bgr, lab, lambda m: cv2.rectangle(m, (2, 16), (64, 24), 255, -1), handle, GRASP)
        head = _rand_colour(rng, 20, 120)
        _fill(bgr, lab, lambda m: cv2.rectangle(m, (65, 3), (113, 36), 255, -1), head, FUNCTIONAL)
        for y in (10, 17, 24, 31):
            cv2.line(bgr, (72, y), (106, y), tuple(min(255, c + 70) for c in head), 2)
        grasp, func = (30.0, 20.0), (100.0, 20.0)
    elif noun == "fork":
        bgr, lab = _canvas(104, 24)
        _fill(bgr, lab, lambda m: cv2.rectangle(m, (2, 9), (62, 15), 255, -1), handle, GRASP)

        def tines(m):
            cv2.rectangle(m, (63, 4), (74, 19), 255, -1)
            for y in (4, 9, 14, 18):
                cv2.rectangle(m, (74, y), (100, y + 1), 255, -1)
        _fill(bgr, lab, tines, metal, FUNCTIONAL)
        grasp, func = (28.0, 12.0), (88.0, 11.5)
    elif noun == "cup":
        bgr, lab = _canvas(84, 52)
        _fill(bgr, lab, lambda m: cv2.ellipse(m, (17, 26), (13, 8), 0, 0, 360, 255, 5), handle, GRASP)
        body = _rand_colour(rng, 60, 240)
        _fill(bgr, lab, lambda m: cv2.circle(m, (57, 26), 24, 255, -1), body, FUNCTIONAL)
        cv2.circle(bgr, (57, 26), 20, tuple(int(c * 0.55) for c in body), -1)
        cv2.circle(bgr, (57, 26), 24, tuple(int(c * 0.8) for c in body), 2)
        grasp, func = (9.0, 26.0), (57.0, 26.0)
    else:
        raise ValueError(f"no synthetic tool called {noun!r}; known: {', '.join(TOOL_AFFORDANCE)}")
    return Sprite(noun, _shade(bgr, rng, 0.05), lab, grasp, func)


def make_object(noun: str, rng: np.random.Generator) -> Sprite:
    """A non-tool object (target or distractor), labelled BODY; its anchor points are its centre."""
    if noun == "bread":
        bgr, lab = _canvas(90, 56)
        _fill(bgr, lab, lambda m: cv2.ellipse(m, (45, 28), (43, 26), 0, 0, 360, 255, -1), (60, 120, 180), BODY)
        for x in range(15, 80, 12):
            cv2.line(bgr, (x, 10), (x + 6, 46), (40, 80, 130), 2, cv2.LINE_AA)
    elif noun in ("food", "meat", "onion", "water"):
        # A container seen from above holding the named content (the target is the content).
        bgr, lab = _canvas(84, 84)
        rim = (40, 40, 40) if noun in ("onion", "water") else _rand_colour(rng, 120, 240)
        _fill(bgr, lab, lambda m: cv2.circle(m, (42, 42), 41, 255, -1), rim, BODY)
        content = {"food": (90, 170, 220), "meat": (70, 70, 160), "onion": (200, 220, 230),
                   "water": (150, 90, 40)}[noun]
        cv2.circle(bgr, (42, 42), 33, content, -1)
        for _ in range(40 if noun != "water" else 0):
            p = tuple(int(v) for v in 42 + rng.integers(-26, 27, 2))
            cv2.circle(bgr, p, int(rng.integers(1, 4)), tuple(int(c * 0.7) for c in content), -1)
    elif noun == "plate":
        bgr, lab = _canvas(80, 80)
        _fill(bgr, lab, lambda m: cv2.circle(m, (40, 40), 39, 255, -1), (235, 235, 235), BODY)
        cv2.circle(bgr, (40, 40), 28, (215, 215, 220), 2)
    elif noun == "sponge":
        bgr, lab = _canvas(50, 30)
        _fill(bgr, lab, lambda m: cv2.rectangle(m, (1, 1), (48, 28), 255, -1), (60, 200, 220), BODY)
        bgr[15:, :] = np.where(lab[15:, :, None] > 0, np.array([40, 140, 60], np.uint8), bgr[15:, :])
    elif noun == "container":
        bgr, lab = _canvas(64, 48)
        _fill(bgr, lab, lambda m: cv2.rectangle(m, (1, 1), (62, 46), 255, -1), _rand_colour(rng), BODY)
        cv2.putText(bgr, "OAT", (6, 32), cv2.FONT_HERSHEY_SIMPLEX, 0.6, _rand_colour(rng), 2)
    elif noun == "bowl":
        r = int(rng.integers(26, 38))
        bgr, lab = _canvas(2 * r + 2, 2 * r + 2)
        col = _rand_colour(rng, 60, 240)
        _fill(bgr, lab, lambda m: cv2.circle(m, (r, r), r, 255, -1), col, BODY)
        cv2.circle(bgr, (r, r), r - 4, tuple(int(c * 0.75) for c in col), -1)
        cv2.circle(bgr, (r + 3, r - 3), r // 3, tuple(min(255, int(c * 1.1)) for c in col), -1)  # a highlight
    elif noun == "cloth":  # a tea towel: large, soft, folded, striped or plain
        w, h = int(rng.integers(90, 140)), int(rng.integers(60, 100))
        bgr, lab = _canvas(w, h)
        col = np.array(_rand_colour(rng, 60, 235), np.float32)
        pts = np.array([[2, int(rng.integers(2, 12))], [w - 3, 2], [w - int(rng.integers(3, 15)), h - 3],
                        [int(rng.integers(2, 12)), h - 3]], np.int32)
        _fill(bgr, lab, lambda m: cv2.fillPoly(m, [pts], 255), tuple(int(c) for c in col), BODY)
        if rng.random() < 0.5:
            stripe = tuple(int(c * 0.6) for c in col)
            for y in range(8, h, int(rng.integers(10, 20))):
                bgr[y:y + 3][lab[y:y + 3] > 0] = stripe
        folds = cv2.GaussianBlur(rng.normal(0, 1, (h, w)).astype(np.float32), (0, 0), 6) * 6
        bgr = np.clip(bgr * (1 + 0.25 * folds[..., None]), 0, 255).astype(np.uint8)
    elif noun == "peel":  # scraps of vegetable peel
        bgr, lab = _canvas(40, 30)
        col = ((60, 150, 200), (40, 110, 60), (150, 200, 230))[int(rng.integers(3))]
        for _ in range(int(rng.integers(2, 5))):
            c = (int(rng.integers(6, 34)), int(rng.integers(6, 24)))
            _fill(bgr, lab, lambda m, c=c: cv2.ellipse(m, c, (int(rng.integers(3, 8)), int(rng.integers(2, 4))),
                                                       float(rng.uniform(0, 180)), 0, 360, 255, -1), col, BODY)
    else:
        raise ValueError(f"no synthetic object called {noun!r}")
    return Sprite(noun, _shade(bgr, rng, 0.05), lab, (bgr.shape[1] / 2, bgr.shape[0] / 2),
                  (bgr.shape[1] / 2, bgr.shape[0] / 2))


DISTRACTORS = ("plate", "sponge", "container")
WILD_DISTRACTORS = ("plate", "sponge", "container", "bowl", "cloth", "peel", "peel")


# ---------------------------------------------------------------- the `wild` preset's assets
# Sizes vary per sprite, handles are 4-5 sprite px (3.5-5 px in the image at the table's distance),
# colours are unconstrained (a handle may match the worktop), and cups and mugs have thin loops.


def _bar(m: np.ndarray, x0: float, x1: float, yc: float, width: float) -> None:
    """A horizontal bar ``width`` px wide (sub-pixel edges) from x0 to x1."""
    q, e = 16.0, (width - 1) / 2  # the fill includes pixels on the edges: edges 1 px closer
    pts = np.array([[x0, yc - e], [x1, yc - e], [x1, yc + e], [x0, yc + e]]) * q
    cv2.fillPoly(m, [np.round(pts).astype(np.int32)], 255, cv2.LINE_8, 4)


def _loop(m: np.ndarray, c: tuple[int, int], axes: tuple[float, float], width: float) -> None:
    """An elliptic ring (a cup's handle) of outer half-axes ``axes`` and ``width`` px (sub-pixel)."""
    q = 16
    ring = np.zeros_like(m)
    cq = (c[0] * q, c[1] * q)
    cv2.ellipse(ring, cq, (int(axes[0] * q), int(axes[1] * q)), 0, 0, 360, 255, -1, cv2.LINE_8, 4)
    cv2.ellipse(ring, cq, (int((axes[0] - width) * q), int((axes[1] - width) * q)), 0, 0, 360, 0, -1, cv2.LINE_8, 4)
    m |= ring


def make_wild_tool(noun: str, rng: np.random.Generator, mug: bool = False, handle_px: float = 4.0) -> Sprite:
    """A ``wild`` tool sprite: sizes scaled by 0.8-1.25, handles (and cup loops) ``handle_px`` sprite
    px wide (rounded), free colours; ``mug`` for a mug-style cup."""
    k = float(rng.uniform(0.8, 1.25))
    hw = float(handle_px)  # handle width in sprite px
    handle = _rand_colour(rng, 10, 245)
    metal = tuple(int(v) for v in rng.integers(120, 215) + rng.integers(-15, 16, 3))
    if noun in ("knife", "spoon", "spatula", "fork"):
        hl = {"knife": 50, "spoon": 62, "spatula": 58, "fork": 56}[noun] * k
        fl = {"knife": 62, "spoon": 30, "spatula": 44, "fork": 34}[noun] * k
        fh = {"knife": float(rng.uniform(11, 16)), "spoon": float(rng.uniform(16, 22)),
              "spatula": float(rng.uniform(26, 36)), "fork": float(rng.uniform(13, 17))}[noun]
        w, h = int(hl + fl + 8), int(max(fh, hw) + 8)
        yc = (h - 1) / 2
        bgr, lab = _canvas(w, h)
        x_f = 2 + hl  # where the functional part starts
        _fill(bgr, lab, lambda m: _bar(m, 2, x_f - 1, yc, hw), handle, GRASP)
        if noun == "knife":
            blade = np.array([[x_f, yc - fh / 2], [x_f + fl * 0.85, yc - fh / 2], [x_f + fl, yc + 1],
                              [x_f + fl * 0.8, yc + fh / 2], [x_f, yc + fh / 2]])
            _fill(bgr, lab, lambda m: cv2.fillPoly(m, [np.round(blade).astype(np.int32)], 255), metal, FUNCTIONAL)
            cv2.line(bgr, (int(x_f + 2), int(yc + fh / 2 - 1)), (int(x_f + fl * 0.8), int(yc + fh / 2 - 1)),
                     (235, 235, 235), 1)
        elif noun == "spoon":
            c = (int(round(x_f + fl / 2)), int(round(yc)))
            _fill(bgr, lab, lambda m: cv2.ellipse(m, c, (int(fl / 2), int(fh / 2)), 0, 0, 360, 255, -1),
                  metal, FUNCTIONAL)
            cv2.ellipse(bgr, (c[0] + 2, c[1]), (int(fl / 3), int(fh / 4)), 0, 0, 360,
                        tuple(min(255, v + 35) for v in metal), -1)
        elif noun == "spatula":
            head = _rand_colour(rng, 15, 200)
            _fill(bgr, lab, lambda m: cv2.rectangle(m, (int(x_f), int(yc - fh / 2)), (int(x_f + fl), int(yc + fh / 2)),
                                                    255, -1), head, FUNCTIONAL)
            for y in np.linspace(yc - fh / 3, yc + fh / 3, 4):
                cv2.line(bgr, (int(x_f + 6), int(y)), (int(x_f + fl - 5), int(y)),
                         tuple(min(255, v + 60) for v in head), 2)
        else:  # fork: a neck and 4 tines of 2 px with 2-3 px gaps
            def tines(m: np.ndarray) -> None:
                cv2.rectangle(m, (int(x_f), int(yc - fh / 2)), (int(x_f + 10 * k), int(yc + fh / 2)), 255, -1)
                for y in np.linspace(yc - fh / 2, yc + fh / 2 - 2, 4):
                    cv2.rectangle(m, (int(x_f + 10 * k), int(round(y))), (int(x_f + fl), int(round(y)) + 1), 255, -1)
            _fill(bgr, lab, tines, metal, FUNCTIONAL)
        grasp, func = (2 + hl * 0.45, yc), (x_f + fl * (0.55 if noun != "fork" else 0.6), yc)
    elif noun == "cup":
        r = float(rng.uniform(18, 26) * (1.1 if mug else 1.0))
        ring = (float(rng.uniform(7, 10)), float(rng.uniform(9, 12)))  # outer half-sizes of the handle loop
        loop = hw  # loop thickness (sprite px)
        w, h = int(2 * r + 2 * ring[0] + 8), int(2 * r + 8)
        yc = (h - 1) / 2
        body_c = (int(round(w - r - 4)), int(round(yc)))
        hc = (int(round(body_c[0] - r - ring[0] + 4)), body_c[1])
        bgr, lab = _canvas(w, h)
        body = _rand_colour(rng, 40, 245)
        _fill(bgr, lab, lambda m: _loop(m, hc, ring, loop), body, GRASP)
        _fill(bgr, lab, lambda m: cv2.circle(m, body_c, int(r), 255, -1), body, FUNCTIONAL)
        inside = (40, 50, 70) if mug and rng.random() < 0.5 else tuple(int(c * 0.6) for c in body)
        cv2.circle(bgr, body_c, int(r) - 4, inside, -1)
        cv2.circle(bgr, body_c, int(r) - 4, tuple(int(c * 0.8) for c in body), 1)
        grasp, func = (hc[0] - ring[0] + loop / 2, float(hc[1])), (float(body_c[0]), float(body_c[1]))
    else:
        raise ValueError(f"no synthetic tool called {noun!r}; known: {', '.join(TOOL_AFFORDANCE)}")
    return Sprite(noun, _shade(bgr, rng, 0.06), lab, grasp, func)


def _lighting(rng: np.random.Generator, w: int, h: int) -> np.ndarray:
    """A static light field over a texture: a broad gradient and one soft bright patch (a window)."""
    x = np.linspace(-1, 1, w, dtype=np.float32)[None, :]
    y = np.linspace(-1, 1, h, dtype=np.float32)[:, None]
    a = rng.uniform(0, 2 * np.pi)
    light = 1.0 + float(rng.uniform(0.1, 0.3)) * (np.cos(a) * x + np.sin(a) * y)
    cx, cy, s = rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(0.2, 0.5)
    light = light + float(rng.uniform(0.1, 0.35)) * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * s * s))
    return light


# Worktop colours (BGR) of real kitchens: oak, walnut, beech, white and grey laminate, granite, slate, beige.
WORKTOP_COLOURS = ((80, 130, 180), (45, 70, 100), (120, 170, 210), (225, 228, 230), (160, 160, 155),
                   (60, 62, 65), (95, 100, 105), (170, 200, 215))
CRUMB_COLOURS = ((60, 110, 170), (230, 235, 240), (40, 120, 60), (30, 40, 60), (90, 170, 220))


def _worktop_colour(rng: np.random.Generator) -> np.ndarray:
    c = np.array(WORKTOP_COLOURS[int(rng.integers(len(WORKTOP_COLOURS)))], np.float32)
    return np.clip(c * rng.uniform(0.85, 1.15) + rng.normal(0, 6, 3), 0, 255)


def wild_table_texture(rng: np.random.Generator, w: int, h: int) -> np.ndarray:
    """A worktop in one of four styles (wood, tiles, stone, plain laminate) in real worktop colours,
    with crumbs, stains and a static light field."""
    style = int(rng.integers(4))
    base = _worktop_colour(rng)
    if style == 0:
        x = np.arange(w, dtype=np.float32)[None, :]
        y = np.arange(h, dtype=np.float32)[:, None]
        grain = np.sin(y * rng.uniform(0.1, 0.3) + 3 * np.sin(x * 0.01 + rng.uniform(0, 6)))
        img = base[None, None, :] * (0.85 + 0.12 * grain)[..., None]
        img = np.clip(img + rng.normal(0, 8, (h, w, 1)), 0, 255).astype(np.uint8)
    elif style == 1:
        img = np.zeros((h, w, 3), np.uint8)
        t = int(rng.integers(16, 40))
        grout = tuple(int(v) for v in rng.integers(150, 235) + rng.integers(-8, 9, 3))
        img[:] = grout
        for ty in range(0, h, t):
            for tx in range(0, w, t):
                c = np.clip(base + rng.normal(0, 8, 3), 0, 255)
                cv2.rectangle(img, (tx + 1, ty + 1), (tx + t - 2, ty + t - 2), tuple(int(v) for v in c), -1)
        img = _shade(img, rng, 0.03)
    elif style == 2:
        low = cv2.resize(rng.normal(0, 1, (h // 40 + 2, w // 40 + 2)).astype(np.float32), (w, h))
        veins = np.abs(np.sin(3 * low + rng.uniform(0, 6)))
        img = np.clip(base[None, None] * (0.8 + 0.25 * veins[..., None]) + rng.normal(0, 5, (h, w, 1)), 0, 255)
        img = img.astype(np.uint8)
    else:
        img = np.clip(base[None, None] + rng.normal(0, 4, (h, w, 1)), 0, 255).astype(np.uint8)
    for _ in range(int(rng.integers(40, 160))):  # crumbs
        c = (int(rng.integers(0, w)), int(rng.integers(0, h)))
        col = np.array(CRUMB_COLOURS[int(rng.integers(len(CRUMB_COLOURS)))]) + rng.integers(-20, 21, 3)
        cv2.circle(img, c, int(rng.integers(1, 3)), tuple(int(v) for v in np.clip(col, 0, 255)), -1)
    for _ in range(int(rng.integers(0, 4))):  # stains: soft darker blobs
        m = np.zeros((h, w), np.float32)
        cv2.ellipse(m, (int(rng.integers(0, w)), int(rng.integers(0, h))),
                    (int(rng.integers(10, 40)), int(rng.integers(6, 25))), float(rng.uniform(0, 180)), 0, 360, 1.0, -1)
        m = cv2.GaussianBlur(m, (0, 0), 4)
        img = (img * (1 - 0.25 * m[..., None])).astype(np.uint8)
    return np.clip(img * _lighting(rng, w, h)[..., None], 0, 255).astype(np.uint8)


def wild_wall_texture(rng: np.random.Generator, w: int, h: int) -> np.ndarray:
    """Back wall: paint, splashback tiles, and cupboard doors or a bright window, under a light field."""
    img = wall_texture(rng, w, h)
    grey = img.mean(axis=2, keepdims=True)
    img = np.clip(grey + 0.45 * (img - grey), 0, 255).astype(np.uint8)  # real paint and tiles are muted
    if rng.random() < 0.6:  # cupboard doors with handles
        col = _rand_colour(rng, 60, 240)
        dw = int(rng.integers(70, 120))
        for x0 in range(int(rng.integers(0, 40)), w - 20, dw):
            cv2.rectangle(img, (x0 + 2, 2), (x0 + dw - 3, int(h * 0.45)), col, -1)
            cv2.rectangle(img, (x0 + 2, 2), (x0 + dw - 3, int(h * 0.45)), tuple(int(c * 0.7) for c in col), 2)
            cv2.line(img, (x0 + dw - 14, int(h * 0.3)), (x0 + dw - 14, int(h * 0.42)), (90, 90, 90), 3)
    else:  # a window: bright, nearly saturated
        x0 = int(rng.integers(0, w - 150))
        cv2.rectangle(img, (x0, 5), (x0 + 140, int(h * 0.5)), (245, 248, 250), -1)
        cv2.line(img, (x0 + 70, 5), (x0 + 70, int(h * 0.5)), (120, 120, 120), 3)
    return np.clip(img * _lighting(rng, w, h)[..., None], 0, 255).astype(np.uint8)
