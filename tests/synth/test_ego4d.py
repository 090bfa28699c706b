"""The Ego4D-format rewrite: a wild set (narrations without truth) and reproducible mp4s."""

from __future__ import annotations

import hashlib

import av
import cv2
import numpy as np
import pytest

from egomine.io.ego4d import read_ego4d_narrations, read_fho
from egomine.io.epic import read_narrations
from egomine.io.frames import write_video_mp4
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


def _clip() -> list[np.ndarray]:
    """30 small smooth frames with a moving box: what made x264's macroblock tree give other bytes."""
    yy, xx = np.mgrid[0:96, 0:160].astype(np.float32)
    frames = []
    for k in range(30):
        img = np.stack([120 + 60 * np.sin((xx + 3 * k) / 17), 100 + 50 * np.cos((yy - 2 * k) / 11),
                        140 + 40 * np.sin((xx + yy + 5 * k) / 23)], axis=-1)
        cv2.rectangle(img, (40 + 4 * k, 30), (80 + 4 * k, 80), (30, 200, 60), -1)
        frames.append(img.astype(np.uint8))
    return frames


@pytest.mark.skipif("libx264" not in av.codecs_available, reason="no libx264 in this PyAV")
def test_mp4_writer_gives_the_same_bytes_every_time(tmp_path):
    digests = []
    for i in range(3):
        write_video_mp4(tmp_path / f"{i}.mp4", _clip(), 30.0)
        digests.append(hashlib.sha256((tmp_path / f"{i}.mp4").read_bytes()).hexdigest())
    assert len(set(digests)) == 1
