from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

FORMATS = Path(__file__).parents[2].parent / "shared" / "formats"


@pytest.fixture
def formats() -> Path:
    if not FORMATS.is_dir():
        pytest.skip(f"real format samples not found at {FORMATS}")
    return FORMATS


def smooth_image(k: int, w: int = 320, h: int = 192) -> np.ndarray:
    """A smooth BGR image that differs clearly from frame k-1 and k+1 (for codec-tolerant comparisons)."""
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    phase = 0.9 * k
    b = 128 + 90 * np.sin(x / 23.0 + phase)
    g = 128 + 90 * np.cos(y / 17.0 - phase)
    r = 128 + 90 * np.sin((x + y) / 31.0 + 2 * phase)
    # The waves repeat every ~7 frames; a soft blob whose place walks with k tells those apart.
    cx, cy = (0.1 + 0.8 * ((k * 0.618) % 1.0)) * w, (0.2 + 0.6 * ((k * 0.382) % 1.0)) * h
    blob = 120 * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * (0.08 * w) ** 2))
    return np.clip(np.dstack([b - blob, g + blob, r - blob]), 0, 255).round().astype(np.uint8)
