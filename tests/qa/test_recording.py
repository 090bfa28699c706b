"""The QA recording, read back with rerun's own reader: a blueprint, one recording per item in review
order, every item's decision entities, and broken items listed rather than fatal."""

from __future__ import annotations

import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import pytest
import yaml
from rerun.chunk import RrdReader

from egomine.cli import main
from egomine.engine import runner
from egomine.engine.results import item_results, manifest_items
from egomine.errors import EXIT_ITEMS_FAILED, EgomineError, InputError
from egomine.qa import draw, recording
from egomine.qa.recording import write_recording
from tests.conftest import make_manifest

DECISION = ["contact", "contact/hand_mask", "contact/hand_box", "contact/object_box", "contact/points",
            "precontact", "precontact/masks", "precontact/object_box", "precontact/grasp_points",
            "precontact/functional_point", "crop", "crop/label", "crop/points/grasp", "card"]


def _read(path: Path) -> dict[str, dict]:
    """Per recording id: its entities (frames logged per entity, None when static), timelines, texts."""
    reader = RrdReader(path)
    out = {}
    for store in reader.recordings():
        frames, timelines, texts = defaultdict(set), set(), {}
        for ch in reader.stream(store=store):
            path_ = ch.entity_path.lstrip("/")
            rb = ch.to_record_batch()
            if ch.is_static:
                frames.setdefault(path_, set())
                if "TextDocument:text" in rb.schema.names:
                    text = rb.column("TextDocument:text").to_pylist()[-1]
                    texts[path_] = text[0] if isinstance(text, list) else text
                continue
            timelines.update(ch.timeline_names)
            frames[path_].update(rb.column("frame").to_pylist())
        out[store.recording_id] = {"frames": frames, "timelines": timelines, "texts": texts}
    return out


def _view_origins(path: Path) -> set[str]:
    reader = RrdReader(path)
    origins = set()
    for bp in reader.blueprints():
        for ch in reader.stream(store=bp):
            rb = ch.to_record_batch()
            if "ViewBlueprint:space_origin" in rb.schema.names:
                origins.update(o[0] for o in rb.column("ViewBlueprint:space_origin").to_pylist() if o)
    return origins


@pytest.fixture(scope="module")
def with_grasps(mined):
    runner.run_pipeline(mined, "grasp_eval", progress=False)  # on demand, not part of shard
    return mined


def test_recording_carries_a_blueprint_and_every_items_decision(with_grasps, tmp_path):
    m = with_grasps
    run, items = manifest_items(m)
    out = write_recording(m, tmp_path / "qa.rrd", stride=25)
    assert [p.name for p in tmp_path.iterdir()] == ["qa.rrd"]  # no temporary parts left behind
    recs = _read(out)
    assert len(recs) == len(items)
    # The blueprint lays out the decision views first, and the evidence.
    assert {"contact", "precontact", "crop", "card", "evidence", "numbers", "window"} <= _view_origins(out)
    # One recording per item, worst quality first.
    qualities = {}
    for it in items:
        q = item_results(run, it)["quality"]
        qualities[it.id] = q.record.numbers["quality"] if q.ok else None
    ids = [rid.split("-", 2)[2].rsplit("-", 1)[0] for rid in recs]  # <manifest>-<rank>-<item>-<digest>
    ranked = [i for i in ids if qualities[i] is not None]
    assert ranked == sorted(ranked, key=lambda i: qualities[i]) and ids[: len(ranked)] == ranked
    for rid, item_id in zip(recs, ids, strict=True):
        r, res = recs[rid], item_results(run, next(it for it in items if it.id == item_id))
        assert r["timelines"] <= {"frame"}  # no wall-clock timeline
        card = r["texts"]["card"]
        assert item_id in card and f"--reject {item_id}" in card and "egomine review -m" in card
        if not res["shard"].ok:
            continue
        missing = [e for e in DECISION if e not in r["frames"]]
        assert not missing, (item_id, missing)
        assert r["frames"]["contact"] == set() and r["frames"]["crop"] == set()  # static: shown at any time
        # Window frames on the frame timeline, key frames whatever the stride.
        cf, pf = res["contact"].data["contact_frame"], res["precontact"].data["precontact_frame"]
        assert {cf, pf} <= r["frames"]["window"]
        # Per-frame evidence as lines (many frames), not single points.
        clearance = [e for e in r["frames"] if e.startswith("evidence/clearance_px/")]
        assert clearance and all(len(r["frames"][e]) > 10 for e in clearance)
        assert "quality factors" in r["texts"]["numbers"]
        if res["grasp_eval"].ok:
            assert {"grasp/cloud", "grasps2d/task", "grasp/task/gripper"} <= set(r["frames"])
    # rerun's own CLI loads and checks it the way the viewer would.
    done = subprocess.run([sys.executable, "-m", "rerun_cli", "rrd", "verify", str(out)], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr


def test_a_broken_item_is_listed_and_the_others_recorded(with_grasps, tmp_path, monkeypatch, capsys):
    m = with_grasps
    _, items = manifest_items(m)
    broken = items[1].id
    real = draw.ItemLogger.frames

    class Missing:
        def __init__(self, frames):
            self.frames = frames

        def read(self, f):
            raise InputError(f"/data/rgb_frames/{broken}/frame_{f:010d}.jpg", "no such frame")

    monkeypatch.setattr(draw.ItemLogger, "frames",
                        property(lambda s: Missing(real.fget(s)) if s.item.id == broken else real.fget(s)))
    mfile = tmp_path / "m.yaml"  # through the command line: its exit code says items were left out
    mfile.write_text(yaml.safe_dump({"name": m.name, "store": str(m.store_path),
                                     "dataset": m.dataset.model_dump(mode="json")}))
    out = tmp_path / "qa.rrd"
    assert main(["qa", "-m", str(mfile), "-o", str(out), "--stride", "50"]) == EXIT_ITEMS_FAILED
    err = capsys.readouterr().err
    assert f"qa: {broken}: not recorded" in err and "no such frame" in err and "1 item(s) could not be recorded" in err
    recs = _read(out)
    assert len(recs) == len(items)
    by_item = {rid.split("-", 2)[2].rsplit("-", 1)[0]: r for rid, r in recs.items()}
    assert "not recorded" in by_item[broken]["texts"]["card"] and "frame_" in by_item[broken]["texts"]["card"]
    assert "contact" not in by_item[broken]["frames"]  # nothing half-logged
    assert all("contact" in r["frames"] for i, r in by_item.items() if i != broken)


def test_a_failed_write_leaves_no_partial_file(mined, tmp_path, monkeypatch):
    out = tmp_path / "qa.rrd"
    out.write_bytes(b"the previous recording")

    def fail(*args, **kwargs):
        raise EgomineError("merge failed")

    monkeypatch.setattr(recording, "_rerun_cli", fail)
    with pytest.raises(EgomineError, match="merge failed"):
        write_recording(mined, out, stride=50)
    assert out.read_bytes() == b"the previous recording"
    assert [p.name for p in tmp_path.iterdir()] == ["qa.rrd"]


def test_skipped_items_show_why(mined, tmp_path):
    m = make_manifest(mined.dataset_root, mined.store_path, name="skips",
                      stages={"precontact": {"min_inliers": 100000}})
    runner.run_pipeline(m, "precontact", progress=False)
    run, items = manifest_items(m)
    reason = item_results(run, items[0])["precontact"].record.reason
    assert reason
    out = write_recording(m, tmp_path / "skips.rrd", items=[items[0].id], stride=50)
    (r,) = _read(out).values()
    assert "contact" in r["frames"] and "window" in r["frames"]  # what was decided before the skip
    assert "precontact" not in r["frames"]
    assert f"precontact skipped**: {reason}" in r["texts"]["card"]
    assert f"### precontact ({reason})" in r["texts"]["numbers"]  # the numbers behind the skip


def test_unknown_items_are_a_clear_error(mined, tmp_path):
    with pytest.raises(EgomineError, match="no items match"):
        write_recording(mined, tmp_path / "x.rrd", items=["nope*"])


def test_the_precontact_pane_shows_the_functional_point_the_sample_ships(with_grasps, tmp_path, monkeypatch):
    import numpy as np

    m = with_grasps
    run, items = manifest_items(m)
    positions, logged = {}, defaultdict(dict)
    real_points, real_log = draw.rr.Points2D, draw.ItemLogger.log

    def points(pos, *a, **k):
        p = real_points(pos, *a, **k)
        positions[id(p)] = np.asarray(pos, float).reshape(-1, 2)
        return p

    def log(self, path, archetype, *a, **k):
        if path in ("precontact/functional_point", "precontact/grasp_points"):
            logged[self.item.id][path] = positions[id(archetype)]
        return real_log(self, path, archetype, *a, **k)

    real_ok = draw.ItemLogger.ok

    class Moved:  # segment moved each point a pixel onto its part: the pane must show where it went
        def __init__(self, r):
            self.r, self.data = r, {**r.data, "functional_point": [v + 1.0 for v in r.data["functional_point"]]}

        def __getattr__(self, name):
            return getattr(self.r, name)

    def ok(self, name):
        r = real_ok(self, name)
        return Moved(r) if name == "segment" and r is not None else r

    monkeypatch.setattr(draw.rr, "Points2D", points)
    monkeypatch.setattr(draw.ItemLogger, "log", log)
    monkeypatch.setattr(draw.ItemLogger, "ok", ok)
    write_recording(m, tmp_path / "qa.rrd", stride=50)
    checked = 0
    for it in items:
        res = item_results(run, it)
        if not (res["segment"].ok and "precontact/functional_point" in logged[it.id]):
            continue
        # The pane is a zoom: its origin from the grasp points, logged the same way.
        origin = np.asarray(res["precontact"].data["grasp_points"], float)[0] - logged[it.id]["precontact/grasp_points"][0]
        shown = logged[it.id]["precontact/functional_point"][0] + origin
        assert np.allclose(shown, np.asarray(res["segment"].data["functional_point"], float) + 1.0)
        checked += 1
    assert checked >= 2
