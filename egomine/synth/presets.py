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
}


def get_preset(name: str | Preset) -> Preset:
    """The preset called ``name`` (or ``name`` itself if it is a Preset); ValueError lists the names."""
    if isinstance(name, Preset):
        return name
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown synthetic preset {name!r}; choose one of {', '.join(PRESETS)}") from None
