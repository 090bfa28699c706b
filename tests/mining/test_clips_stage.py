"""The clips stage: items carry the pairing decision, numbers count them, -v logs them."""

from __future__ import annotations

import logging

import pytest

from egomine.engine import runner
from egomine.engine.context import DATASET_ITEM
from egomine.engine.store import Store
from egomine.synth.truth import load_ground_truth
from tests.conftest import make_manifest


def _clips(m) -> dict:
    store = Store(m.store_path)
    rec = store.read_record("clips", store.latest_key("clips", DATASET_ITEM))
    return {"numbers": rec.numbers, "items": {it["id"]: it for it in store.get_json(rec.outputs["data"])["items"]}}


def test_synthetic_takes_pair_with_their_true_use(synth_root, tmp_path, caplog):
    # The demo's narrations name the tool in the use ("cut bread with knife"): they keep pairing.
    m = make_manifest(synth_root, tmp_path / "store")
    with caplog.at_level(logging.INFO, logger="stages.clips"):
        runner.run_pipeline(m, "clips", progress=False)
    out = _clips(m)
    truth = load_ground_truth(synth_root)
    assert sorted(out["items"]) == sorted(truth)
    for item_id, gt in truth.items():
        it = out["items"][item_id]
        assert (it["use"] or {}).get("narration_id") == gt.tooluse_narration_id
        assert it["pairing"]["code"] == ("paired" if gt.tooluse_narration_id else "no_use_before_end")
        assert it["affordance"] == gt.functional_affordance
        assert it["parts"] == ("round" if it["tool"] == "cup" else "along")  # which re-split segment makes
        assert it["head"] == ("solid" if it["tool"] in ("knife", "spoon") else "")  # holes filled or not
        assert any(item_id in r.getMessage() and it["pairing"]["why"] in r.getMessage() for r in caplog.records)
    n = out["numbers"]
    assert n["paired"] == sum(1 for gt in truth.values() if gt.tooluse_narration_id) == n["items"] - n["without_use"]


def test_extra_use_verbs_from_the_manifest_change_the_key_and_the_pairing(synth_root, tmp_path):
    # Extra rows are part of the stage key: a new record (no synthetic narration uses "whittle").
    base = make_manifest(synth_root, tmp_path / "store")
    runner.run_pipeline(base, "clips", progress=False)
    extra = make_manifest(synth_root, tmp_path / "store", stages={"clips": {
        "extra_use_verbs": [{"verb": "whittle", "tools": "knife", "affordance": "cut"}]}})
    store = Store(base.store_path)
    before = store.latest_key("clips", DATASET_ITEM)
    runner.run_pipeline(extra, "clips", progress=False)
    assert store.latest_key("clips", DATASET_ITEM) != before
    assert _clips(extra)["items"].keys() == _clips(base)["items"].keys()


def test_clips_explain_prints_each_take_and_why(synth_root, tmp_path, capsys):
    import yaml

    from egomine.cli import main

    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump({"name": "t", "store": str(tmp_path / "store"), "dataset": {
        "root": str(synth_root), "narrations": ["EPIC_100_train.csv"], "verb_classes": "EPIC_100_verb_classes.csv",
        "noun_classes": "EPIC_100_noun_classes.csv", "video_info": "EPIC_100_video_info.csv"}}))
    assert main(["clips", "-m", str(path), "--explain"]) == 0
    out = capsys.readouterr().out.splitlines()
    truth = load_ground_truth(synth_root)
    for item_id, gt in truth.items():
        line = next(ln for ln in out if ln.startswith(item_id))
        assert ("paired with " + gt.tooluse_narration_id) in line if gt.tooluse_narration_id else "no fitting verb" in line
    assert out[-1].startswith(f"{len(truth)} takes of tools: ")


def test_wild_takes_pair_with_their_true_use(tmp_path):
    # `wild` narrates as EPIC does: "take knife", "slice bread" (the tool unnamed), "put down knife".
    from egomine.synth import generate
    from egomine.synth.presets import PRESETS

    if "wild" not in PRESETS:
        pytest.skip("no `wild` synthetic preset in this tree")
    root = tmp_path / "wild"
    generate(root, preset="wild", seed=2, n_videos=1, interactions_per_video=5)
    m = make_manifest(root, tmp_path / "store")
    runner.run_pipeline(m, "clips", progress=False)
    items, truth = _clips(m)["items"], load_ground_truth(root)
    assert sorted(items) == sorted(truth) and any(gt.tooluse_narration_id for gt in truth.values())
    for item_id, gt in truth.items():
        assert (items[item_id]["use"] or {}).get("narration_id") == gt.tooluse_narration_id, items[item_id]["pairing"]


def test_an_extra_tool_says_whether_its_parts_lie_along_it():
    # A manifest's extra tool row may carry `parts`; the clips item carries it to segment's axis split.
    from egomine import vocab

    voc = vocab.default().extended([{"tool": "skewer", "nouns": "skewer", "affordance": "stick", "parts": "along"},
                                    {"tool": "colander", "nouns": "colander", "affordance": "contain"}])
    assert voc.tools["skewer"].parts == "along" and voc.tools["colander"].parts == ""
