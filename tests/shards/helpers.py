"""Synthetic samples for shard and export tests: a tool crop with a red handle and a blue blade."""

from __future__ import annotations

import numpy as np

from egomine.shards.sample import Sample, encode_sample, make_label_map

RED = (0, 0, 255)  # BGR
BLUE = (255, 0, 0)
NOUNS = ("knife", "spoon", "spatula")
TOOL_AFFORDANCE = {"knife": "cut", "spoon": "scoop", "spatula": "support"}


def tool_arrays(k: int, h: int = 64, w: int = 96) -> tuple[np.ndarray, list[np.ndarray], np.ndarray]:
    """Crop, [handle mask, blade mask] and depth. The tool is asymmetric so flips are visible."""
    rng = np.random.default_rng(k)
    img = np.full((h, w, 3), 128, np.uint8)
    y0 = 8 + k % 5
    handle = np.zeros((h, w), bool)
    handle[y0:y0 + 14, 4:40] = True
    blade = np.zeros((h, w), bool)
    blade[y0 + 2:y0 + 30, 44:w - 6] = True
    img[handle] = RED
    img[blade] = BLUE
    # Depth steps by part (background 10000, handle 20000, blade 30000) so its alignment shows too.
    depth = 10000 + 10000 * handle + 20000 * blade + rng.integers(0, 50, (h, w))
    depth = depth.astype(np.uint16)
    return img, [handle, blade], depth


def make_sample(k: int, *, noun: str | None = None, depth: bool = True, contact: bool = True,
                quality: float | None = None) -> Sample:
    noun = noun or NOUNS[k % len(NOUNS)]
    img, masks, dep = tool_arrays(k)
    meta = {
        "noun": noun,
        "affordances": ["grasp", TOOL_AFFORDANCE.get(noun, "cut")],
        "video_id": f"P01_{k:02d}",
        "frames": {"contact": 100 + k, "precontact": 90 + k, "tooluse_precontact": 200 + k},
        "points": {"grasp_crop": [[10.0, 15.0]], "functional_crop": [[70.0, 20.0]]},
        "boxes": {"object": [10.0, 20.0, 106.0, 84.0]},
        "crop_box": [10.0, 20.0, 106.0, 84.0],
        "quality": quality if quality is not None else round(0.1 + 0.8 * ((k * 37) % 10) / 10, 3),
        "scores": {"grasp_iou": 0.9},
        "stage_keys": {"segment": f"{k:064x}"},
    }
    att = {"contact_jpeg": img[::-1].copy()} if contact else None
    return encode_sample(f"s{k:03d}", meta, img, make_label_map(img.shape[:2], masks),
                         dep if depth else None, att)


def make_samples(n: int) -> list[Sample]:
    """n samples; every third lacks depth and every fourth lacks a contact attachment."""
    return [make_sample(k, depth=k % 3 != 1, contact=k % 4 != 3) for k in range(n)]
