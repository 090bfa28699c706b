"""The configurations the benchmark mines with, and the manifest of a benchmark store."""

from __future__ import annotations

from pathlib import Path

from egomine.manifest import Manifest, parse_manifest

CONFIGS: dict[str, dict] = {
    "default": {},
    "pycolmap": {"precontact": {"estimator": "pycolmap"}},
    "anchor": {"precontact": {"features": "sift", "ratio": 0.7, "estimator": "ransac", "threshold_px": 4.0,
                              "max_candidates": 1, "chain_max_s": 0.0, "min_inliers": 4,
                              "min_inlier_ratio": 0.0, "max_reproj_px": 1e9, "max_scale_change": 1e9,
                              "min_box_iou": 0.0, "region_scale": 100.0}},
}


def bench_manifest(root: Path, preset: str, config: dict, store: Path) -> Manifest:
    """A manifest mining the EPIC-100 layout dataset at ``root`` into ``store`` with ``config``."""
    return parse_manifest({
        "name": f"bench-{preset}", "store": str(store),
        "dataset": {"root": str(root), "narrations": ["EPIC_100_train.csv"], "verb_classes": "EPIC_100_verb_classes.csv",
                    "noun_classes": "EPIC_100_noun_classes.csv", "video_info": "EPIC_100_video_info.csv",
                    "frames": "rgb_frames"},
        "stages": config,
    })
