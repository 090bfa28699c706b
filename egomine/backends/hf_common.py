"""What the ``transformers`` backends share: offline loading, device and dtype, image preparation.

Weights load only from a local folder (``from_pretrained(path, local_files_only=True)``) with the hub
switched off, so a run can never download anything. torch and transformers are imported inside the
functions: the registry imports every provider module just to list names, and a pipeline that runs
the classical backends should not pay for them.

Image helpers take uint8 BGR ``HxWx3`` frames (OpenCV order) and return float32 ``CHW`` RGB arrays;
resizing follows the half-pixel convention of OpenCV and PIL (pixel ``i`` of a side of length ``n``
maps to ``(i + 0.5) * m / n - 0.5`` on a side of length ``m``).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from egomine.backends.registry import BackendError

if TYPE_CHECKING:
    import torch

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
CLIP_MEAN = (0.48145466, 0.4578275, 0.40821073)
CLIP_STD = (0.26862954, 0.26130258, 0.27577711)


def _offline() -> None:
    # Belt and braces: local_files_only already forbids the hub; these make any other path fail too.
    os.environ["HF_HUB_OFFLINE"] = "1"
    os.environ["TRANSFORMERS_OFFLINE"] = "1"


def weights_dir(weights: str | Path | None, capability: str) -> Path:
    """The local model folder for ``weights``, or a BackendError naming ``backends.<capability>.weights``."""
    field = f"backends.{capability}.weights"
    if not weights:
        raise BackendError(f"{field}: this backend needs a local weights folder, none given")
    p = Path(weights).expanduser()
    if not p.exists():
        raise BackendError(f"{field}: weights path {str(p)!r} does not exist")
    if not p.is_dir() or not (p / "config.json").is_file():
        raise BackendError(
            f"{field}: {str(p)!r} is not a transformers model folder (no config.json); "
            "give the folder written by save_pretrained"
        )
    return p


def preprocessor_config(path: Path) -> dict[str, Any]:
    """``preprocessor_config.json`` of a model folder, or ``{}`` when there is none."""
    f = path / "preprocessor_config.json"
    if not f.is_file():
        return {}
    try:
        return json.loads(f.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise BackendError(f"{f}: unreadable preprocessor config: {e}") from e


@dataclass(frozen=True)
class Placement:
    """Where a model runs: a torch device and the floating dtype of its weights and inputs."""

    device: torch.device
    dtype: torch.dtype


def placement(device: str = "auto", dtype: str = "auto", capability: str = "") -> Placement:
    """Resolve ``device: auto|cpu|cuda[:n]`` and ``dtype: auto|float32|float16`` (auto: fp16 on GPU)."""
    import torch

    where = f"backends.{capability}.config" if capability else "config"
    if device == "auto":
        dev = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    elif device == "cpu" or str(device).startswith("cuda"):
        if str(device).startswith("cuda") and not torch.cuda.is_available():
            raise BackendError(f"{where}.device: {device!r} asked for but CUDA is not available")
        dev = torch.device(device)
    else:
        raise BackendError(f"{where}.device: {device!r} is not one of auto, cpu, cuda")
    dtypes = {"float32": torch.float32, "float16": torch.float16, "bfloat16": torch.bfloat16}
    if dtype == "auto":
        dt = torch.float16 if dev.type == "cuda" else torch.float32
    elif dtype in dtypes:
        dt = dtypes[dtype]
    else:
        raise BackendError(f"{where}.dtype: {dtype!r} is not one of auto, {', '.join(dtypes)}")
    if dev.type == "cpu" and dt == torch.float16:
        raise BackendError(f"{where}.dtype: float16 is not supported on the CPU; use float32")
    return Placement(dev, dt)


def load_model(cls_name: str, weights: str | Path | None, capability: str, where: Placement) -> Any:
    """``transformers.<cls_name>`` from a local folder, in eval mode on ``where``; never downloads."""
    path = weights_dir(weights, capability)
    _offline()
    import transformers

    transformers.utils.logging.disable_progress_bar()  # no per-load bars in pipeline logs
    cls = getattr(transformers, cls_name, None)
    if cls is None:
        raise BackendError(
            f"backends.{capability}: transformers {transformers.__version__} has no {cls_name}; upgrade it"
        )
    field = f"backends.{capability}.weights"
    try:
        model, info = cls.from_pretrained(str(path), local_files_only=True, output_loading_info=True)
    except (OSError, ValueError, KeyError) as e:
        raise BackendError(f"{field}: cannot load {cls_name} from {path}: {e}") from e
    # transformers fills parameters a checkpoint lacks with random values and only warns: a folder of
    # another model (or a truncated one) would silently give a random model, so refuse it here.
    bad = list(info.get("missing_keys") or []) + [str(k) for k in info.get("mismatched_keys") or []]
    if bad:
        model_type = getattr(model.config, "model_type", "?")
        raise BackendError(
            f"{field}: {path} (model_type {model_type!r}) does not fit {cls_name}: {len(bad)} parameters "
            f"missing or mis-shaped, e.g. {', '.join(sorted(bad)[:3])}"
        )
    return model.to(device=where.device, dtype=where.dtype).eval()


def load_tokenizer(weights: str | Path | None, capability: str) -> Any:
    """The tokenizer saved beside a model (AutoTokenizer, local files only)."""
    path = weights_dir(weights, capability)
    _offline()
    from transformers import AutoTokenizer

    try:
        return AutoTokenizer.from_pretrained(str(path), local_files_only=True)
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise BackendError(f"backends.{capability}.weights: no usable tokenizer in {path}: {e}") from e


def check_image(image: Any, what: str = "image") -> np.ndarray:
    """``image`` if it is a uint8 BGR ``HxWx3`` array, else a ValueError that says what it is."""
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        desc = f"{type(image).__name__} {getattr(image, 'dtype', '')} {getattr(image, 'shape', '')}"
        raise ValueError(f"{what}: expected a uint8 BGR HxWx3 array, got {desc.strip()}")
    if image.shape[0] < 1 or image.shape[1] < 1:
        raise ValueError(f"{what}: empty image of shape {image.shape}")
    return image


def resize_rgb(image_bgr: np.ndarray, width: int, height: int, cubic: bool = False) -> np.ndarray:
    """RGB float32 in [0, 1], resized to ``width x height`` with PIL's antialiased bilinear (or bicubic)
    filter, the resampling the reference transformers image processors use."""
    from PIL import Image

    rgb = np.ascontiguousarray(image_bgr[..., ::-1])
    if rgb.shape[:2] != (height, width):
        mode = Image.Resampling.BICUBIC if cubic else Image.Resampling.BILINEAR
        rgb = np.asarray(Image.fromarray(rgb).resize((width, height), mode))
    return rgb.astype(np.float32) / 255.0


def normalise_chw(rgb: np.ndarray, mean: tuple[float, ...], std: tuple[float, ...]) -> np.ndarray:
    """``(rgb - mean) / std`` as a float32 ``3xHxW`` array."""
    out = (rgb - np.asarray(mean, np.float32)) / np.asarray(std, np.float32)
    return np.ascontiguousarray(out.transpose(2, 0, 1), dtype=np.float32)


def to_tensor(array: np.ndarray, where: Placement) -> torch.Tensor:
    """A batch of one: ``1 x ...`` on the model's device and dtype."""
    import torch

    return torch.from_numpy(array[None]).to(device=where.device, dtype=where.dtype)


def first_tensor(out: Any) -> torch.Tensor:
    """A model output that may be a tensor or a ModelOutput (transformers 5 returns the latter)."""
    import torch

    if isinstance(out, torch.Tensor):
        return out
    pooled = getattr(out, "pooler_output", None)
    return pooled if pooled is not None else out[0]


# 16-bit depth PNGs: values map linearly onto 0..65535. With ``scale`` given, value = round(depth *
# scale) (e.g. scale=1000 stores metric depth in millimetres); without, the finite range of the map is
# stretched to 0..65535 (0 = nearest), which suits relative depth whose units mean nothing anyway.
def depth_to_png16(depth: np.ndarray, scale: float | None = None) -> bytes:
    """A float ``HxW`` depth map as a 16-bit grayscale PNG (scaling rule above); NaN/inf become 0."""
    d = np.asarray(depth, dtype=np.float64)
    if d.ndim != 2 or d.size == 0:
        raise ValueError(f"depth_to_png16: expected a non-empty HxW map, got shape {d.shape}")
    finite = np.isfinite(d)
    if scale is None:
        lo = d[finite].min() if finite.any() else 0.0
        hi = d[finite].max() if finite.any() else 0.0
        q = (d - lo) / (hi - lo) * 65535.0 if hi > lo else np.zeros_like(d)
    else:
        q = d * float(scale)
    q = np.where(finite, np.clip(np.rint(q), 0, 65535), 0).astype(np.uint16)
    ok, buf = cv2.imencode(".png", q)
    if not ok:
        raise ValueError("depth_to_png16: PNG encoding failed")
    return buf.tobytes()


def png16_to_depth(data: bytes, scale: float | None = None) -> np.ndarray:
    """Inverse of :func:`depth_to_png16`: float32 ``HxW``, in [0, 1] without ``scale``, else value / scale."""
    q = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if q is None or q.dtype != np.uint16 or q.ndim != 2:
        raise ValueError("png16_to_depth: not a 16-bit grayscale PNG")
    return (q.astype(np.float32) / (65535.0 if scale is None else float(scale))).astype(np.float32)
