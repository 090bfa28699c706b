"""The object's footprint against several later views (egomine.mining.plate)."""

from __future__ import annotations

import cv2
import numpy as np

from egomine.geometry.masks import mask_iou
from egomine.mining.plate import footprint_mask, later_frames
from egomine.types import FrameDetections

SIZE = (456, 256)


def _table(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return cv2.GaussianBlur(rng.integers(40, 220, (SIZE[1], SIZE[0], 3), np.uint8), (0, 0), 1.5)


def test_the_footprint_is_where_every_later_view_differs_and_a_passing_hand_is_not():
    table = _table()
    pre = table.copy()
    tool = np.zeros(SIZE[::-1], np.uint8)
    cv2.line(tool, (180, 120), (280, 140), 1, 6)
    pre[tool.astype(bool)] = (40, 60, 200)
    box = (175.0, 112.0, 285.0, 148.0)
    H = np.array([[1.0, 0.0, 2.0], [0.0, 1.0, -1.0], [0, 0, 1]])  # the camera moved a little
    views = []
    for k in range(3):
        later = cv2.warpPerspective(table, H, SIZE, borderMode=cv2.BORDER_REFLECT)
        # A hand over a different part of the box in each view: changed there, in one view only.
        cv2.circle(later, (190 + 40 * k + 2, 110), 14, (120, 150, 210), -1)
        views.append((later, H))
    mask, numbers = footprint_mask(pre, views, box, margin_px=4, min_diff=18)
    assert mask_iou(mask, tool.astype(bool)) > 0.8, numbers
    # One view alone takes the hand for part of the object.
    single, _ = footprint_mask(pre, views[:1], box, margin_px=4, min_diff=18)
    assert mask_iou(single, tool.astype(bool)) < mask_iou(mask, tool.astype(bool))


def test_later_frames_are_spread_from_the_gap_to_the_end_of_the_window():
    frames = {f: FrameDetections(f, (), ()) for f in range(1, 200)}
    got = later_frames(frames, contact_frame=100, min_gap=20, k=4)
    assert got[0] == 120 and got[-1] == 199 and len(got) == 4 and got == sorted(got)
    near_end = later_frames(frames, 190, 5, 4)
    assert len(set(near_end)) == 4 and min(near_end) == 195 and max(near_end) == 199


def _tool_on(table: np.ndarray, colour=(40, 60, 200)) -> tuple[np.ndarray, np.ndarray, tuple[float, float, float, float]]:
    pre = table.copy()
    tool = np.zeros(SIZE[::-1], np.uint8)
    cv2.line(tool, (180, 120), (280, 140), 1, 6)
    pre[tool.astype(bool)] = colour
    return pre, tool.astype(bool), (175.0, 112.0, 285.0, 148.0)


def test_a_later_view_brighter_all_over_leaves_only_the_tool_in_the_footprint():
    # The exposure drifts between frames (a lighting gain, as in `wild`): the brighter later views
    # differ from the pre-contact one all over the table, while a light tool's place differs from them
    # little more, so the footprint takes in table unless the drift is taken out first.
    table = _table(1)
    pre, tool, box = _tool_on(table, colour=(185, 185, 185))
    H = np.eye(3)
    views = [(cv2.convertScaleAbs(table, alpha=g), H) for g in (1.3, 1.35)]
    mask, numbers = footprint_mask(pre, views, box, margin_px=4, min_diff=18)
    assert mask_iou(mask, tool) > 0.8, numbers


def test_what_a_later_view_does_not_see_is_not_taken_for_the_footprint():
    # The camera turned after the take: the left third of the box lies outside both later frames,
    # whose warp back would smear their border over it.
    table = _table(2)
    pre, tool, box = _tool_on(table)
    H = np.array([[1.0, 0.0, -215.0], [0.0, 1.0, 0.0], [0, 0, 1]])  # pre x=215 is the later frames' left edge
    later = cv2.warpPerspective(table, H, SIZE, borderMode=cv2.BORDER_CONSTANT, borderValue=(255, 255, 255))
    mask, numbers = footprint_mask(pre, [(later, H), (later.copy(), H)], box, margin_px=4, min_diff=18)
    unseen = np.zeros_like(tool)
    unseen[:, :214] = True
    assert not (mask & unseen).any(), numbers
    assert mask_iou(mask, tool & ~unseen) > 0.8, numbers
