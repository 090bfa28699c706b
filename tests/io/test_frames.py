from __future__ import annotations

import tarfile

import av
import cv2
import numpy as np
import pytest

from egomine.errors import InputError
from egomine.io.frames import (
    FrameSource,
    RgbFramesFolder,
    RgbFramesTar,
    VideoFile,
    open_frame_source,
    write_video_mp4,
)

from .conftest import smooth_image


def _write_epic_layout(root, vid, n, fps, size=(320, 192)):
    """PXX/rgb_frames/VID/ JPEGs, PXX/rgb_frames/VID.tar with ./frame_*.jpg members, PXX/videos/VID.MP4."""
    pid = vid.split("_")[0]
    folder = root / pid / "rgb_frames" / vid
    folder.mkdir(parents=True)
    images = [smooth_image(k, *size) for k in range(1, n + 1)]
    for k, img in enumerate(images, start=1):
        cv2.imwrite(str(folder / f"frame_{k:010d}.jpg"), img, [cv2.IMWRITE_JPEG_QUALITY, 95])
    with tarfile.open(root / pid / "rgb_frames" / f"{vid}.tar", "w") as tar:
        for k in range(1, n + 1):
            tar.add(folder / f"frame_{k:010d}.jpg", arcname=f"./frame_{k:010d}.jpg")
    write_video_mp4(root / pid / "videos" / f"{vid}.MP4", iter(images), fps)
    return images


def _mad(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a.astype(np.int16) - b.astype(np.int16)).mean())


@pytest.mark.parametrize(("vid", "fps"), [("P01_01", 59.94), ("P01_101", 50.0)])
def test_folder_tar_and_video_give_the_same_frames(tmp_path, vid, fps):
    n = 45
    images = _write_epic_layout(tmp_path, vid, n, fps)
    pid = vid.split("_")[0]
    folder = open_frame_source(tmp_path, pid, vid, prefer="rgb_frames")
    tar = RgbFramesTar(tmp_path / pid / "rgb_frames" / f"{vid}.tar")
    video = open_frame_source(tmp_path, pid, vid, prefer="videos")
    assert isinstance(folder, RgbFramesFolder) and isinstance(video, VideoFile)
    for src in (folder, tar, video):
        assert isinstance(src, FrameSource)
        assert src.size == (320, 192) and src.num_frames == n
    ks = [1, 2, 3, 17, 30, 31, n]
    from_folder, from_tar, from_video = folder.read_many(ks), tar.read_many(ks), video.read_many(ks)
    for k in ks:
        assert from_folder[k].dtype == np.uint8 and from_folder[k].shape == (192, 320, 3)
        assert np.array_equal(from_folder[k], from_tar[k])
        assert np.array_equal(from_video[k], video.read(k))
        assert _mad(from_video[k], from_folder[k]) < 12
        # The right frame, not a neighbour: the truth is closest among k-1, k, k+1.
        errs = {j: _mad(from_video[k], images[j - 1]) for j in (k - 1, k, k + 1) if 1 <= j <= n}
        assert min(errs, key=errs.get) == k
    for src in (folder, tar, video):
        src.close()


def test_video_windows_far_apart_and_out_of_range(tmp_path):
    images = [smooth_image(k, 96, 64) for k in range(1, 201)]
    path = tmp_path / "v.mp4"
    write_video_mp4(path, images, 50.0)
    v = VideoFile(path, 50)
    assert v.num_frames == 200 and v.size == (96, 64)
    got = v.read_many([195, 3, 1, 120, 200])
    for k, img in got.items():
        errs = {j: _mad(img, images[j - 1]) for j in (k - 1, k, k + 1) if 1 <= j <= 200}
        assert min(errs, key=errs.get) == k
    for k in (0, 201):
        with pytest.raises(InputError, match="outside"):
            v.read(k)


def test_reading_forward_frame_by_frame_seeks_once(tmp_path):
    images = [smooth_image(k, 96, 64) for k in range(1, 81)]
    path = tmp_path / "v.mp4"
    write_video_mp4(path, images, 59.94)
    v = VideoFile(path, 60)
    seeks = []
    real = v._frames_from
    v._frames_from = lambda t: seeks.append(t) or real(t)
    one_by_one = [v.read(k) for k in range(10, 81, 3)]
    assert len(seeks) == 1
    fresh = VideoFile(path, 60).read_many(range(10, 81, 3))
    for k, img in zip(range(10, 81, 3), one_by_one, strict=True):
        assert np.array_equal(img, fresh[k])
    v.read(5)  # backwards: a new seek
    assert len(seeks) == 2


def test_frame_rate_maps_frame_numbers_to_time(tmp_path):
    # A 30 fps video counted at F = 60: frame k is t = (k-1)/60, i.e. native frame (k-1)/2.
    images = [smooth_image(k, 64, 64) for k in range(1, 21)]
    path = tmp_path / "v.mp4"
    write_video_mp4(path, images, 30.0)
    v = VideoFile(path, 60)
    assert v.num_frames == 40
    frames = v.read_many([1, 3, 21, 39])
    for k, img in frames.items():
        native = (k - 1) // 2 + 1
        errs = {j: _mad(img, images[j - 1]) for j in range(1, 21)}
        assert min(errs, key=errs.get) == native


def test_1080p_at_ntsc_rate(tmp_path):
    images = [smooth_image(k, 1920, 1080) for k in range(1, 4)]
    path = tmp_path / "P01_02.MP4"
    write_video_mp4(path, iter(images), 59.94)
    v = VideoFile(path, 60)
    assert v.size == (1920, 1080) and abs(v.native_fps - 60000 / 1001) < 1e-6
    assert _mad(v.read(2), images[1]) < 12


def test_truncated_and_garbage_video_raise_input_error(tmp_path):
    path = tmp_path / "v.mp4"
    write_video_mp4(path, [smooth_image(k, 64, 64) for k in range(1, 31)], 50.0)
    data = path.read_bytes()
    bad = tmp_path / "cut.mp4"
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError) as e:
        VideoFile(bad, 50).read_many(list(range(1, 31)))
    assert e.value.path == str(bad)
    # Index first (faststart), data cut: opens fine, then must fail on the missing frames.
    fast = tmp_path / "fast.mp4"
    with av.open(str(path)) as src, av.open(str(fast), "w", options={"movflags": "faststart"}) as dst:
        out = dst.add_stream_from_template(src.streams.video[0])
        for packet in src.demux(src.streams.video[0]):
            if packet.dts is not None:
                packet.stream = out
                dst.mux(packet)
    data = fast.read_bytes()
    assert data.find(b"moov") < 100
    bad.write_bytes(data[: len(data) * 2 // 3])
    with pytest.raises(InputError, match="cut.mp4"):
        VideoFile(bad, 50).read_many(list(range(1, 31)))
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"\x00" * 1000)
    with pytest.raises(InputError, match="junk.mp4"):
        VideoFile(junk, 50)


def test_write_video_rejects_bad_frames(tmp_path):
    with pytest.raises(ValueError, match="even"):
        write_video_mp4(tmp_path / "a.mp4", [np.zeros((63, 64, 3), np.uint8)], 50)
    with pytest.raises(ValueError, match="uint8"):
        write_video_mp4(tmp_path / "b.mp4", [np.zeros((64, 64), np.uint8)], 50)
    assert list(tmp_path.iterdir()) == []  # atomic: nothing half-written left behind


def test_missing_and_corrupt_jpegs(tmp_path):
    folder = tmp_path / "P01" / "rgb_frames" / "P01_01"
    folder.mkdir(parents=True)
    cv2.imwrite(str(folder / "frame_0000000001.jpg"), smooth_image(1, 32, 32))
    (folder / "frame_0000000002.jpg").write_bytes(b"\xff\xd8 not really a jpeg")
    src = RgbFramesFolder(folder)
    assert src.num_frames == 2 and src.size == (32, 32)
    with pytest.raises(InputError) as e:
        src.read(2)
    assert e.value.path.endswith("frame_0000000002.jpg")
    with pytest.raises(InputError, match="frame_0000000003.jpg"):
        src.read(3)


def test_open_frame_source_reports_paths_tried(tmp_path):
    with pytest.raises(InputError) as e:
        open_frame_source(tmp_path, "P01", "P01_01")
    for part in ("rgb_frames/P01_01", "P01_01.tar", "videos/P01_01.MP4"):
        assert part in str(e.value)
    with pytest.raises(ValueError, match="video_id"):
        open_frame_source(tmp_path, "P01", "../P01_01")
