"""Ground truth of a synthetic interaction: stored as one JSON plus PNG label maps, read back lazily.

Layout: ``ground_truth/<take_narration_id>.json`` and ``ground_truth/<take_narration_id>/``
holding ``take_<frame>.png`` (tool label map at each valid take pre-contact frame) and
``use_<frame>.png`` (visible tool label map at each valid tool-use pre-contact frame), and for the
take window (every frame from the segment start to the lift) ``full_<frame>.png`` (the whole tool's
label map, parts hidden under a hand or arm included, where the tool is in the image) with
``window.json`` (which of those frames are clean views, where a forearm covers the tool, blur per
frame, the release frame, whether the tool was bumped). Label values: 0 background, 1 graspable
part, 2 functional part. Ground truth written before the window files existed still loads; its
window queries fall back to the valid pre-contact frames.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from egomine.errors import InputError
from egomine.synth.assets import FUNCTIONAL, GRASP
from egomine.synth.camera import K, Plane, Pose, relative_homography
from egomine.types import Box

GT_DIR = "ground_truth"


@dataclass
class InteractionTruth:
    """Exact truth of one take interaction and its (optional) following tool use.

    Frames are 1-based video frame numbers. ``contact_frame`` is the first frame where the
    rendered hand (palm and fingers, not the arm) overlaps the tool's mask. ``precontact_frames``
    are the frames f with ``contact_frame - window <= f < contact_frame`` (window = 0.5 s at the
    video's rate F, ``precontact_window``) in which the whole tool lies inside the image, no pixel of
    it is covered by a hand or an arm, and the hand mask dilated by 2 px does not touch it; the tool
    still rests on the table there. ``use_contact_frame`` is the first frame after the lift where the
    visible functional part overlaps the target's mask; ``use_precontact_frames`` are frames within the
    same window before it in which the tool is held, the GT tool and target boxes have IoU < 0.3, and
    the whole functional part is inside the image and uncovered.
    """

    take_narration_id: str
    tooluse_narration_id: str | None
    video_id: str
    participant_id: str
    tool: str
    functional_affordance: str
    contact_frame: int
    precontact_frames: list[int]
    precontact_window: int
    first_frame: int  # first and last frame of the interaction's segment
    last_frame: int
    use_contact_frame: int | None = None
    use_precontact_frames: list[int] = field(default_factory=list)
    planes: dict[str, dict] = field(default_factory=dict)  # name -> origin, e1, e2, m_per_px
    cameras: dict[int, list[float]] = field(default_factory=dict)  # frame -> R (9) + C (3)
    tool_boxes: dict[int, Box] = field(default_factory=dict)
    hand_boxes: dict[int, Box] = field(default_factory=dict)
    target_boxes: dict[int, Box] = field(default_factory=dict)
    root: Path | None = None
    _window: dict | None = field(default=None, repr=False, compare=False)

    # ------------------------------------------------------------ queries
    def _pose(self, frame: int) -> Pose:
        if frame not in self.cameras:
            raise KeyError(f"frame {frame} is outside interaction {self.take_narration_id} "
                           f"({self.first_frame}..{self.last_frame})")
        v = np.asarray(self.cameras[frame], np.float64)
        return Pose(v[:9].reshape(3, 3), v[9:])

    def _plane(self, name: str) -> Plane:
        p = self.planes[name]
        return Plane(name, np.array(p["origin"]), np.array(p["e1"]), np.array(p["e2"]), p["m_per_px"])

    def homography(self, frame_a: int, frame_b: int, plane: str = "table") -> np.ndarray:
        """True H_ab of ``plane`` (default the table the tool rests on): pixels of frame a -> frame b."""
        pl = self._plane(plane)
        return relative_homography(pl.to_image(self._pose(frame_a)), pl.to_image(self._pose(frame_b)))

    def tool_box(self, frame: int) -> Box | None:
        """Box of the whole tool (occluded parts included) in ``frame``; None if out of view."""
        return self.tool_boxes.get(frame)

    def target_box(self, frame: int) -> Box | None:
        return self.target_boxes.get(frame)

    def _label(self, kind: str, frame: int) -> np.ndarray:
        path = Path(self.root or ".") / GT_DIR / self.take_narration_id / f"{kind}_{frame:010d}.png"
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise InputError(path, f"missing or unreadable ground-truth mask for frame {frame}")
        return img

    def part_masks(self, frame: int) -> tuple[np.ndarray, np.ndarray]:
        """(graspable, functional) boolean 256x456 masks at a valid take pre-contact frame."""
        if frame not in self.precontact_frames:
            raise KeyError(f"frame {frame} is not a valid pre-contact frame of {self.take_narration_id}")
        lab = self._label("take", frame)
        return lab == GRASP, lab == FUNCTIONAL

    def window(self) -> dict:
        """The take window's ``window.json`` (empty when this truth predates it), read once."""
        if self._window is None:
            path = Path(self.root or ".") / GT_DIR / self.take_narration_id / "window.json"
            try:
                self._window = json.loads(path.read_text()) if path.is_file() else {}
            except (OSError, ValueError) as e:
                raise InputError(path, f"bad synthetic window truth: {e}") from e
        return self._window

    def window_frames(self) -> list[int]:
        """Frames with a whole-tool label map (the take window), or the valid pre-contact frames."""
        return list(self.window().get("frames", self.precontact_frames))

    def tool_labels(self, frame: int) -> np.ndarray | None:
        """Whole-tool label map (uint8 256x456, 0/1/2, hidden parts included) at a take-window frame;
        None outside the window (the frame shows another moment or the tool is held)."""
        if frame in self.window().get("frames", ()):
            return self._label("full", frame)
        if frame in self.precontact_frames:  # older truth: the tool is wholly visible there
            return self._label("take", frame)
        return None

    def is_clean(self, frame: int) -> bool:
        """A clean view of the tool: no hand or arm pixel over it, the hand dilated 2 px not touching
        it, the whole tool inside the image, and the tool at rest where it will be grasped."""
        w = self.window()
        return frame in (w["clean"] if "clean" in w else self.precontact_frames)

    def use_functional_mask(self, frame: int) -> np.ndarray:
        """Boolean mask of the visible functional part at a valid tool-use pre-contact frame."""
        if frame not in self.use_precontact_frames:
            raise KeyError(f"frame {frame} is not a valid tool-use pre-contact frame of {self.take_narration_id}")
        return self._label("use", frame) == FUNCTIONAL

    # ------------------------------------------------------------ storage
    def to_json(self) -> bytes:
        d = {k: v for k, v in self.__dict__.items() if k not in ("root", "_window")}
        for k in ("cameras", "tool_boxes", "hand_boxes", "target_boxes"):
            d[k] = {str(f): [round(float(x), 9) for x in v] for f, v in sorted(d[k].items())}
        d["intrinsics"] = K.tolist()
        return (json.dumps(d, sort_keys=True, separators=(",", ":")) + "\n").encode()

    @staticmethod
    def from_json(path: Path, root: Path) -> InteractionTruth:
        try:
            d = json.loads(Path(path).read_text())
            d.pop("intrinsics", None)
            for k in ("cameras", "tool_boxes", "hand_boxes", "target_boxes"):
                d[k] = {int(f): (v if k == "cameras" else tuple(v)) for f, v in d[k].items()}
            return InteractionTruth(**d, root=Path(root))
        except (OSError, ValueError, TypeError, KeyError) as e:
            raise InputError(path, f"bad synthetic ground truth: {e}") from e


def load_ground_truth(root: Path) -> dict[str, InteractionTruth]:
    """All interactions generated under ``root``, keyed by take narration id (sorted)."""
    gt = Path(root) / GT_DIR
    if not gt.is_dir():
        raise InputError(gt, "no synthetic ground truth here (run egomine.synth.generate first)")
    return {p.stem: InteractionTruth.from_json(p, root) for p in sorted(gt.glob("*.json"))}
