"""Fuzzed input files: every reader either parses them or raises an EgomineError naming the file
(and line, or manifest field), never another exception from deep inside."""

from __future__ import annotations

import json
import os
import pickle
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from egomine.errors import EgomineError, InputError, ManifestError
from egomine.io.detections import read_detections_jsonl
from egomine.io.ego4d import read_ego4d_narrations, read_fho
from egomine.io.epic import read_classes, read_frame_counts, read_narrations, read_video_info
from egomine.io.frames import RgbFramesFolder, VideoFile, write_video_mp4
from egomine.io.hoa import decode_frame, load_hoa_pickle
from egomine.manifest import load_manifest, parse_manifest
from egomine.shards.mcap_io import ShardReader, encode_shard
from egomine.shards.sample import Sample, encode_jpeg, encode_png

FORMATS = Path(__file__).resolve().parents[2].parent / "shared" / "formats"
# EGOMINE_FUZZ_EXAMPLES=2000 for a long session; CI keeps it short.
FUZZ = settings(max_examples=int(os.environ.get("EGOMINE_FUZZ_EXAMPLES", "40")), deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


def _seed(name: str, fallback: bytes) -> bytes:
    p = FORMATS / name
    return p.read_bytes() if p.is_file() else fallback


@st.composite
def mutated(draw, seed: bytes):
    """The seed file with a few bytes flipped, a slice cut out or the tail truncated."""
    data = bytearray(seed)
    for _ in range(draw(st.integers(0, 6))):
        if not data:
            break
        op, i = draw(st.sampled_from("fdit")), draw(st.integers(0, len(data) - 1))
        if op == "f":
            data[i] = draw(st.integers(0, 255))
        elif op == "d":
            del data[i:i + draw(st.integers(1, 40))]
        elif op == "i":
            data[i:i] = draw(st.binary(min_size=1, max_size=20))
        else:
            del data[i:]
    return bytes(data)


def _raises_only_named(fn, path: Path) -> None:
    try:
        fn(path)
    except InputError as e:
        assert e.path == str(path) or str(path) in str(e)
    except ManifestError as e:
        assert e.field


CSV_READERS = [
    ("epic100_train_rows.csv", read_narrations),
    ("epic100_validation_rows.csv", read_narrations),
    ("epic100_test_timestamps_rows.csv", read_narrations),
    ("epic100_noun_classes_rows.csv", read_classes),
    ("epic100_verb_classes_rows.csv", read_classes),
    ("epic100_video_info_rows.csv", read_video_info),
    ("epic100_hoa_frame_counts_rows.csv", read_frame_counts),
]


@pytest.mark.parametrize(("name", "reader"), CSV_READERS, ids=[n for n, _ in CSV_READERS])
def test_mutated_epic_csvs(tmp_path, name, reader):
    seed = _seed(name, b"")
    if not seed:
        pytest.skip(f"{name} not in shared/formats")

    @FUZZ
    @given(mutated(seed))
    def check(data):
        p = tmp_path / name
        p.write_bytes(data)
        _raises_only_named(reader, p)

    check()


@FUZZ
@given(st.one_of(st.binary(max_size=300), st.text(max_size=300).map(str.encode)))
def test_random_json_inputs(tmp_path, data):
    for name, fn in (("narr.json", read_ego4d_narrations), ("fho.json", read_fho),
                     ("det.jsonl", lambda p: read_detections_jsonl(p, 640, 480))):
        p = tmp_path / name
        p.write_bytes(data)
        _raises_only_named(fn, p)


@FUZZ
@given(st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
                    lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=8), c, max_size=4),
                    max_leaves=20))
def test_structurally_wrong_json(tmp_path, doc):
    for name, fn in (("narr.json", read_ego4d_narrations), ("fho.json", read_fho),
                     ("det.jsonl", lambda p: read_detections_jsonl(p, 640, 480))):
        p = tmp_path / name
        p.write_text(json.dumps(doc))
        _raises_only_named(fn, p)


def _hoa_pickle() -> bytes:
    from egomine.io.hoa import encode_frame
    from egomine.types import FrameDetections, HandDetection, HandSide, HandState, ObjectDetection

    d = FrameDetections(1, (HandDetection((10, 10, 50, 60), 0.9, HandState.PORTABLE_OBJECT, HandSide.LEFT),),
                        (ObjectDetection((40, 40, 90, 90), 0.8),))
    return pickle.dumps([encode_frame("P01_01", i + 1, d, 456, 256) for i in range(3)], protocol=2)


@FUZZ
@given(mutated(_hoa_pickle()))
def test_mutated_hoa_pickles_and_protobufs(tmp_path, data):
    p = tmp_path / "P01_01.pkl"
    p.write_bytes(data)
    try:
        frames = load_hoa_pickle(p)
    except InputError as e:
        assert e.path == str(p)
        return
    for i, f in enumerate(frames):
        try:
            decode_frame(f, 456, 256, path=p, index=i)
        except InputError as e:
            assert e.path == str(p)


@pytest.fixture(scope="module")
def media(tmp_path_factory):
    d = tmp_path_factory.mktemp("media")
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (64, 96, 3), np.uint8) for _ in range(6)]
    write_video_mp4(d / "v.mp4", frames, 30.0)
    jpeg = encode_jpeg(frames[0], 90)
    s = Sample("s1", {"sample_id": "s1", "noun": "knife", "affordances": ["grasp", "cut"]}, jpeg,
               encode_png(np.zeros((64, 96), np.uint8)))
    return _Media(mp4=(d / "v.mp4").read_bytes(), jpeg=jpeg, mcap=encode_shard([s]))


class _Media(dict):
    def __repr__(self) -> str:  # hypothesis prints fixtures of a failing case: not 100 kB of bytes
        return "media"


@FUZZ
@given(st.data())
def test_mutated_jpegs_videos_and_shards(tmp_path, media, data):
    folder = tmp_path / "rgb"
    folder.mkdir(exist_ok=True)
    jpg = folder / "frame_0000000001.jpg"
    jpg.write_bytes(data.draw(mutated(media["jpeg"])))
    try:
        img = RgbFramesFolder(folder).read(1)
        assert img.ndim == 3 and img.dtype == np.uint8
    except InputError as e:
        assert str(jpg) in str(e)

    vid = tmp_path / "v.mp4"
    vid.write_bytes(data.draw(mutated(media["mp4"])))
    try:
        v = VideoFile(vid)
        v.read_many([1, 3, 6])
        v.close()
    except InputError as e:
        assert str(vid) in str(e)

    shard = tmp_path / "s.mcap"
    shard.write_bytes(data.draw(mutated(media["mcap"])))
    try:
        with ShardReader(shard) as r:
            for s in r:
                s.label()
    except InputError as e:
        assert str(shard) in str(e)


BAD_MANIFESTS = [
    ({"name": 3, "dataset": {"root": ".", "narrations": []}}, "name"),
    ({"name": "x", "dataset": {"root": ".", "narrations": "a.csv"}}, "dataset.narrations"),
    ({"name": "x", "dataset": {"root": ".", "narrations": []}, "executor": {"workers": "two"}}, "executor.workers"),
    ({"name": "x", "dataset": {"root": ".", "narrations": []}, "stages": {"contact": {"n_points": "many"}}},
     "contact"),
    ({"name": "x", "dataset": {"root": ".", "narrations": []}, "stages": {"nosuchstage": {}}}, "nosuchstage"),
    ({"name": "x", "dataset": {"root": ".", "narrations": []}, "bogus": 1}, "bogus"),
    ([1, 2], "(top level)"),
]


@pytest.mark.parametrize(("doc", "field"), BAD_MANIFESTS)
def test_bad_manifests_name_the_field(tmp_path, doc, field):
    import yaml

    p = tmp_path / "m.yaml"
    p.write_text(yaml.safe_dump(doc))
    with pytest.raises(ManifestError) as e:
        from egomine.engine.context import RunContext
        from egomine.engine.runner import validate_stage_config
        from egomine.engine.stage import discover

        validate_stage_config(RunContext(load_manifest(p), discover()))
    assert field in str(e.value) and str(p) in str(e.value)


@pytest.mark.parametrize("escape", ["../../etc/passwd", "/etc/passwd", "sub/../../outside.csv"])
def test_dataset_paths_escaping_the_root_are_refused(tmp_path, escape):
    from egomine.io.dataset import Dataset

    (tmp_path / "root").mkdir()
    m = parse_manifest({"name": "x", "store": str(tmp_path / "s"),
                        "dataset": {"root": str(tmp_path / "root"), "narrations": [escape]}}, tmp_path / "m.yaml")
    with pytest.raises(EgomineError, match="narrations"):
        Dataset(m.dataset, m.base_dir).narrations()
