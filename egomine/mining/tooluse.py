"""Tool-use evidence: the held tool, the target it works on, the frame before they meet, and (``use_point``)
the tool's point nearest the target there."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from egomine.backends.base import Segmenter
from egomine.geometry.masks import closest_point_to_mask
from egomine.io.detections import hand_object
from egomine.mining import dets
from egomine.types import Box, FrameDetections, HandState, box_centre, box_iou


@dataclass
class ToolTarget:
    frame: int
    hand_box: Box
    tool_box: Box
    target_box: Box


def tool_and_target(d: FrameDetections, max_tool_target_iou_same: float = 0.7) -> ToolTarget | None:
    """The object a hand holds (portable contact) and the nearest other object, in one frame."""
    held = [(h, hand_object(h, d.objects)) for h in d.hands if h.state == HandState.PORTABLE_OBJECT]
    held = [(h, o) for h, o in held if o is not None]
    if not held:
        return None
    hand, tool = max(held, key=lambda ho: ho[0].score)
    others = [o for o in d.objects if o is not tool and box_iou(o.box, tool.box) < max_tool_target_iou_same
              and dets.overlap_fraction(o.box, hand.box) < 0.5]
    if not others:
        return None
    tc = box_centre(tool.box)
    target = min(others, key=lambda o: (box_centre(o.box)[0] - tc[0]) ** 2 + (box_centre(o.box)[1] - tc[1]) ** 2)
    return ToolTarget(d.frame, hand.box, tool.box, target.box)


def find_use_contact(frames: dict[int, FrameDetections], first: int) -> ToolTarget | None:
    """First frame from ``first`` where the held tool's box meets the target's box."""
    for f in sorted(frames):
        if f < first:
            continue
        tt = tool_and_target(frames[f])
        if tt is not None and box_iou(tt.tool_box, tt.target_box) > 0:
            return tt
    return None


def walk_back(frames: dict[int, FrameDetections], contact: ToolTarget, iou_below: float,
              max_back: int) -> ToolTarget | None:
    """Nearest frame before contact where the tool is held and tool/target IoU < ``iou_below``;
    the target is followed as the object box overlapping the contact's target most."""
    for f in range(contact.frame - 1, contact.frame - max_back - 1, -1):
        d = frames.get(f)
        tt = tool_and_target(d) if d is not None else None
        if tt is None:
            continue
        # Keep the same target: the object box nearest the contact-frame target.
        cands = [o.box for o in d.objects if o.box != tt.tool_box]
        target = max(cands, key=lambda b: box_iou(b, contact.target_box), default=None)
        if target is None or box_iou(target, contact.target_box) <= 0:
            continue
        if box_iou(tt.tool_box, target) < iou_below:
            return ToolTarget(f, tt.hand_box, tt.tool_box, target)
    return None


def split_tool_target(tool: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The tool's and the target's masks made disjoint: the shared pixels are the target's, unless
    that leaves the tool nothing (the target's mask swallowed the whole tool held over it: the tool
    is in front), then they are the tool's."""
    tool_mask, target_mask = tool & ~target, target
    if not tool_mask.any() and tool.any():
        tool_mask, target_mask = tool, target & ~tool
    return tool_mask, target_mask


@dataclass
class UsePoint:
    """The tool's point nearest its target at the tool-use pre-contact frame, and the masks it came from."""

    point: tuple[float, float] | None  # None: the tool's or the target's mask came out empty
    point_to_target_px: float
    tool_mask: np.ndarray
    target_mask: np.ndarray
    tool_score: float
    target_score: float


def use_point(seg: Segmenter, image: np.ndarray, tool_box: Box, target_box: Box, erode_px: int) -> UsePoint:
    """Segment the held tool and its target with box prompts and take the tool's point nearest the
    target, ``erode_px`` inside the tool (seed C.2)."""
    seg.set_image(image)
    tool = seg.predict(box=tool_box)
    target = seg.predict(box=target_box)
    tool_mask, target_mask = split_tool_target(tool.mask, target.mask)
    point, dist = closest_point_to_mask(tool_mask, target_mask, erode_px)
    return UsePoint(point, dist, tool_mask, target_mask, tool.score, target.score)
