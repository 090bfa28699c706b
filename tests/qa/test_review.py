"""Review decisions: an append-only log per sample that survives re-runs and changes exports."""

from __future__ import annotations

import json
import shutil

import pytest
import yaml

from egomine.cli import main
from egomine.engine import runner
from egomine.errors import EgomineError
from egomine.qa.review import decisions, history, review
from egomine.shards.index import ShardIndex, run_index_path


def test_latest_decision_wins_and_undo_restores_the_one_before(tmp_path):
    review(tmp_path, accept=["a", "b"])
    review(tmp_path, reject=["a"])
    assert decisions(tmp_path) == {"a": "rejected", "b": "accepted"}
    review(tmp_path, undo=["a", "b"])
    assert decisions(tmp_path) == {"a": "accepted"}
    review(tmp_path, undo=["a", "a"])  # undoing past the first decision leaves none, not an error
    assert decisions(tmp_path) == {}
    assert [d.action for d in history(tmp_path, "a")] == ["accept", "reject", "undo", "undo", "undo"]
    assert [d.seq for d in history(tmp_path, "a")] == [1, 2, 3, 4, 5]


def test_threshold_rejects_only_unreviewed_low_quality(tmp_path):
    q = {"a": 0.2, "b": 0.3, "c": 0.9}
    review(tmp_path, accept=["a"], qualities=q)
    made = review(tmp_path, threshold=0.5, qualities=q)
    assert [d.sample_id for d in made] == ["b"] and "0.5" in made[0].reason
    assert decisions(tmp_path) == {"a": "accepted", "b": "rejected"}


def test_bad_requests_are_clear_errors(tmp_path):
    with pytest.raises(EgomineError, match="both accepted and rejected"):
        review(tmp_path, accept=["a"], reject=["a"])
    with pytest.raises(EgomineError, match="not in the shard index"):
        review(tmp_path, reject=["zz"], qualities={"a": 1.0})
    with pytest.raises(EgomineError, match="unsafe item id"):
        review(tmp_path, reject=["../x"])
    assert decisions(tmp_path) == {}


def _exported(manifest_file, out) -> set[str]:
    """Sample ids in a GAT export, as its export.json records them."""
    assert main(["export", "-m", str(manifest_file), "--format", "gat", "-o", str(out), "--overwrite"]) == 0
    return set(json.loads((out / "export.json").read_text())["sample_ids"])


def test_decisions_survive_a_rerun_and_change_exports(mined, tmp_path):
    store = tmp_path / "store"  # a copy: the re-run below must not change the shared store
    shutil.copytree(mined.store_path, store)
    ids = sorted(e.sample_id for e in ShardIndex.load(run_index_path(store, mined.name)))
    doc = {"name": mined.name, "store": str(store), "dataset": mined.dataset.model_dump(mode="json")}
    mfile = tmp_path / "m.yaml"
    mfile.write_text(yaml.safe_dump(doc))
    assert _exported(mfile, tmp_path / "e1") == set(ids)
    assert main(["review", "-m", str(mfile), "--reject", ids[0]]) == 0
    # A re-run with another shard parameter writes new shard records and a new index.
    changed = {**doc, "stages": {"shard": {"crop_margin": 0.2}}}
    mfile.write_text(yaml.safe_dump(changed))
    from egomine.manifest import load_manifest

    summary = runner.run_pipeline(load_manifest(mfile), "shard", progress=False)
    assert summary.stages["shard"].cached == 0
    assert decisions(store) == {ids[0]: "rejected"}
    assert _exported(mfile, tmp_path / "e2") == set(ids) - {ids[0]}
    assert main(["review", "-m", str(mfile), "--undo", ids[0], "--list"]) == 0
    assert decisions(store) == {}
    assert _exported(mfile, tmp_path / "e3") == set(ids)
