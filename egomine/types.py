"""Plain data types shared by every package of egomine.

Coordinates follow DESIGN.md: pixels of the source frame, x right, y down, origin at the
centre of the top-left pixel (OpenCV). Boxes are ``(x1, y1, x2, y2)`` in pixels. Frame numbers
are the source's own (EPIC-100: 1-based).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

Box = tuple[float, float, float, float]
Point = tuple[float, float]

# EPIC-KITCHENS-100's rgb_frames are 456 px wide: sizes in pixels that parameters give are at this width.
EPIC_FRAME_WIDTH = 456


def frame_px(size_px: float, width: int) -> float:
    """A size given in pixels of EPIC's 456 px wide frames, in pixels of a frame ``width`` px wide."""
    return size_px * width / float(EPIC_FRAME_WIDTH)


class HandState(IntEnum):
    NO_CONTACT = 0
    SELF_CONTACT = 1
    ANOTHER_PERSON = 2
    PORTABLE_OBJECT = 3
    STATIONARY_OBJECT = 4


class HandSide(IntEnum):
    LEFT = 0
    RIGHT = 1


# Members by value, for decoders that build thousands of detections: a dict lookup instead of the
# enum constructor (a float 3.0 finds 3 too). An unknown value raises KeyError.
HAND_STATES: dict[int, HandState] = {int(s): s for s in HandState}
HAND_SIDES: dict[int, HandSide] = {int(s): s for s in HandSide}


@dataclass(frozen=True)
class HandDetection:
    box: Box
    score: float
    state: HandState
    side: HandSide
    # Vector in pixels from the hand box centre towards the hand's object.
    offset: Point = (0.0, 0.0)


@dataclass(frozen=True)
class ObjectDetection:
    box: Box
    score: float


@dataclass(frozen=True)
class FrameDetections:
    """Hands and objects of one frame, in pixels of the frame the caller asked for."""

    frame: int
    hands: tuple[HandDetection, ...] = ()
    objects: tuple[ObjectDetection, ...] = ()


@dataclass(frozen=True)
class Narration:
    """One narrated action, with its frames already converted by the dataset's frame rule."""

    narration_id: str
    video_id: str
    participant_id: str
    start_frame: int
    stop_frame: int
    start_sec: float
    stop_sec: float
    narration: str
    verb: str
    verb_class: int
    noun: str
    noun_class: int
    all_nouns: tuple[str, ...] = ()
    all_noun_classes: tuple[int, ...] = ()
    # Where the row came from, "path:line", for error messages and QA.
    source: str = ""


@dataclass(frozen=True)
class VideoInfo:
    video_id: str
    width: int
    height: int
    # Native fps of the video file, and the rate F at which frame numbers count (EPIC: 60 or 50).
    fps: float
    frame_rate: float
    num_frames: int | None = None
    extra: dict = field(default_factory=dict, compare=False)


def box_area(b: Box) -> float:
    return max(0.0, b[2] - b[0]) * max(0.0, b[3] - b[1])


def box_intersection(a: Box, b: Box) -> Box | None:
    x1, y1 = max(a[0], b[0]), max(a[1], b[1])
    x2, y2 = min(a[2], b[2]), min(a[3], b[3])
    if x2 <= x1 or y2 <= y1:
        return None
    return (x1, y1, x2, y2)


def box_iou(a: Box, b: Box) -> float:
    inter = box_intersection(a, b)
    if inter is None:
        return 0.0
    ia = box_area(inter)
    return ia / (box_area(a) + box_area(b) - ia)


def box_centre(b: Box) -> Point:
    return ((b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0)
