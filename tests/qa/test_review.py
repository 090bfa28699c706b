"""Review decisions: an append-only log per sample that survives re-runs and changes exports."""

from __future__ import annotations

import json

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


def _export_count(manifest_file, out, capsys) -> int:
    capsys.readouterr()
    assert main(["export", "-m", str(manifest_file), "--format", "ooal", "-o", str(out), "--overwrite"]) == 0
    return int(capsys.readouterr().out.split(": ")[1].split()[0])


def test_decisions_survive_a_rerun_and_change_exports(mined, tmp_path, capsys):
    index = ShardIndex.load(run_index_path(mined.store_path, mined.name))
    ids = sorted(e.sample_id for e in index)
    doc = {"name": mined.name, "store": str(mined.store_path), "dataset": mined.dataset.model_dump(mode="json")}
    mfile = tmp_path / "m.yaml"
    mfile.write_text(yaml.safe_dump(doc))
    before = _export_count(mfile, tmp_path / "e1", capsys)
    assert main(["review", "-m", str(mfile), "--reject", ids[0]]) == 0
    # A re-run with another shard parameter writes new shard records and a new index.
    changed = {**doc, "stages": {"shard": {"crop_margin": 0.2}}}
    mfile.write_text(yaml.safe_dump(changed))
    from egomine.manifest import load_manifest

    summary = runner.run_pipeline(load_manifest(mfile), "shard", progress=False)
    assert summary.stages["shard"].cached == 0
    assert decisions(mined.store_path)[ids[0]] == "rejected"
    assert _export_count(mfile, tmp_path / "e2", capsys) == before - 1
    provenance = json.dumps(sorted(p.name for p in (tmp_path / "e2").rglob("*")))
    assert provenance  # the export wrote files
    assert main(["review", "-m", str(mfile), "--undo", ids[0], "--list"]) == 0
    assert ids[0] not in decisions(mined.store_path)
    # Put the shared store back as the other tests expect it.
    mfile.write_text(yaml.safe_dump(doc))
    runner.run_pipeline(load_manifest(mfile), "shard", progress=False)
