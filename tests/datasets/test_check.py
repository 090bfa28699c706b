"""``Dataset.check`` / ``egomine check`` on Ego4D and generic layouts: what is missing or malformed, and where."""

from __future__ import annotations

import shutil

import yaml

from egomine.cli import main
from egomine.io.dataset import Dataset
from tests.datasets.conftest import GENERIC_VIDEO, ego4d_manifest, generic_manifest


def _problems(m) -> list:
    return Dataset(m.dataset, m.base_dir).check()


def test_ego4d_check_is_clean_then_names_a_missing_video_and_a_bad_json_line(ego4d_root, tmp_path):
    root = tmp_path / "ego4d"
    shutil.copytree(ego4d_root, root)
    m = ego4d_manifest(root, tmp_path / "store")
    assert _problems(m) == []
    (video,) = (root / "v2" / "full_scale").glob("*.mp4")
    (dets,) = (root / "detections").glob("*.jsonl")
    lines = dets.read_text().splitlines()
    lines[2] = lines[2][: len(lines[2]) // 2]  # a truncated record on line 3
    dets.write_text("\n".join(lines) + "\n")
    video.unlink()
    problems = _problems(m)
    assert any(p.path == str(video) and "no video file" in p.reason for p in problems)
    shutil.copytree(ego4d_root / "v2" / "full_scale", root / "v2" / "full_scale", dirs_exist_ok=True)
    (bad,) = _problems(m)
    assert (bad.path, bad.line) == (str(dets), 3) and "bad detections record" in bad.reason


def test_ego4d_check_names_a_missing_fho_file_once(ego4d_root, tmp_path):
    root = tmp_path / "ego4d"
    shutil.copytree(ego4d_root, root)
    (root / "v2" / "annotations" / "fho_main.json").unlink()
    m = ego4d_manifest(root, tmp_path / "store", detections=None)
    problems = _problems(m)
    assert [p.path for p in problems] == [str(root / "v2" / "annotations" / "fho_main.json")]


def test_generic_check_names_missing_rate_and_malformed_rows(generic_root, tmp_path):
    src, rate = generic_root
    root = tmp_path / "generic"
    shutil.copytree(src, root)
    assert _problems(generic_manifest(root, rate, tmp_path / "s")) == []
    csv = root / "narrations.csv"
    csv.write_text(csv.read_text() + f"x_9,{GENERIC_VIDEO},4.0,not-a-time,take,knife,take knife\n")
    n_lines = len(csv.read_text().splitlines())
    m = generic_manifest(root, rate, tmp_path / "s", frame_rate=None)
    problems = _problems(m)
    assert any(p.line == n_lines and "stop_sec" in p.reason for p in problems)
    # A folder of JPEGs has no rate: every row of the video says so, naming the manifest field.
    assert any("frame_rate" in p.reason and p.line == 2 for p in problems)


def test_cli_check_prints_file_and_line_and_fails(ego4d_root, tmp_path, capsys):
    root = tmp_path / "ego4d"
    shutil.copytree(ego4d_root, root)
    (dets,) = (root / "detections").glob("*.jsonl")
    dets.write_text(dets.read_text().replace('"frame": 5,', '"frame": "five",', 1))
    manifest = tmp_path / "m.yaml"
    manifest.write_text(yaml.safe_dump({"name": "t", "dataset": {
        "format": "ego4d", "root": str(root), "narrations": ["v2/annotations/narration.json"],
        "fho": "v2/annotations/fho_main.json", "detections": "detections"}}))
    assert main(["check", "-m", str(manifest)]) == 1
    assert f"{dets}:5:" in capsys.readouterr().out
