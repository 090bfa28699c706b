"""The Ego4D-format rewrite of a wild set (narrations without truth)."""

from __future__ import annotations

from egomine.io.ego4d import read_ego4d_narrations, read_fho
from egomine.io.epic import read_narrations
from egomine.synth import generate, load_ground_truth
from egomine.synth.ego4d import write_ego4d


def test_wild_set_writes_as_ego4d_and_reads_back(tmp_path):
    epic, out = tmp_path / "epic", tmp_path / "ego4d"
    generate(epic, preset="wild", seed=1, n_videos=1, interactions_per_video=2)
    truth = load_ground_truth(epic)
    rows = read_narrations(epic / "EPIC_100_train.csv").rows
    uses = {g.tooluse_narration_id for g in truth.values()}
    untrue = [n for n in rows if n.narration_id not in truth and n.narration_id not in uses]
    assert untrue, "the wild set should have a narration without truth ('put down knife')"

    summary = write_ego4d(epic, out, detections=False)
    ann = out / "v2" / "annotations"
    table = read_ego4d_narrations(ann / "narration.json")
    assert table.problems == []
    got = {n.narration_id: n for n in table.rows}
    # Every EPIC narration is an Ego4D narration (after the opening one), those without truth too.
    assert [summary.narration_ids[n.narration_id] for n in rows] == list(got)[1:]
    for n in untrue:
        e = got[summary.narration_ids[n.narration_id]]
        assert (e.verb, e.noun) == (n.verb.split("-")[0], n.noun)
    # The takes are there: an FHO action each, and their truth under the new ids; nothing for the rest.
    actions = {a.narration for a in read_fho(ann / "fho_main.json")}
    takes = [n for n in rows if n.narration_id in truth]
    assert sum(a.startswith("#C C picks a ") for a in actions) == len(takes)
    assert not any("puts down" in a for a in actions)
    new_truth = load_ground_truth(out)
    assert sorted(new_truth) == sorted(summary.narration_ids[n.narration_id] for n in takes)
    assert all(got[t].verb == "pick" for t in new_truth)

