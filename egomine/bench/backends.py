"""The benchmark's backends part: per-call latency of each learned backend on random weights
(egomine.testing.random_models: tiny, or SAM / DINOv2 at real size to time a GPU)."""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from egomine.testing.random_models import (
    build_clip,
    build_depth_anything,
    build_dinov2,
    build_owlv2,
    build_sam,
)


def _time(fn: Callable[[], Any], repeat: int, sync: Callable[[], None]) -> float:
    """Median seconds per call of ``fn`` after one warm-up call."""
    fn()
    sync()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        sync()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def run_backend_bench(device: str = "cpu", real_size: bool = False) -> list[dict]:
    """Per-call latency and throughput of each backend on random weights (tiny, or SAM/DINOv2 real size).

    Rows: ``{backend, op, size, device, latency_ms, per_s, unit}``; ``unit`` says what ``per_s`` counts.
    """
    import torch

    def sync() -> None:
        if device.startswith("cuda"):
            torch.cuda.synchronize()

    # Random weights drive activations into float32 denormals (SAM ViT-B hidden states ~1e-9), which
    # run ~10x slower on CPUs; trained weights do not, so flush them to time what a real model costs.
    flush = torch.set_flush_denormal(True)
    try:
        return _bench(device, real_size, sync)
    finally:
        if flush:
            torch.set_flush_denormal(False)


def _bench(device: str, real_size: bool, sync: Callable[[], None]) -> list[dict]:
    from egomine.backends.correspond.hf import Dinov2Corresponder
    from egomine.backends.depth.hf import DepthAnythingEstimator
    from egomine.backends.detect.hf import Owlv2Detector
    from egomine.backends.segment.hf import SamSegmenter
    from egomine.backends.text.hf import ClipTextEmbedder

    rng = np.random.default_rng(0)
    h, w = (1080, 1920) if real_size else (256, 456)
    frame = rng.integers(0, 255, (h, w, 3), dtype=np.uint8)
    box = (w * 0.3, h * 0.3, w * 0.6, h * 0.7)
    repeat = 5 if real_size else 3
    rows: list[dict] = []

    def add(backend: str, op: str, seconds: float, items: int, unit: str) -> None:
        size = "real" if real_size and backend in ("sam", "dinov2") else "tiny"  # only these have a real size
        rows.append(
            {
                "backend": backend,
                "op": op,
                "size": size,
                "device": device,
                "latency_ms": seconds * 1e3,
                "per_s": items / seconds,
                "unit": unit,
            }
        )

    with tempfile.TemporaryDirectory(prefix="egomine-bench-") as tmp:
        root = Path(tmp)
        sam = SamSegmenter(str(build_sam(root / "sam", real_size=real_size)), device=device)
        add("sam", "set_image", _time(lambda: sam.set_image(frame), repeat, sync), 1, "frames")
        pts = rng.uniform([box[0], box[1]], [box[2], box[3]], (16, 2))
        add(
            "sam",
            "predict",
            _time(lambda: sam.predict(pts[:2], np.array([1, 0])), repeat, sync),
            1,
            "prompts",
        )
        prompts = [{"points": pts[i : i + 2], "labels": np.array([1, 0])} for i in range(0, 16, 2)]
        add("sam", "predict_batch8", _time(lambda: sam.predict_batch(prompts), repeat, sync), 8, "prompts")

        dino = Dinov2Corresponder(str(build_dinov2(root / "dino", real_size=real_size)), device=device)
        add("dinov2", "features", _time(lambda: dino.features(frame, box), repeat, sync), 1, "crops")
        centre = ((box[0] + box[2]) / 2, (box[1] + box[3]) / 2)
        add(
            "dinov2",
            "match_point",
            _time(lambda: dino.match_point(frame, box, centre, frame, box), repeat, sync),
            1,
            "points",
        )

        owl = Owlv2Detector(str(build_owlv2(root / "owl")), device=device)
        add(
            "owlv2",
            "detect",
            _time(lambda: owl.detect(frame, ["knife", "spoon"], 0.1), repeat, sync),
            1,
            "frames",
        )
        depth = DepthAnythingEstimator(
            str(build_depth_anything(root / "depth")), device=device, input_size=112
        )
        add("depth_anything", "predict", _time(lambda: depth.predict(frame), repeat, sync), 1, "frames")
        clip = ClipTextEmbedder(str(build_clip(root / "clip")), device=device)
        names = ["cut", "grasp", "scoop", "stir", "pour", "screw", "stick", "hold"]
        add("clip", "embed8", _time(lambda: clip.embed(names), repeat, sync), 8, "texts")
    return rows
