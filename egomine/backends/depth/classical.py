"""A placeholder depth prior for runs with no depth model: it is NOT a depth estimate.

In an egocentric view of a table the bottom of the frame is usually nearer than the top, so this
returns a smooth vertical ramp (larger y = nearer), normalised to [0, 1] with larger = farther as
the :class:`~egomine.backends.base.DepthEstimator` contract says. It ignores the image content; it
exists only so that the depth channel of shards is always present. Use a learned backend
(``depth_anything``) for real depth.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from egomine.backends.registry import register


class ClassicalDepth:
    """Vertical-ramp pseudo-depth: 1.0 on the top row (far), 0.0 on the bottom row (near)."""

    capability = "depth"
    # What shards record as meta["depth_source"]: this is a placeholder, not a depth estimate.
    source = "classical"

    def predict(self, image: np.ndarray) -> np.ndarray:
        if not isinstance(image, np.ndarray) or image.ndim not in (2, 3):
            raise ValueError("image must be an HxW or HxWx3 array")
        h, w = image.shape[:2]
        ramp = np.linspace(1.0, 0.0, h, dtype=np.float32) if h > 1 else np.zeros(1, np.float32)
        return np.repeat(ramp[:, None], w, axis=1)


@register("depth", "classical", description="placeholder prior: vertical ramp, larger y = nearer (no model)")
def make_classical_depth(weights: str | None, **config: Any) -> ClassicalDepth:
    if config:
        raise TypeError(f"classical depth takes no config, got {sorted(config)}")
    return ClassicalDepth()
