"""Difficulty knobs of the synthetic generator, and the named presets."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace


@dataclass(frozen=True)
class Preset:
    """Every knob that makes a synthetic clip harder; units are given per field."""

    name: str
    # Detections: Gaussian jitter of box corners (px at 456x256), probability that a hand / object
    # detection is missing in a frame, probability that a hand's contact state is wrong in a frame
    # within ``flicker_frames`` of the contact frame.
    det_jitter_px: float = 1.0
    # Frame-to-frame correlation of the tool's and the target's box jitter (an AR(1) series of the
    # same spread): a detector sees nearly the same image in consecutive frames, so its boxes do not
    # jitter independently (0: independent, each frame drawn on its own).
    jitter_correlation: float = 0.0
    hand_dropout: float = 0.0
    object_dropout: float = 0.0
    state_flicker: float = 0.0
    flicker_frames: int = 6
    # Image degradations: motion blur length per px of camera image motion (0 = none), minimum blur
    # length while moving, relative amplitude of a slow global gain drift, JPEG quality of rgb_frames.
    blur_per_px: float = 0.0
    blur_min_px: float = 0.0
    light_drift: float = 0.0
    jpeg_quality: int = 95
    # Scene: number of distractor objects on the table; camera motion (metres of translation and
    # degrees of rotation amplitude); parallax scale (1 = the default depth spread: raised board,
    # back wall and a raised tray; 0 = everything on the table plane).
    distractors: int = 2
    # Density of printed speckle on the table (1 = feature rich; real worktops are often plainer).
    table_speckle: float = 1.0
    cam_translation_m: float = 0.02
    cam_rotation_deg: float = 1.5
    parallax: float = 1.0
    # Independent motion before contact: speed (m/s) of a distractor sliding across the table and of
    # the target object sliding on its plane during the take approach.
    slide_speed_mps: float = 0.0
    target_slide_mps: float = 0.0
    # Occlusion: arm thickness multiplier and whether a second (idle) hand hovers over the scene.
    arm_scale: float = 1.0
    second_hand: bool = False
    # Test aid: paint a saturated red dot on the table texture (at a known table point).
    table_marker: bool = False
    # --- Real-footage detector and scene effects (all off unless set; ``wild`` sets them). ---
    # Extra hand-dropout probability within ``dropout_frames`` of contact, and per px of motion blur
    # above 2 px (real HOA detectors lose hands in blurred frames); probability of a forced run of
    # 2-4 missed hand frames just before contact.
    contact_dropout: float = 0.0
    dropout_frames: int = 8
    blur_dropout_per_px: float = 0.0
    dropout_run: float = 0.0
    # Probability of a run of 2-4 frames with the wrong contact state just before / after the
    # take and the release (on top of ``state_flicker``); relative Gaussian jitter of box size.
    state_runs: float = 0.0
    box_scale_jitter: float = 0.0
    # Hand script: probability that the hand first reaches over the tool (forearm over it, the hand
    # box clear of it) and waits beside it before the grasp; probability that that reach bumps the
    # tool (moves 1-2.5 cm and turns 4-12 degrees); whether a used tool is put down again.
    reach_over: float = 0.0
    bump: float = 0.0
    put_down: bool = False
    # Sharp head turns per second (1.5-3 degrees in about 0.1 s, mostly turned back: strong motion blur).
    head_jerks: float = 0.0
    # Appearance: varied table / wall styles, colour casts, lighting gradients, tool sizes, thin
    # (3-5 px) handles, mugs and cups taken by the handle, hand shadows; narrations in EPIC's own
    # style (the use names its target only, a put-down after it, unrelated actions in between).
    varied_scenes: bool = False
    epic_narrations: bool = False

    def with_(self, **changes) -> Preset:
        """A copy with some knobs changed (unknown names raise TypeError)."""
        known = {f.name for f in fields(self)}
        bad = sorted(set(changes) - known)
        if bad:
            raise TypeError(f"unknown preset knob(s): {', '.join(bad)}")
        return replace(self, **changes)


PRESETS: dict[str, Preset] = {
    # A single textured plane (table) under a moving camera: the homography step is nearly exact here.
    "planar": Preset(name="planar", parallax=0.0, distractors=2),
    "easy": Preset(name="easy"),
    "hard": Preset(
        name="hard", det_jitter_px=4.0, hand_dropout=0.05, object_dropout=0.08, state_flicker=0.25,
        blur_per_px=3.0, blur_min_px=1.5, light_drift=0.12, jpeg_quality=75, distractors=5, table_speckle=0.2,
        cam_translation_m=0.06, cam_rotation_deg=6.0, parallax=2.0, slide_speed_mps=0.12,
        target_slide_mps=0.04, arm_scale=1.6, second_hand=True),
    # As harsh as real footage: the detector misses, flips and jitters; the forearm lies over the
    # tool while the hand box is clear; tools get bumped; blur, head jerks, varied kitchens.
    "wild": Preset(
        name="wild", det_jitter_px=5.0, hand_dropout=0.06, object_dropout=0.1, state_flicker=0.2,
        blur_per_px=3.0, blur_min_px=1.5, light_drift=0.15, jpeg_quality=70, distractors=5,
        table_speckle=0.3, cam_translation_m=0.05, cam_rotation_deg=4.0, parallax=2.0,
        slide_speed_mps=0.12, target_slide_mps=0.03, arm_scale=1.7, second_hand=True,
        contact_dropout=0.3, blur_dropout_per_px=0.08, dropout_run=0.5, state_runs=0.6,
        box_scale_jitter=0.06, reach_over=0.7, bump=0.7, put_down=True, head_jerks=0.4,
        varied_scenes=True, epic_narrations=True, jitter_correlation=0.6),
}


def get_preset(name: str | Preset) -> Preset:
    """The preset called ``name`` (or ``name`` itself if it is a Preset); ValueError lists the names."""
    if isinstance(name, Preset):
        return name
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown synthetic preset {name!r}; choose one of {', '.join(PRESETS)}") from None
