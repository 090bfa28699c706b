"""Shared behaviour of the transformers backends: local weights only, clear errors, lazy imports, catalog."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

os.environ["HF_HUB_OFFLINE"] = "1"
pytest.importorskip("torch")
pytest.importorskip("transformers")

from egomine.backends import BackendError, BackendSpec, create  # noqa: E402
from egomine.backends.catalog import list_backends  # noqa: E402
from egomine.backends.correspond.hf import make_dinov2  # noqa: E402
from egomine.backends.hf_common import placement, weights_dir  # noqa: E402
from egomine.backends.segment.hf import make_sam  # noqa: E402
from egomine.bench.backends import run_backend_bench  # noqa: E402
from egomine.testing.random_models import build_dinov2  # noqa: E402

HF_BACKENDS = {
    ("segment", "sam"),
    ("segment", "sam_hq"),
    ("correspond", "dinov2"),
    ("detect", "owlv2"),
    ("depth", "depth_anything"),
    ("text", "clip"),
}


@pytest.mark.parametrize(
    ("capability", "name"), sorted(HF_BACKENDS), ids=[f"{c}-{n}" for c, n in sorted(HF_BACKENDS)]
)
def test_missing_weights_name_the_manifest_field(tmp_path, capability, name):
    with pytest.raises(BackendError, match=rf"backends\.{capability}\.weights.*does not exist"):
        create(capability, BackendSpec(name, weights=str(tmp_path / "nope")))
    with pytest.raises(BackendError, match=rf"backends\.{capability}\.weights.*needs a local weights"):
        create(capability, BackendSpec(name))


def test_factories_check_weights_themselves(tmp_path):
    with pytest.raises(BackendError, match=r"backends\.segment\.weights.*does not exist"):
        make_sam(str(tmp_path / "missing"))
    (tmp_path / "empty").mkdir()
    with pytest.raises(BackendError, match=r"backends\.correspond\.weights.*no config\.json"):
        make_dinov2(str(tmp_path / "empty"))
    with pytest.raises(BackendError, match=r"backends\.segment\.weights.*none given"):
        weights_dir(None, "segment")


def test_wrong_model_class_in_folder_is_a_backend_error(tmp_path):
    path = str(build_dinov2(tmp_path / "dino"))
    with pytest.raises(BackendError, match=r"backends\.segment\.weights.*does not fit SamModel"):
        make_sam(path, device="cpu")


def test_loading_is_offline_and_cached(tmp_path, monkeypatch):
    monkeypatch.delenv("HF_HUB_OFFLINE", raising=False)
    spec = BackendSpec("dinov2", weights=str(build_dinov2(tmp_path / "dino")), config={"device": "cpu"})
    a = create("correspond", spec)
    assert os.environ["HF_HUB_OFFLINE"] == "1"
    assert create("correspond", spec) is a  # one model per process and spec
    assert not a.model.training


def test_placement_choices():
    import torch

    p = placement("auto", "auto")
    assert p.dtype == (torch.float16 if torch.cuda.is_available() else torch.float32)
    assert placement("cpu", "float32").device.type == "cpu"
    with pytest.raises(BackendError, match=r"backends\.depth\.config\.device"):
        placement("tpu", "auto", "depth")
    with pytest.raises(BackendError, match="dtype"):
        placement("cpu", "int8")
    with pytest.raises(BackendError, match="float16 is not supported on the CPU"):
        placement("cpu", "float16")


def test_half_precision_path_runs(tmp_path):
    """bfloat16 on the CPU stands in for float16 on a GPU: every cast between numpy and the model runs."""
    import numpy as np

    from egomine.testing.random_models import build_sam

    frame = np.random.default_rng(0).integers(0, 255, (60, 100, 3), dtype=np.uint8)
    sam = make_sam(str(build_sam(tmp_path / "sam")), device="cpu", dtype="bfloat16")
    sam.set_image(frame)
    r = sam.predict(np.array([[40.0, 30.0], [70.0, 20.0]]), np.array([1, 0]), box=(10.0, 10.0, 80.0, 50.0))
    assert r.mask.shape == (60, 100) and r.low_res_logits.dtype == np.float32
    dino = make_dinov2(str(build_dinov2(tmp_path / "dino")), device="cpu", dtype="bfloat16")
    m = dino.match_point(frame, (10.0, 10.0, 90.0, 50.0), (50.0, 30.0), frame, (10.0, 10.0, 90.0, 50.0))
    assert isinstance(m.point[0], float) and 10.0 - 0.5 <= m.point[0] <= 91.0


def test_provider_modules_import_without_torch_or_transformers():
    mods = [f"egomine.backends.{c}.hf" for c in ("segment", "correspond", "detect", "depth", "text")]
    code = (
        "import sys\n"
        + "".join(f"import {m}\n" for m in mods)
        + "print(sorted(m for m in ('torch', 'transformers') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_catalog_lists_learned_backends_and_checks_weights(tmp_path):
    rows = list_backends()
    listed = {(r["capability"], r["name"]): r for r in rows}
    assert HF_BACKENDS <= set(listed)
    assert all(listed[k]["needs_weights"] and listed[k]["description"] for k in HF_BACKENDS)
    assert not any(r["selected"] for r in rows)

    (tmp_path / "sam").mkdir()
    manifest = {
        "segment": {"name": "sam", "weights": str(tmp_path / "sam")},
        "correspond": BackendSpec("dinov2", weights=str(tmp_path / "absent")),
        "detect": {"name": "owlv3"},
    }
    by = {(r["capability"], r["name"]): r for r in list_backends(manifest)}
    assert by[("segment", "sam")]["selected"] and by[("segment", "sam")]["weights_exists"] is True
    assert by[("correspond", "dinov2")]["weights_exists"] is False
    assert by[("detect", "owlv3")]["registered"] is False
    assert (
        by[("segment", "sam_hq")]["selected"] is False and by[("segment", "sam_hq")]["weights_exists"] is None
    )


def test_bench_reports_each_backend():
    rows = run_backend_bench("cpu")
    assert {r["backend"] for r in rows} == {"sam", "dinov2", "owlv2", "depth_anything", "clip"}
    for r in rows:
        assert r["latency_ms"] > 0 and r["per_s"] > 0 and r["size"] == "tiny" and r["unit"]
