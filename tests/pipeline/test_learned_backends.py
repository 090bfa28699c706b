"""The mining stages end to end with the learned backends, in tiny random configurations."""

from __future__ import annotations

import pytest

pytest.importorskip("transformers")

from egomine.backends.registry import BackendError  # noqa: E402
from egomine.engine import runner  # noqa: E402
from egomine.engine.store import Store  # noqa: E402
from egomine.errors import ManifestError  # noqa: E402
from egomine.testing.random_models import build_dinov2, build_sam  # noqa: E402
from tests.conftest import make_manifest  # noqa: E402


@pytest.fixture(scope="module")
def weights(tmp_path_factory):
    root = tmp_path_factory.mktemp("weights")
    return {"sam": build_sam(root / "sam"), "dinov2": build_dinov2(root / "dinov2")}


def test_pipeline_runs_with_sam_and_dinov2(synth_root, weights, tmp_path):
    m = make_manifest(synth_root, tmp_path / "store", select={"max_items": 2}, backends={
        "segment": {"name": "sam", "weights": str(weights["sam"]), "config": {"device": "cpu"}},
        "correspond": {"name": "dinov2", "weights": str(weights["dinov2"]), "config": {"device": "cpu"}}})
    summary = runner.run_pipeline(m, "shard", progress=False)
    # Random weights give poor masks, so items may be skipped; nothing may fail.
    assert all(t.failed == 0 for t in summary.stages.values()), dict(summary.stages)
    assert summary.stages["contact"].ok + summary.stages["contact"].skipped == 2
    st = Store(m.store_path)
    rec = st.read_record("contact", st.latest_key("contact", next(iter(
        p.stem for p in (m.store_path / "latest" / "contact").glob("*.json")))))
    ident = rec.material["backends"]["segment"]
    assert ident["name"] == "sam" and len(ident["weights_sha256"]) == 64


def test_switching_models_recomputes_what_depends_on_them(synth_root, weights, tmp_path):
    from egomine.engine.status import pipeline_status

    base = make_manifest(synth_root, tmp_path / "store", select={"max_items": 1})
    runner.run_pipeline(base, "shard", progress=False)
    other = make_manifest(synth_root, tmp_path / "store", select={"max_items": 1}, backends={
        "correspond": {"name": "dinov2", "weights": str(weights["dinov2"]), "config": {"device": "cpu"}}})
    st, _ = pipeline_status(other)
    assert st["precontact"].stale == 0 and st["contact"].stale == 0
    assert st["precontact"].ok + st["precontact"].upstream_blocked + sum(st["precontact"].skipped.values()) == 1
    assert st["correspond"].stale == 1 and st["segment"].stale == 1 and st["shard"].stale == 1


def test_missing_weights_path_names_the_manifest_field(synth_root, tmp_path):
    m = make_manifest(synth_root, tmp_path / "store", backends={"segment": {"name": "sam", "weights": "/nope/sam"}})
    with pytest.raises((BackendError, ManifestError), match=r"backends\.segment\.weights"):
        runner.run_pipeline(m, "shard", progress=False)
