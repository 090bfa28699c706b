from __future__ import annotations

import os

import pytest

from egomine.fileio import atomic_write
from egomine.io.paths import safe_join, validate_id


@pytest.mark.parametrize("good", ["P01_01", "P01_101_7", "77cc4654-4eec-44c6-af05-dbdf71f9a401", "a.b:c"])
def test_validate_id_accepts_dataset_ids(good):
    assert validate_id(good, "video_id") == good


@pytest.mark.parametrize("bad", ["", "../P01", "P01/01", "a..b", "P01 01", "/etc", "x\n"])
def test_validate_id_refuses_unsafe_ids_naming_what(bad):
    with pytest.raises(ValueError, match="video_id"):
        validate_id(bad, "video_id")


def test_safe_join_stays_under_root(tmp_path):
    assert safe_join(tmp_path, "P01", "rgb_frames") == (tmp_path / "P01" / "rgb_frames").resolve()
    assert safe_join(tmp_path, "", "rgb_frames/x.tar") == (tmp_path / "rgb_frames" / "x.tar").resolve()
    for parts in (("..", "x"), ("P01", "../../x"), ("/etc/passwd",), ("a/../../b",), ("a\\..\\b",)):
        with pytest.raises(ValueError, match="refused|escapes"):
            safe_join(tmp_path, *parts)


def test_safe_join_follows_links_the_user_made(tmp_path):
    # Frames on another disk, linked into the dataset root: the link is the user's layout.
    outside = tmp_path / "other-disk" / "P01"
    root = tmp_path / "root"
    (outside / "rgb_frames").mkdir(parents=True)
    root.mkdir()
    os.symlink(outside, root / "P01")
    path = safe_join(root, "P01", "rgb_frames")
    assert path == root.resolve() / "P01" / "rgb_frames" and path.is_dir()
    # Names stay names: a '..' cannot climb out through the link either.
    with pytest.raises(ValueError, match="escapes"):
        safe_join(root, "P01", "../..")


def test_atomic_write_replaces_and_leaves_no_temp(tmp_path):
    p = tmp_path / "sub" / "f.bin"
    atomic_write(p, b"one")
    atomic_write(p, b"two")
    assert p.read_bytes() == b"two"
    assert [q.name for q in p.parent.iterdir()] == ["f.bin"]
