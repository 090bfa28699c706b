"""Hand-object detections in the 100DOH / EPIC HOA semantics, made from a frame's exact truth plus noise."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from egomine.synth.boxes import box_centre
from egomine.synth.camera import HEIGHT, WIDTH
from egomine.synth.presets import Preset
from egomine.synth.scene import FrameTruth
from egomine.types import (
    Box,
    FrameDetections,
    HandDetection,
    HandSide,
    HandState,
    ObjectDetection,
)


def _jitter(box: Box, rng: np.random.Generator, sigma: float) -> Box:
    """Box corners moved by N(0, sigma) px, kept ordered and inside the frame."""
    b = np.asarray(box, np.float64) + rng.normal(0.0, sigma, 4)
    x1, x2 = np.clip(sorted((b[0], b[2])), 0, WIDTH)
    y1, y2 = np.clip(sorted((b[1], b[3])), 0, HEIGHT)
    return (float(x1), float(y1), float(max(x2, x1 + 1)), float(max(y2, y1 + 1)))


def _shifted(box: Box, offset: np.ndarray) -> Box:
    """Box corners moved by ``offset`` px (x1, y1, x2, y2), kept ordered and inside the frame."""
    b = np.asarray(box, np.float64) + offset
    x1, x2 = np.clip(sorted((b[0], b[2])), 0, WIDTH)
    y1, y2 = np.clip(sorted((b[1], b[3])), 0, HEIGHT)
    return (float(x1), float(y1), float(max(x2, x1 + 1)), float(max(y2, y1 + 1)))


def correlated_jitter(frames: list[int], rng: np.random.Generator, sigma: float, rho: float) -> dict[int, np.ndarray]:
    """Per frame, corner offsets of an AR(1) series with spread ``sigma`` px and correlation ``rho``
    from one frame to the next."""
    out, prev = {}, rng.normal(0.0, sigma, 4)
    for f in frames:
        out[f] = prev
        prev = rho * prev + np.sqrt(1.0 - rho * rho) * rng.normal(0.0, sigma, 4)
    return out


def _rescale(box: Box, rng: np.random.Generator, rel: float) -> Box:
    """Box grown or shrunk about its centre by N(0, rel) per axis (a detector's size error)."""
    cx, cy = box_centre(box)
    sx, sy = np.clip(1.0 + rng.normal(0.0, rel, 2), 0.6, 1.4)
    hw, hh = sx * (box[2] - box[0]) / 2, sy * (box[3] - box[1]) / 2
    return (float(max(0.0, cx - hw)), float(max(0.0, cy - hh)), float(min(WIDTH, cx + hw)),
            float(min(HEIGHT, cy + hh)))


@dataclass(frozen=True)
class DetectionScript:
    """Per-interaction detector errors drawn once: frames whose hand is missed, frames whose state is
    wrong, and the frame the tool is released (the state is NO_CONTACT again from there)."""

    missed: frozenset[int] = frozenset()
    flipped: frozenset[int] = frozenset()
    release_frame: int | None = None
    # Correlated corner offsets per frame of the tool's and the target's boxes (``correlated_jitter``;
    # empty: each frame's jitter drawn on its own).
    tool_jitter: dict = field(default_factory=dict)
    target_jitter: dict = field(default_factory=dict)


def detection_script(p: Preset, rng: np.random.Generator, contact: int, release: int | None,
                     frames: list[int] | None = None) -> DetectionScript:
    """Runs of missed hands just before contact and of wrong states around take and release, and
    with ``p.jitter_correlation`` the tool's and the target's correlated box jitter over ``frames``."""
    missed: set[int] = set()
    flipped: set[int] = set()
    if rng.random() < p.dropout_run:
        end = contact - int(rng.integers(0, 3))
        missed.update(range(end - int(rng.integers(2, 5)), end + 1))
    for event in (contact, release):
        if event is None:
            continue
        if rng.random() < p.state_runs:  # the state changes early ...
            flipped.update(range(event - int(rng.integers(2, 5)), event))
        if rng.random() < p.state_runs / 2:  # ... or late
            flipped.update(range(event, event + int(rng.integers(2, 4))))
    tool_jitter, target_jitter = {}, {}
    if p.jitter_correlation > 0 and frames:
        tool_jitter = correlated_jitter(frames, rng, p.det_jitter_px, p.jitter_correlation)
        target_jitter = correlated_jitter(frames, rng, p.det_jitter_px, p.jitter_correlation)
    return DetectionScript(frozenset(missed), frozenset(flipped), release, tool_jitter, target_jitter)


def frame_detections(t: FrameTruth, contact_frame: int, p: Preset, rng: np.random.Generator,
                     frame: int, script: DetectionScript | None = None) -> FrameDetections:
    """Detections of one frame: the active right hand (NO_CONTACT before ``contact_frame``, then
    PORTABLE_OBJECT with its offset towards the tool box, NO_CONTACT again from the script's release
    frame), an idle left hand, and object boxes for the tool, the target and the distractors."""
    script = script or DetectionScript()
    u = rng.random(8)  # dropout, score and flicker draws of this frame
    hands: list[HandDetection] = []
    objects: list[ObjectDetection] = []
    tool_det = None
    if t.tool_box is not None and u[0] >= p.object_dropout:
        box = (_shifted(t.tool_box, script.tool_jitter[frame]) if frame in script.tool_jitter
               else _jitter(t.tool_box, rng, p.det_jitter_px))
        tool_det = ObjectDetection(box, float(0.85 + 0.14 * u[1]))
        objects.append(tool_det)
    if t.target_box is not None and u[2] >= p.object_dropout:
        box = (_shifted(t.target_box, script.target_jitter[frame]) if frame in script.target_jitter
               else _jitter(t.target_box, rng, p.det_jitter_px))
        objects.append(ObjectDetection(box, float(0.7 + 0.25 * u[3])))
    for b in t.distractor_boxes:
        objects.append(ObjectDetection(_jitter(b, rng, p.det_jitter_px), float(rng.uniform(0.55, 0.95))))
    drop = p.hand_dropout
    if p.contact_dropout > 0 and abs(frame - contact_frame) <= p.dropout_frames:
        drop += p.contact_dropout
    drop += p.blur_dropout_per_px * max(0.0, t.blur_px - 2.0)
    if t.hand_box is not None and u[4] >= drop and frame not in script.missed:
        box = _jitter(t.hand_box, rng, p.det_jitter_px)
        if p.box_scale_jitter > 0:
            box = _rescale(box, rng, p.box_scale_jitter)
        release = script.release_frame
        in_contact = frame >= contact_frame and (release is None or frame < release)
        near = abs(frame - contact_frame) if release is None else min(abs(frame - contact_frame),
                                                                     abs(frame - release))
        if near <= p.flicker_frames and u[5] < p.state_flicker:
            in_contact = not in_contact
        if frame in script.flipped:
            in_contact = not in_contact
        if in_contact:
            target = box_centre(tool_det.box) if tool_det is not None else box_centre(t.tool_box or box)
            c = box_centre(box)
            offset = (target[0] - c[0], target[1] - c[1])
        else:
            offset = tuple(float(v) for v in rng.normal(0.0, 3.0, 2))
        state = HandState.PORTABLE_OBJECT if in_contact else HandState.NO_CONTACT
        hands.append(HandDetection(box, float(0.9 + 0.09 * u[6]), state, HandSide.RIGHT, offset))
    if t.second_hand_box is not None and u[7] >= p.hand_dropout:
        hands.append(HandDetection(_jitter(t.second_hand_box, rng, p.det_jitter_px),
                                   float(rng.uniform(0.8, 0.99)), HandState.NO_CONTACT, HandSide.LEFT,
                                   tuple(float(v) for v in rng.normal(0.0, 3.0, 2))))
    return FrameDetections(frame=frame, hands=tuple(hands), objects=tuple(objects))
