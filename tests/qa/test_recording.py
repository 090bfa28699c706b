"""A rerun recording of mined items, read back with rerun's own reader."""

from __future__ import annotations

import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import pytest
from rerun.chunk import RrdReader

from egomine.engine import runner
from egomine.engine.results import item_results, manifest_items
from egomine.errors import EgomineError
from egomine.qa.recording import GRASPS_DRAWN, write_recording
from tests.conftest import make_manifest


def _read(path) -> tuple[dict[str, set[int]], set[str], set[str]]:
    """Frames logged per entity, the static entities and every timeline name."""
    frames, static, timelines = defaultdict(set), set(), set()
    for ch in RrdReader(path).stream():
        if ch.is_static:
            static.add(ch.entity_path)
            continue
        timelines.update(ch.timeline_names)
        frames[ch.entity_path].update(ch.to_record_batch().column("frame").to_pylist())
    return frames, static, timelines


def test_recording_of_a_demo_item_holds_its_decisions(mined, tmp_path):
    runner.run_pipeline(mined, "grasp_eval", progress=False)  # on demand, not part of shard
    run, items = manifest_items(mined)
    item = next(it for it in items if item_results(run, it)["grasp_eval"].ok)
    res = item_results(run, item)
    out = write_recording(mined, tmp_path / "qa.rrd", items=[item.id], stride=25)
    frames, static, timelines = _read(out)
    assert "/" in static  # the annotation context, once
    assert timelines == {"frame"}  # no wall-clock timeline
    base = f"/item/{item.id}"
    assert all(e.startswith(base) for e in frames), "only the chosen item is recorded"
    expected = ["frame", "frame/boxes", "frame/contact_points", "precontact/image", "precontact/image/masks",
                "precontact/image/grasp_points", "precontact/image/functional_point", "matches/image/inliers",
                "numbers/precontact/n_inliers", "numbers/precontact/reproj_error_px",
                "numbers/segment/graspable_score", "numbers/quality/quality", "status"]
    if res["tooluse"].ok:
        expected += ["tooluse/image/masks", "correspond/image/link"]
    grasp = ["precontact/image/grasps/task", "precontact/image/grasps/task/contacts", "grasp/cloud",
             "grasp/task/gripper", "grasp/task/approach", "grasp/task/contacts", "numbers/grasp_eval/task_grasps"]
    expected += grasp + [e.replace("task", "baseline") for e in grasp]
    missing = [e for e in expected if f"{base}/{e}" not in frames]
    assert not missing
    cf, pf = res["contact"].data["contact_frame"], res["precontact"].data["precontact_frame"]
    # Key frames are logged whatever the stride, and each decision sits at the frame it was made.
    assert {cf, pf} <= frames[f"{base}/frame"]
    assert frames[f"{base}/frame/contact_points"] == {cf}
    assert frames[f"{base}/precontact/image/masks"] == {pf}
    assert frames[f"{base}/grasp/task/gripper"] == frames[f"{base}/precontact/image/grasps/task"] == {pf}
    assert f"{base}/grasp" in static  # camera-frame view coordinates
    boxes = [c for c in RrdReader(out).stream() if c.entity_path == f"{base}/grasp/task/gripper"]
    n_task = min(len(res["grasp_eval"].data["grasps"]["task"]), GRASPS_DRAWN)
    assert boxes[0].num_rows == 1 and len(boxes[0].to_record_batch().column("Boxes3D:half_sizes")[0]) == 3 * n_task
    window = sorted(int(f) for f in res["detect"].data["take"])
    assert min(frames[f"{base}/frame"]) == window[0]
    # rerun's own CLI loads and checks it the way the viewer would.
    rerun = Path(sys.executable).with_name("rerun")
    if rerun.exists():
        done = subprocess.run([str(rerun), "rrd", "verify", str(out)], capture_output=True, text=True, timeout=60)
        assert done.returncode == 0, done.stderr


def test_skipped_items_show_their_frame_and_why(mined, tmp_path):
    m = make_manifest(mined.dataset_root, mined.store_path, name="skips",
                      stages={"precontact": {"min_inliers": 100000}})
    runner.run_pipeline(m, "precontact", progress=False)
    run, items = manifest_items(m)
    out = write_recording(m, tmp_path / "skips.rrd", items=[items[0].id], stride=50)
    frames, _, _ = _read(out)
    base = f"/item/{items[0].id}"
    assert f"{base}/frame" in frames and f"{base}/status" in frames
    assert f"{base}/precontact/image" not in frames
    assert f"{base}/numbers/precontact/candidates" in frames  # the numbers behind the skip
    chunks = [c for c in RrdReader(out).stream() if c.entity_path == f"{base}/status"]
    text = chunks[0].to_record_batch().column("TextDocument:text").to_pylist()[0]
    text = text[0] if isinstance(text, list) else text
    assert "homography_rejected" in text


def test_unknown_items_are_a_clear_error(mined, tmp_path):
    with pytest.raises(EgomineError, match="no items match"):
        write_recording(mined, tmp_path / "x.rrd", items=["nope*"])
