"""Malformed manifests and damaged stores, through the ``egomine`` command as a user runs it.

Each case asserts a clear message naming the file (and the field, line or item), the documented
exit code (README "Exit codes": 2 refused, 3 items failed, 4 nothing produced, 1 problems found),
no traceback, and the store unchanged for everything the case did not touch.
"""

from __future__ import annotations

import copy
import dataclasses
import errno
import json
import logging
import os
import shutil
import tempfile
from pathlib import Path

import pytest
import yaml

from egomine.cli import main
from egomine.engine import stage as stage_mod
from egomine.engine.outcome import skip
from egomine.engine.store import Store
from egomine.errors import EXIT_ITEMS_FAILED, EXIT_NOTHING_PRODUCED, EXIT_OK, EXIT_PROBLEMS, EXIT_REFUSED
from egomine.shards.index import ShardIndex, run_index_path
from tests.scale.helpers import snapshot

NARR = "EPIC_100_train.csv"


def base_manifest(root: Path, store: Path) -> dict:
    return {"name": "test", "store": str(store),
            "dataset": {"root": str(root), "narrations": [NARR], "verb_classes": "EPIC_100_verb_classes.csv",
                        "noun_classes": "EPIC_100_noun_classes.csv", "video_info": "EPIC_100_video_info.csv",
                        "frames": "rgb_frames"}}


@pytest.fixture(autouse=True)
def _quiet_logging():
    yield
    root = logging.getLogger()
    for h in list(root.handlers):  # main() installs one bound to this test's captured stderr
        root.removeHandler(h)


def cli(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return rc, out, err


@pytest.fixture(scope="module")
def mined(synth_root, tmp_path_factory) -> tuple[Path, Path]:
    """(dataset root, store) with the whole pipeline run once; cases copy the store."""
    work = tmp_path_factory.mktemp("mined")
    path = work / "m.yaml"
    path.write_text(yaml.safe_dump(base_manifest(synth_root, work / "store")))
    assert main(["run", "shard", "-m", str(path), "-q"]) == EXIT_OK
    logging.getLogger().handlers.clear()
    return synth_root, work / "store"


# -- malformed manifests: refused before any work, with the file and the field named -------------
def _stage(name: str, **params):
    return lambda d: d.setdefault("stages", {}).setdefault(name, {}).update(params)


def _set(path: str, value):
    def f(d):
        *head, last = path.split(".")
        for k in head:
            d = d.setdefault(k, {})
        d[last] = value
    return f


def _drop(key: str):
    return lambda d: d.pop(key)


NAN, INF = float("nan"), float("inf")
MANIFESTS = {
    # names used as file names in the store
    "name_dotdot_slash": (_set("name", "../evil"), "name"),
    "name_slash": (_set("name", "a/b"), "name"),
    "name_dotdot": (_set("name", ".."), "name"),
    "name_empty": (_set("name", ""), "name"),
    "name_backslash": (_set("name", "x\\y"), "name"),
    "name_inner_dotdot": (_set("name", "a..b"), "name"),
    "name_absolute": (_set("name", "/tmp/x"), "name"),
    "name_not_a_string": (_set("name", ["a"]), "name"),
    "stage_name_with_slash": (_set("stages", {"../shard": {}}), "stages"),
    # shard
    "samples_per_shard_zero": (_stage("shard", samples_per_shard=0), "stages.shard.samples_per_shard"),
    "samples_per_shard_negative": (_stage("shard", samples_per_shard=-3), "stages.shard.samples_per_shard"),
    "samples_per_shard_bool": (_stage("shard", samples_per_shard=True), "stages.shard.samples_per_shard"),
    "crop_margin_nan": (_stage("shard", crop_margin=NAN), "stages.shard.crop_margin"),
    "crop_margin_inf": (_stage("shard", crop_margin=INF), "stages.shard.crop_margin"),
    "crop_margin_negative": (_stage("shard", crop_margin=-0.1), "stages.shard.crop_margin"),
    "crop_margin_string": (_stage("shard", crop_margin="wide"), "stages.shard.crop_margin"),
    "jpeg_quality_101": (_stage("shard", jpeg_quality=101), "stages.shard.jpeg_quality"),
    "jpeg_quality_zero": (_stage("shard", jpeg_quality=0), "stages.shard.jpeg_quality"),
    "jpeg_quality_float": (_stage("shard", jpeg_quality=95.5), "stages.shard.jpeg_quality"),
    # detection and contact
    "hand_min_score_above_1": (_stage("detect", hand_min_score=1.5), "stages.detect.hand_min_score"),
    "object_min_score_negative": (_stage("detect", object_min_score=-0.2), "stages.detect.object_min_score"),
    "before_s_negative": (_stage("detect", before_s=-1.0), "stages.detect.before_s"),
    "after_s_nan": (_stage("detect", after_s=NAN), "stages.detect.after_s"),
    "before_s_inf": (_stage("detect", before_s=INF), "stages.detect.before_s"),
    "before_s_string": (_stage("detect", before_s="two"), "stages.detect.before_s"),
    "contact_n_keep_zero": (_stage("contact", n_keep=0), "stages.contact.n_keep"),
    "contact_n_sample_negative": (_stage("contact", n_sample=-1), "stages.contact.n_sample"),
    "contact_tolerance_negative": (_stage("contact", tolerance_s=-0.5), "stages.contact.tolerance_s"),
    "contact_points_below_3": (_stage("contact", min_contour_points=2), "stages.contact.min_contour_points"),
    # pre-contact and homography
    "min_inlier_ratio_above_1": (_stage("precontact", min_inlier_ratio=1.2), "stages.precontact.min_inlier_ratio"),
    "ratio_zero": (_stage("precontact", ratio=0.0), "stages.precontact.ratio"),
    "ratio_above_1": (_stage("precontact", ratio=1.5), "stages.precontact.ratio"),
    "estimator_unknown": (_stage("precontact", estimator="bogus"), "stages.precontact.estimator"),
    "features_unknown": (_stage("precontact", features="surfy"), "stages.precontact.features"),
    "min_inliers_below_4": (_stage("precontact", min_inliers=2), "stages.precontact.min_inliers"),
    "threshold_px_zero": (_stage("precontact", threshold_px=0.0), "stages.precontact.threshold_px"),
    "min_box_iou_2": (_stage("precontact", min_box_iou=2.0), "stages.precontact.min_box_iou"),
    "plate_min_diff_300": (_stage("precontact", plate_min_diff=300.0), "stages.precontact.plate_min_diff"),
    "max_scale_change_below_1": (_stage("precontact", max_scale_change=0.5), "stages.precontact.max_scale_change"),
    "plate_not_bool": (_stage("precontact", plate=1), "stages.precontact.plate"),
    # the other stages
    "iou_below_above_1": (_stage("tooluse", iou_below=1.1), "stages.tooluse.iou_below"),
    "far_frac_negative": (_stage("correspond", far_frac=-0.5), "stages.correspond.far_frac"),
    "colour_clusters_zero": (_stage("segment", colour_clusters=0), "stages.segment.colour_clusters"),
    "neighbour_offsets_float": (_stage("quality", neighbour_offsets=[1.5]), "stages.quality.neighbour_offsets"),
    "neighbour_offsets_not_list": (_stage("quality", neighbour_offsets="x"), "stages.quality.neighbour_offsets"),
    "tools_unknown": (_stage("clips", tools=["knife", "lightsaber"]), "stages.clips.tools"),
    "max_use_gap_negative": (_stage("clips", max_use_gap_s=-10.0), "stages.clips.max_use_gap_s"),
    "hfov_180": (_stage("grasp_eval", hfov_deg=180.0), "stages.grasp_eval.hfov_deg"),
    "near_beyond_far": (_stage("grasp_eval", near_m=1.0, far_m=0.5), "stages.grasp_eval.far_m"),
    "search_unknown": (_stage("grasp_eval", search="around"), "stages.grasp_eval.search"),
    "unknown_stage": (_stage("nosuch", x=1), "stages.nosuch"),
    "unknown_param": (_stage("detect", nope=1), "stages.detect.nope"),
    "stages_not_a_mapping": (_set("stages", [1, 2]), "stages"),
    "stage_params_not_a_mapping": (_set("stages", {"shard": 5}), "stages.shard"),
    # dataset, selection, executor, backends, synth, store
    "hand_threshold_above_1": (_set("dataset.hand_threshold", 1.5), "dataset.hand_threshold"),
    "object_threshold_negative": (_set("dataset.object_threshold", -0.1), "dataset.object_threshold"),
    "hand_threshold_nan": (_set("dataset.hand_threshold", NAN), "dataset.hand_threshold"),
    "detection_size_zero": (_set("dataset.detection_size", [0, 256]), "dataset.detection_size"),
    "frame_rate_zero": (_set("dataset.frame_rate", 0), "dataset.frame_rate"),
    "format_unknown": (_set("dataset.format", "youtube"), "dataset.format"),
    "narrations_not_a_list": (_set("dataset.narrations", 5), "dataset.narrations"),
    "dataset_missing": (_drop("dataset"), "dataset"),
    "dataset_unknown_key": (_set("dataset.colour", "red"), "dataset.colour"),
    "workers_zero": (_set("executor.workers", 0), "executor.workers"),
    "executor_unknown": (_set("executor.kind", "gpu"), "executor.kind"),
    "max_items_zero": (_set("select.max_items", 0), "select.max_items"),
    "max_items_inf": (_set("select.max_items", INF), "select.max_items"),
    "unknown_top_level": (_set("stagez", {}), "stagez"),
    "backend_capability_unknown": (_set("backends", {"teleport": {"name": "x"}}), "backends.teleport"),
    "backend_name_unknown": (_set("backends", {"segment": {"name": "nosuch"}}), "backends.segment.name"),
    "backend_weights_missing": (_set("backends", {"segment": {"name": "sam", "weights": "/nonexistent/sam"}}),
                                "backends.segment.weights"),
    "backend_needs_weights": (_set("backends", {"segment": {"name": "sam"}}), "backends.segment"),
    "backend_config_unknown": (_set("backends", {"segment": {"name": "classical", "config": {"bogus": 1}}}),
                               "backends.segment.config"),
    "synth_videos_zero": (_set("synth", {"videos": 0}), "synth.videos"),
}


@pytest.mark.parametrize("case", sorted(MANIFESTS))
def test_malformed_manifest_is_refused_by_run_and_check(case, mined, tmp_path, capsys):
    root, store = mined
    data = copy.deepcopy(base_manifest(root, store))
    mutate, field = MANIFESTS[case]
    mutate(data)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    before = snapshot(store)
    for cmd in (["run", "shard"], ["check"]):
        rc, _, err = cli(capsys, *cmd, "-m", str(path))
        assert rc == EXIT_REFUSED, (cmd, err)
        assert str(path) in err and field in err, err
    assert snapshot(store) == before


RAW = {
    "yaml_syntax": (b"name: [unclosed\n", "(yaml)"),
    "top_level_list": (b"- 1\n- 2\n", "(top level)"),
    "empty_file": (b"", "(top level)"),
    "not_utf8": (b"name: \xff\xfe\n", "(file)"),
}


@pytest.mark.parametrize("case", sorted(RAW))
def test_unreadable_manifest_file_is_named(case, tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_bytes(RAW[case][0])
    rc, _, err = cli(capsys, "run", "shard", "-m", str(path))
    assert rc == EXIT_REFUSED and str(path) in err and RAW[case][1] in err


def test_missing_manifest_and_folder_as_manifest(tmp_path, capsys):
    for path in (tmp_path / "nope.yaml", tmp_path):
        rc, _, err = cli(capsys, "status", "-m", str(path))
        assert rc == EXIT_REFUSED and str(path) in err and "(file)" in err


@pytest.mark.parametrize("where", ["store_is_a_file", "store_parent_is_a_file"])
def test_store_path_that_is_a_file(where, mined, tmp_path, capsys):
    root, _ = mined
    f = tmp_path / "afile"
    f.write_text("x")
    store = f if where == "store_is_a_file" else f / "store"
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(base_manifest(root, store)))
    rc, _, err = cli(capsys, "run", "shard", "-m", str(path), "-q")
    assert rc == EXIT_REFUSED and str(f) in err, err
    assert f.read_text() == "x"


# -- damaged stores -------------------------------------------------------------------------------
@pytest.fixture
def work(mined, tmp_path) -> tuple[Path, Path]:
    """(manifest path, store): a private copy of the mined store."""
    root, store = mined
    mine = tmp_path / "store"
    shutil.copytree(store, mine)
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(base_manifest(root, mine)))
    return path, mine


def _shard(store: Path) -> Path:
    return next((store / "shards").glob("*.mcap"))


def _others(snap: dict, item: str) -> dict:
    """The part of a store snapshot that does not belong to ``item``."""
    return {"latest": {k: v for k, v in snap["latest"].items() if not k.endswith(f"/{item}.json")},
            "records": {k: v for k, v in snap["records"].items() if v[0] != item}}


def _item_record(store: Path, stage: str) -> tuple[str, Path]:
    s = Store(store)
    item = sorted(p.stem for p in (store / "latest" / stage).glob("*.json"))[0]
    return item, s.record_path(stage, s.latest_key(stage, item))


def _samples(store: Path) -> list[str]:
    return [e.sample_id for e in ShardIndex.load(run_index_path(store, "test"))]


SHARD_DAMAGE = {
    "garbage": lambda p: p.write_bytes(b"garbage" * 100),
    "truncated": lambda p: p.write_bytes(p.read_bytes()[: p.stat().st_size // 2]),
    "bit_flip": lambda p: p.write_bytes(p.read_bytes()[:-40] + bytes([p.read_bytes()[-40] ^ 1]) + p.read_bytes()[-39:]),
    "deleted": lambda p: p.unlink(),
}


@pytest.mark.parametrize("damage", sorted(SHARD_DAMAGE))
def test_damaged_shard_is_flagged_by_status_and_rewritten_by_run(damage, work, capsys):
    path, store = work
    shard = _shard(store)
    good = shard.read_bytes()
    samples = _samples(store)
    SHARD_DAMAGE[damage](shard)
    rc, out, _ = cli(capsys, "status", "-m", str(path))
    assert rc == EXIT_PROBLEMS and "DAMAGED" in out and shard.name in out
    rc, out, _ = cli(capsys, "run", "shard", "-m", str(path), "-q")
    assert rc == EXIT_OK and " 0 stage results computed" in out
    assert shard.read_bytes() == good and _samples(store) == samples
    assert cli(capsys, "status", "-m", str(path))[0] == EXIT_OK


def test_scrub_removes_a_corrupt_shard_and_the_next_run_rewrites_it(work, capsys):
    path, store = work
    shard = _shard(store)
    good = shard.read_bytes()
    shard.write_bytes(good[:-1] + bytes([good[-1] ^ 0xFF]))
    rc, out, _ = cli(capsys, "scrub", "-m", str(path))
    assert rc == EXIT_OK and "corrupt shards removed 1" in out and not shard.exists()
    assert cli(capsys, "run", "shard", "-m", str(path), "-q")[0] == EXIT_OK
    assert shard.read_bytes() == good


INDEX_DAMAGE = {
    "run_index_garbage": lambda s: run_index_path(s, "test").write_text("{not json"),
    "run_index_deleted": lambda s: run_index_path(s, "test").unlink(),
    "run_index_empty_list": lambda s: run_index_path(s, "test").write_text(
        json.dumps({"version": 1, "samples": [], "shards": []})),
    "finalize_memo_garbage": lambda s: next((s / "index" / "finalize").glob("*.json")).write_text("[[["),
    "record_index_garbage": lambda s: [p.write_bytes(b"\x00\xff garbage") for p in (s / "index" / "records").glob("seg-*")],
    "record_index_deleted": lambda s: shutil.rmtree(s / "index" / "records"),
    "item_hashes_garbage": lambda s: [p.write_text("[1, 2") for p in (s / "index" / "items").glob("*.json")],
    "item_hashes_wrong_length": lambda s: [p.write_text("[]") for p in (s / "index" / "items").glob("*.json")],
    "latest_pointer_garbage": lambda s: [p.write_text("garbage") for p in (s / "latest" / "segment").glob("*.json")],
    "stale_tmp_file": lambda s: (s / "records" / ".tmp-abandoned").write_bytes(b"half a record"),
}


@pytest.mark.parametrize("damage", sorted(INDEX_DAMAGE))
def test_damaged_index_or_pointer_costs_no_result(damage, work, capsys):
    path, store = work
    samples = _samples(store)
    before = snapshot(store)
    INDEX_DAMAGE[damage](store)
    rc, out, _ = cli(capsys, "run", "shard", "-m", str(path), "-q")
    assert rc == EXIT_OK and " 0 stage results computed" in out
    after = snapshot(store)
    assert after["records"] == before["records"] and after["objects"] == before["objects"]
    assert _samples(store) == samples


RECORD_DAMAGE = {
    "garbage": lambda p: p.write_text("{not json"),
    "empty": lambda p: p.write_bytes(b""),
    "wrong_key": lambda p: p.write_text(p.read_text().replace('"key": "', '"key": "0', 1)),
    "unknown_status": lambda p: p.write_text(p.read_text().replace('"status": "ok"', '"status": "great"')),
    "now_failed": lambda p: p.write_text(p.read_text().replace('"status": "ok"', '"status": "failed"')),
    "deleted": lambda p: p.unlink(),
    "not_a_mapping": lambda p: p.write_text("[1, 2, 3]"),
}


@pytest.mark.parametrize("damage", sorted(RECORD_DAMAGE))
def test_damaged_record_is_recomputed_and_nothing_else(damage, work, capsys):
    path, store = work
    item, rec = _item_record(store, "quality")
    before = snapshot(store)
    RECORD_DAMAGE[damage](rec)
    rc, out, _ = cli(capsys, "run", "shard", "-m", str(path), "-q")
    assert rc == EXIT_OK and " 1 stage results computed" in out, out
    after = snapshot(store)
    assert after == before  # the recomputed record says what it said before
    assert _others(after, item) == _others(before, item)


@pytest.mark.parametrize("damage", ["corrupt", "deleted"])
def test_damaged_object_is_recomputed(damage, work, capsys):
    path, store = work
    s = Store(store)
    item, rec_path = _item_record(store, "segment")
    rec = s.read_record("segment", rec_path.stem)
    obj = s.object_path(rec.outputs["graspable"])
    good = obj.read_bytes()
    before = snapshot(store)
    if damage == "corrupt":
        obj.write_bytes(b"x" + good[1:])
        rc, out, _ = cli(capsys, "scrub", "-m", str(path))
        assert rc == EXIT_OK and "corrupt removed 1" in out
    else:
        obj.unlink()
    rc, out, _ = cli(capsys, "run", "shard", "-m", str(path), "-q")
    assert rc == EXIT_OK
    assert obj.read_bytes() == good and snapshot(store) == before


def _fail_writes(monkeypatch, code: int) -> None:
    """Every store write fails with ``code`` (a read-only store, a full disk)."""
    def mkstemp(*a, **k):
        raise OSError(code, os.strerror(code))

    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)


@pytest.mark.parametrize("code", [errno.EROFS, errno.EACCES])
def test_read_only_store_with_everything_cached_runs(code, work, capsys, monkeypatch):
    path, store = work
    before = snapshot(store)
    _fail_writes(monkeypatch, code)
    rc, out, err = cli(capsys, "run", "shard", "-m", str(path), "-q")
    assert rc == EXIT_OK, err
    assert " 0 stage results computed" in out and snapshot(store) == before
    assert cli(capsys, "status", "-m", str(path))[0] == EXIT_OK


@pytest.mark.parametrize("code,words", [(errno.EROFS, "not writable"), (errno.EACCES, "not writable"),
                                        (errno.ENOSPC, "disk is full"), (errno.EDQUOT, "disk is full")])
def test_store_that_cannot_be_written_is_a_clear_error_and_stays_consistent(code, words, work, capsys,
                                                                             monkeypatch):
    path, store = work
    item, rec = _item_record(store, "quality")
    rec.unlink()
    before = snapshot(store)
    _fail_writes(monkeypatch, code)
    rc, _, err = cli(capsys, "run", "shard", "-m", str(path), "-q")
    assert rc == EXIT_REFUSED and words in err and str(store) in err, err
    assert snapshot(store) == before and not list(store.rglob(".tmp-*"))
    monkeypatch.undo()  # space freed / store made writable: the run resumes
    rc, out, _ = cli(capsys, "run", "shard", "-m", str(path), "-q")
    assert rc == EXIT_OK and " 1 stage results computed" in out


def test_disk_full_in_the_middle_of_writing_a_record(work, capsys, monkeypatch):
    path, store = work
    _, rec = _item_record(store, "shard")
    rec.unlink()
    real = os.fsync

    def fsync(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    # Where the item's writes are made durable, at its end: syncfs fails, and so does each fsync.
    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr("egomine.fileio._syncfs", lambda root: False)
    rc, _, err = cli(capsys, "run", "shard", "-m", str(path), "-q")
    assert rc == EXIT_REFUSED and "disk is full" in err
    assert not list(store.rglob(".tmp-*")) and not rec.exists()  # what did not become durable is not done
    monkeypatch.setattr(os, "fsync", real)
    assert cli(capsys, "run", "shard", "-m", str(path), "-q")[0] == EXIT_OK and rec.exists()


@pytest.mark.parametrize("folder", ["records/quality", "shards", "objects"])
def test_store_folder_replaced_by_a_file(folder, work, capsys):
    path, store = work
    item, rec = _item_record(store, "quality")
    if folder == "records/quality":
        rec.unlink()
    elif folder == "objects":
        s = Store(store)
        rec_q = s.read_record("quality", rec.stem)
        s.object_path(rec_q.outputs["data"]).unlink()
    target = store / folder
    shutil.rmtree(target)
    target.write_text("not a folder")
    rc, _, err = cli(capsys, "run", "shard", "-m", str(path), "-q")
    assert rc == EXIT_REFUSED and str(store) in err and "folder" in err, err
    assert target.read_text() == "not a folder"


# -- what runs end as: exit codes, the count and the first reasons ----------------------------------
@pytest.fixture
def patched_stage(monkeypatch):
    """Replace a stage's run (with a new version, so cached results do not hide it)."""
    def patch(name: str, run):
        specs = stage_mod.discover()
        new = dict(specs)
        new[name] = dataclasses.replace(specs[name], run=run, version=specs[name].version + 1000)
        monkeypatch.setitem(stage_mod._CACHE, "stages", new)
    return patch


def test_failed_items_exit_3_with_count_and_first_reasons(work, capsys, patched_stage):
    path, store = work
    before = snapshot(store)
    victim = sorted(p.stem for p in (store / "latest" / "quality").glob("*.json"))[0]
    real = stage_mod.discover()["quality"].run

    def run(ctx):
        if ctx.item.id == victim:
            raise RuntimeError("disk hiccup reading a frame")
        return real(ctx)

    patched_stage("quality", run)
    rc, out, err = cli(capsys, "run", "shard", "-m", str(path), "-q")
    assert rc == EXIT_ITEMS_FAILED
    assert "1 of 3 item(s) failed" in err and f"quality {victim}: RuntimeError: disk hiccup" in err
    after = snapshot(store)
    old_others = _others(before, victim)
    assert all(after["records"].get(k) == v for k, v in old_others["records"].items() if k[0] != "quality"
               and k[0] != "shard")
    rc, _, err = cli(capsys, "run", "shard", "-m", str(path), "-q", "--fail-fast")
    assert rc == EXIT_ITEMS_FAILED and "--fail-fast" in err and victim in err


def test_dataset_stage_failure_exits_3_with_its_message(work, capsys, patched_stage):
    path, _ = work

    def run(ctx):
        raise OSError("narrations unreadable")

    patched_stage("clips", run)
    rc, _, err = cli(capsys, "run", "shard", "-m", str(path), "-q")
    assert rc == EXIT_ITEMS_FAILED and "clips (dataset): OSError: narrations unreadable" in err


def test_every_item_skipped_for_its_data_writes_no_shard_and_exits_4(work, capsys, patched_stage):
    path, store = work
    patched_stage("precontact", lambda ctx: skip("homography_rejected", inliers=3))
    rc, out, err = cli(capsys, "run", "shard", "-m", str(path), "-q")
    assert rc == EXIT_NOTHING_PRODUCED and "no item reached shard" in err
    assert "homography_rejected" in out
    assert _samples(store) == []


def test_items_matching_nothing_exit_4(work, capsys):
    path, store = work
    before = snapshot(store)
    rc, _, err = cli(capsys, "run", "shard", "-m", str(path), "-q", "--items", "P99_*")
    assert rc == EXIT_NOTHING_PRODUCED and "no item matches --items" in err
    assert snapshot(store) == before


def test_run_of_some_items_keeps_every_items_shards(work, capsys):
    path, store = work
    samples = _samples(store)
    assert len(samples) == 3
    rc, _, _ = cli(capsys, "run", "shard", "-m", str(path), "-q", "--items", samples[0], "--force")
    assert rc == EXIT_OK and _samples(store) == samples


def _dataset_copy(root: Path, dst: Path, narrations: bytes) -> Path:
    shutil.copytree(root, dst, copy_function=os.link)
    (dst / NARR).unlink()
    (dst / NARR).write_bytes(narrations)
    return dst


def test_header_only_narrations_exit_4_and_say_why(mined, tmp_path, capsys):
    root, _ = mined
    header = (root / NARR).read_bytes().splitlines(keepends=True)[0]
    data = _dataset_copy(root, tmp_path / "data", header)
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(base_manifest(data, tmp_path / "store")))
    rc, _, err = cli(capsys, "run", "shard", "-m", str(path), "-q")
    assert rc == EXIT_NOTHING_PRODUCED and "nothing to mine" in err and "see the error above" not in err
    rc, out, _ = cli(capsys, "check", "-m", str(path))
    assert rc == EXIT_PROBLEMS and str(data / NARR) in out


@pytest.mark.parametrize("bad_row", [b"P01_101_999,not,a,row\n", b"P01_101_998,P01,P01_101,\xff\xfe bad bytes\n"])
def test_malformed_narration_rows_are_reported_by_run_and_the_rest_is_mined(bad_row, mined, tmp_path, capsys):
    root, store = mined
    data = _dataset_copy(root, tmp_path / "data", (root / NARR).read_bytes() + bad_row)
    mine = tmp_path / "store"
    shutil.copytree(store, mine)
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(base_manifest(data, mine)))
    rc, out, err = cli(capsys, "run", "shard", "-m", str(path), "-q")
    lines = (root / NARR).read_bytes().count(b"\n")
    assert rc == EXIT_OK and "1 problem(s) in the input files" in err
    assert f"{NARR}:{lines + 1}" in err, err
    assert len(_samples(mine)) == 3
