from __future__ import annotations

import os
import shutil

import cv2
import numpy as np
import pydantic
import pytest

import egomine.io.dataset as dataset_mod
from egomine.errors import ManifestError
from egomine.io.dataset import Dataset, DatasetConfig
from egomine.io.detections import write_detections_jsonl
from egomine.io.epic import timestamp_to_frame, write_classes_csv, write_narrations_csv
from egomine.io.hoa import encode_frame, write_hoa_pickle
from egomine.types import FrameDetections, HandDetection, HandSide, HandState, Narration, ObjectDetection

from .conftest import smooth_image

N_FRAMES = 12
SIZE = (128, 72)  # frame source size; detections are made for 456x256


def _narr(vid: str, k: int, start: float, stop: float) -> Narration:
    return Narration(
        f"{vid}_{k}",
        vid,
        vid[:3],
        timestamp_to_frame(start, vid),
        timestamp_to_frame(stop, vid),
        start,
        stop,
        "take knife",
        "take",
        0,
        "knife",
        4,
        ("knife",),
        (4,),
    )


def _dets(k: int) -> FrameDetections:
    hand = HandDetection(
        (45.6, 25.6, 91.2, 76.8), 0.9, HandState.PORTABLE_OBJECT, HandSide.RIGHT, (45.6, 0.0)
    )
    weak = ObjectDetection((0.0, 0.0, 10.0, 10.0), 0.2)
    return FrameDetections(k, (hand,), (ObjectDetection((114.0, 25.6, 182.4, 76.8), 0.8), weak))


def _make_epic(root, *, bad_row: bool = True):
    (root / "annotations").mkdir(parents=True)
    rows = [_narr("P01_01", 0, 0.02, 0.1), _narr("P01_01", 1, 0.05, 0.15), _narr("P01_02", 0, 0.0, 0.1)]
    path = root / "annotations" / "EPIC_100_train.csv"
    write_narrations_csv(path, rows)
    if bad_row:
        with open(path, "a") as f:
            f.write(
                "P01_01_9,P01,P01_01,00:00:01.000,00:00:01.00,00:00:xx,60,70,"
                "cut,cut,7,knife,4,['knife'],[4]\n"
            )
    write_classes_csv(root / "annotations" / "verbs.csv", [(0, "take", ["take", "grab"], "retrieve")])
    folder = root / "P01" / "rgb_frames" / "P01_01"
    folder.mkdir(parents=True)
    for k in range(1, N_FRAMES + 1):
        cv2.imwrite(str(folder / f"frame_{k:010d}.jpg"), smooth_image(k, *SIZE))
    write_hoa_pickle(
        root / "hand-objects" / "P01" / "P01_01.pkl",
        [encode_frame("P01_01", k, _dets(k), 456, 256) for k in range(1, N_FRAMES + 1)],
    )
    return DatasetConfig(
        root="data", narrations=["annotations/EPIC_100_train.csv"], verb_classes="annotations/verbs.csv"
    )


def test_check_reports_missing_frames_and_malformed_row(tmp_path):
    config = _make_epic(tmp_path / "data")
    problems = Dataset(config, tmp_path).check()
    text = [str(p) for p in problems]
    assert any(
        p.line == 5 and p.path.endswith("EPIC_100_train.csv") and "timestamp" in p.reason for p in problems
    ), text
    missing = [p for p in problems if "P01_02" in p.reason]
    assert len(missing) == 1 and missing[0].path.endswith("P01/rgb_frames/P01_02"), text
    assert "P01_02.tar" in missing[0].reason and "videos/P01_02.MP4" in missing[0].reason
    assert len(problems) == 2, text


def test_check_reports_short_detections_and_late_narration(tmp_path):
    config = _make_epic(tmp_path / "data", bad_row=False)
    root = tmp_path / "data"
    write_hoa_pickle(root / "hand-objects" / "P01" / "P01_01.pkl", [b""] * 5)
    write_narrations_csv(root / "annotations" / "EPIC_100_train.csv", [_narr("P01_01", 0, 0.02, 1.0)])
    reasons = [p.reason for p in Dataset(config, tmp_path).check()]
    assert any("5 detection frames for 12 video frames" in r for r in reasons), reasons
    # Frames 1..60 of the window, of which 13..60 lie past the folder's last frame.
    assert any("video P01_01: 48 of the 60 frames inside its narrated windows are missing (frames 13-60" in r
               for r in reasons), reasons


def test_frames_detections_and_caching(tmp_path, monkeypatch):
    config = _make_epic(tmp_path / "data")
    calls = []
    real = dataset_mod.read_narrations
    monkeypatch.setattr(dataset_mod, "read_narrations", lambda p: calls.append(p) or real(p))
    ds = Dataset(config, tmp_path)
    assert ds.video_ids() == ["P01_01", "P01_02"]
    ds.narrations(), ds.video_ids(), ds.participant_of("P01_01")
    assert len(calls) == 1  # one read, never a rescan per video
    assert ds.verb_classes().id_of("grab") == 0 and ds.noun_classes() is None
    frames = ds.frames("P01_01")
    assert frames is ds.frames("P01_01") and frames.size == SIZE and frames.num_frames == N_FRAMES
    d = ds.detections("P01_01").get(3)
    sx, sy = SIZE[0] / 456, SIZE[1] / 256
    np.testing.assert_allclose(d.hands[0].box, (45.6 * sx, 25.6 * sy, 91.2 * sx, 76.8 * sy), rtol=1e-5)
    np.testing.assert_allclose(d.hands[0].offset, (45.6 * sx, 0.0), atol=1e-4)
    assert len(d.objects) == 1  # the 0.2 object is below the 0.5 working threshold
    assert ds.detections("P01_01").get(N_FRAMES + 1).hands == ()


def test_fingerprint_is_stable_across_copies_and_tracks_content(tmp_path):
    config = _make_epic(tmp_path / "a" / "data")
    shutil.copytree(tmp_path / "a", tmp_path / "b")  # copy2: mtimes kept (as mv, cp -a, rsync -a)
    fa = Dataset(config, tmp_path / "a").fingerprint("P01_01")
    fb = Dataset(config, tmp_path / "b").fingerprint("P01_01")
    assert fa == fb
    assert fa["frames"]["kind"] == "rgb_frames" and fa["frames"]["count"] == N_FRAMES
    assert fa["frames"]["path"] == "P01/rgb_frames/P01_01"
    write_hoa_pickle(tmp_path / "b" / "data" / "hand-objects" / "P01" / "P01_01.pkl", [b""] * N_FRAMES)
    fc = Dataset(config, tmp_path / "b").fingerprint("P01_01")
    assert fc["detections"]["sha256"] != fa["detections"]["sha256"] and fc["frames"] == fa["frames"]


def test_fingerprint_sees_a_frame_replaced_by_one_of_the_same_size(tmp_path):
    config = _make_epic(tmp_path / "data")
    folder = tmp_path / "data" / "P01" / "rgb_frames" / "P01_01"
    before = Dataset(config, tmp_path).fingerprint("P01_01")["frames"]
    good = (folder / "frame_0000000003.jpg").read_bytes()
    bad = bytearray(good)
    bad[len(bad) // 2] ^= 0xFF  # same size, one byte changed
    (folder / "frame_0000000003.jpg").write_bytes(bytes(bad))
    changed = Dataset(config, tmp_path).fingerprint("P01_01")["frames"]
    assert (changed["count"], changed["bytes"]) == (before["count"], before["bytes"])
    assert changed["digest"] != before["digest"]
    (folder / "frame_0000000003.jpg").write_bytes(good)  # restored: a new file, recomputed again
    assert Dataset(config, tmp_path).fingerprint("P01_01")["frames"]["digest"] != changed["digest"]


def test_generic_jsonl_detections_scale_from_detection_size(tmp_path):
    root = tmp_path / "data"
    config = _make_epic(root)
    write_detections_jsonl(root / "dets" / "P01_01.jsonl", [_dets(2)])
    generic = config.model_copy(update={"format": "generic", "detections": "dets"})
    ds = Dataset(generic, tmp_path)
    d = ds.detections("P01_01").get(2)
    np.testing.assert_allclose(
        d.objects[0].box,
        (114.0 * SIZE[0] / 456, 25.6 * SIZE[1] / 256, 182.4 * SIZE[0] / 456, 76.8 * SIZE[1] / 256),
        rtol=1e-9,
    )
    assert ds.detections("P01_01").get(1) == FrameDetections(1)


def test_config_errors(tmp_path):
    with pytest.raises(pydantic.ValidationError):
        DatasetConfig(root="x", narrations=[], unknown_field=1)
    ds = Dataset(DatasetConfig(root="data", narrations=["../../etc/passwd"]), tmp_path)
    with pytest.raises(ManifestError, match="narrations\\[0\\]"):
        ds.narrations()
    assert any("escapes" in p.reason for p in ds.check())


def test_annotations_detections_and_frames_linked_from_elsewhere_are_followed(tmp_path):
    config = _make_epic(tmp_path / "data", bad_row=False)
    root, disk = tmp_path / "data", tmp_path / "other-disk"
    disk.mkdir()
    for rel in ("annotations", "hand-objects", "P01/rgb_frames/P01_01"):
        shutil.move(root / rel, disk / rel.replace("/", "_"))
        os.symlink(disk / rel.replace("/", "_"), root / rel)
    ds = Dataset(config, tmp_path)
    assert [p.reason for p in ds.check() if "P01_01" in p.reason or "P01_01" in p.path] == []
    fp = ds.fingerprint("P01_01")
    assert fp["frames"]["path"] == "P01/rgb_frames/P01_01" and fp["detections"]["path"] == "hand-objects/P01/P01_01.pkl"
    assert {n.source.rpartition(":")[0] for n in ds.narrations().rows} == {"annotations/EPIC_100_train.csv"}
    # A link that leads nowhere is an input error naming the place, not a traceback.
    (disk / "P01_rgb_frames_P01_01").rename(disk / "gone")
    problems = Dataset(config, tmp_path).check()
    assert any(p.path == str(root.resolve() / "P01/rgb_frames/P01_01") and "no frames for video P01_01" in p.reason
               for p in problems), problems


def test_ego4d_layout_without_participant_folders(tmp_path):
    import json

    from egomine.io.frames import VideoFile, write_video_mp4

    uid = "77cc4654-4eec-44c6-af05-dbdf71f9a401"
    root = tmp_path / "ego4d"
    (root / "annotations").mkdir(parents=True)
    entries = [{"timestamp_sec": 0.5, "timestamp_frame": 15, "narration_text": "#C C picks a knife"}]
    (root / "annotations" / "narration.json").write_text(
        json.dumps({uid: {"narration_pass_1": {"narrations": entries}}})
    )
    write_video_mp4(root / "videos" / f"{uid}.mp4", [smooth_image(k, 64, 48) for k in range(1, 41)], 30.0)
    write_detections_jsonl(root / "dets" / f"{uid}.jsonl", [_dets(16)])
    config = DatasetConfig(
        format="ego4d", root="ego4d", narrations=["annotations/narration.json"], detections="dets"
    )
    ds = Dataset(config, tmp_path)
    assert ds.check() == []
    assert ds.video_ids() == [uid] and ds.narrations().rows[0].start_frame == 16
    frames = ds.frames(uid)
    assert isinstance(frames, VideoFile) and frames.frame_rate == 30.0 and frames.num_frames == 40
    assert ds.detections(uid).get(16).hands[0].box[0] == pytest.approx(45.6 * 64 / 456)
