"""Frame sources: EPIC rgb_frames folders and tars, and video files via PyAV. All give uint8 BGR.

Frame numbers are 1-based and count at the dataset's rate F (EPIC: 60 or 50, see epic.py).
In a video file frame k is the decoded frame whose presentation time (from the stream start) is
nearest to ``t = (k - 1) / F``. Why: the extracted JPEGs were made by resampling the video at
rate F with frame 1 at t = 0, and a rate conversion picks the nearest source frame for each
output slot (ffmpeg's ``fps`` filter rounds to nearest), so the same k names the same image in a
video and in its rgb_frames. A 59.94 fps video counted at F = 60 repeats one native frame every
1000 numbers (native index = k - 1 only for the first ~8 s).
"""

from __future__ import annotations

import math
import os
import re
import tarfile
from collections import OrderedDict
from collections.abc import Iterable, Iterator, Sequence
from fractions import Fraction
from pathlib import Path
from typing import Protocol, runtime_checkable

import av
import cv2
import numpy as np

from egomine.errors import InputError
from egomine.io.epic import frame_rate_for, is_epic_video_id
from egomine.io.paths import safe_join, validate_id
from egomine.timing import timed

_JPEG_NAME = re.compile(r"(?:\./)?frame_(\d{10})\.jpg")
# A window whose next requested frame is further than this (seconds) gets its own seek.
_RESEEK_GAP_S = 2.0


@runtime_checkable
class FrameSource(Protocol):
    @property
    def size(self) -> tuple[int, int]: ...  # (width, height)

    @property
    def num_frames(self) -> int: ...

    def read(self, frame: int) -> np.ndarray: ...

    def read_many(self, frames: Sequence[int]) -> dict[int, np.ndarray]: ...

    def close(self) -> None: ...


_MARKER = re.compile(rb"\xff+([^\x00\xff])")  # a marker inside entropy-coded data (0xFF00 is a stuffed byte)
# Markers that may sit between the scans of a progressive / multi-scan JPEG (each with a length).
_BETWEEN_SCANS = {0xC4, 0xCC, 0xDA, 0xDB, 0xDC, 0xDD, 0xFE, *range(0xE0, 0xF0)}
_FRAME_HEADERS = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


def jpeg_problem(data: bytes) -> str | None:
    """Why ``data`` is not a complete JPEG (None when its structure is sound).

    libjpeg decodes a file garbled after its header with only a printed warning, filling what it
    could not read with grey; this walks the markers instead: the header segments up to the first
    scan, then each scan's entropy-coded data, which may hold only stuffed bytes (0xFF00) and restart
    markers in sequence, up to the next scan or the end-of-image marker. Random bytes put a stray
    marker in the data within a few hundred bytes; a cut file has no end-of-image marker.
    """
    n = len(data)
    if n < 4 or data[:2] != b"\xff\xd8":
        return "not a JPEG (no start-of-image marker)"
    pos, seen_frame, first = 2, False, True
    while True:
        # Marker segments (the header, or tables between scans) up to a start-of-scan.
        while True:
            if pos + 2 > n or data[pos] != 0xFF:
                return f"broken marker structure at byte {pos}"
            while pos < n and data[pos] == 0xFF:
                pos += 1
            code = data[pos] if pos < n else -1
            if code == 0xD9 and not first:
                return None
            if pos + 3 > n:
                return f"broken marker structure at byte {pos - 1}"
            if not first and code not in _BETWEEN_SCANS:
                return f"corrupt image data (stray marker 0xFF{code:02X} at byte {pos - 1})"
            length = int.from_bytes(data[pos + 1:pos + 3], "big")
            if code < 0 or length < 2 or pos + 1 + length > n:
                return f"segment 0xFF{code:02X} at byte {pos - 1} runs past the end"
            if code == 0xDA and (length < 8 or length != 6 + 2 * data[pos + 3]):
                return f"broken scan header at byte {pos - 1}"
            seen_frame |= code in _FRAME_HEADERS
            pos += 1 + length
            if code == 0xDA:
                break
            if code == 0xD9:
                return "no image data before the end-of-image marker"
        if not seen_frame:
            return "no frame header before the image data"
        first, rst = False, 0
        while True:  # the scan's entropy-coded data: stuffed bytes and restart markers in sequence
            m = _MARKER.search(data, pos)
            if m is None:
                return "image data cut short (no end-of-image marker)"
            code = m[1][0]
            if not 0xD0 <= code <= 0xD7:
                break
            if code != 0xD0 + rst:
                return f"restart marker out of sequence at byte {m.start()}"
            rst, pos = (rst + 1) % 8, m.end()
        pos = m.end() - 2  # the marker that ends the scan, its 0xFF included


def _decode_jpeg(data: bytes, where: str) -> np.ndarray:
    problem = jpeg_problem(data) if data else "empty file"
    with timed("decode"):
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR) if problem is None else None
    if img is None:
        raise InputError(where, f"corrupt JPEG: {problem or 'not decodable'}")
    return img


class _JpegSource:
    """Shared logic of numbered-JPEG sources; subclasses provide ``_bytes(frame)`` and ``_present``."""

    _count: int
    _present: frozenset[int] = frozenset()
    _size: tuple[int, int] | None = None

    @property
    def num_frames(self) -> int:
        return self._count

    @property
    def frames_present(self) -> frozenset[int]:
        """The frame numbers that have a file (a partial extraction need not start at frame 1)."""
        return self._present

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) of the lowest-numbered frame that decodes (a few are tried)."""
        if self._size is None:
            first: InputError | None = None
            for k in sorted(self._present)[:5]:
                try:
                    h, w = self._read_any(k).shape[:2]
                except InputError as e:
                    first = first or e
                    continue
                self._size = (w, h)
                break
            else:
                raise first or InputError(self._where(), "no frames to take the frame size from")
        return self._size

    def _where(self) -> str:
        raise NotImplementedError

    def _read_any(self, frame: int) -> np.ndarray:
        data, where = self._bytes(frame)
        return _decode_jpeg(data, where)

    # Stages of one item read the same few frames again and again (candidates, the chosen view, the
    # footprint's later views, quality's checks): decoded frames are kept, up to this many bytes.
    CACHE_BYTES = 32 << 20

    def read(self, frame: int) -> np.ndarray:
        cache = self.__dict__.setdefault("_decoded", OrderedDict())
        if frame in cache:
            cache.move_to_end(frame)
            return cache[frame].copy()
        img = self._read_any(frame)
        w, h = self.size
        if img.shape[:2] != (h, w):
            raise InputError(self._bytes_where(frame),
                             f"frame {frame} is {img.shape[1]}x{img.shape[0]}, the video's frames are {w}x{h}")
        cache[frame] = img.copy()
        while len(cache) > 1 and sum(v.nbytes for v in cache.values()) > self.CACHE_BYTES:
            cache.popitem(last=False)
        return img

    def read_many(self, frames: Sequence[int]) -> dict[int, np.ndarray]:
        return {k: self.read(k) for k in sorted(set(frames))}

    def _bytes(self, frame: int) -> tuple[bytes, str]:
        raise NotImplementedError

    def _bytes_where(self, frame: int) -> str:
        raise NotImplementedError

    def close(self) -> None:
        pass


class RgbFramesFolder(_JpegSource):
    """An EPIC ``rgb_frames/PXX_YY/`` folder of ``frame_%010d.jpg`` files, 1-based."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise InputError(self.folder, "frames folder does not exist")
        try:
            self._present = frozenset(
                int(m[1]) for e in os.scandir(self.folder) if (m := _JPEG_NAME.fullmatch(e.name)))
        except OSError as e:  # a linked folder on a disk that is gone, or not readable
            raise InputError(self.folder, f"cannot list frames folder: {e.strerror or e}") from e
        # The highest frame number, not the number of files: a missing frame must not shorten the video.
        self._count = max(self._present, default=0)

    def _where(self) -> str:
        return str(self.folder)

    def _bytes_where(self, frame: int) -> str:
        return str(self.folder / f"frame_{frame:010d}.jpg")

    def _bytes(self, frame: int) -> tuple[bytes, str]:
        path = self.folder / f"frame_{frame:010d}.jpg"
        try:
            return path.read_bytes(), str(path)
        except OSError as e:
            raise InputError(path, f"cannot read frame {frame}: {e.strerror or e}") from e


class RgbFramesTar(_JpegSource):
    """The same JPEGs inside a per-video ``rgb_frames/PXX_YY.tar``, read in place (index built once)."""

    def __init__(self, tar_path: Path):
        self.path = Path(tar_path)
        try:
            self._tar = tarfile.open(self.path, "r:")  # uncompressed only: members need random access
            self._index = {
                int(m[1]): info
                for info in self._tar.getmembers()
                if info.isfile() and (m := _JPEG_NAME.fullmatch(info.name))
            }
        except (OSError, tarfile.TarError) as e:
            raise InputError(self.path, f"not a readable uncompressed tar of frames: {e}") from e
        self._present = frozenset(self._index)
        self._count = max(self._index, default=0)  # a missing frame must not shorten the video

    def _where(self) -> str:
        return str(self.path)

    def _bytes_where(self, frame: int) -> str:
        return f"{self.path}[frame_{frame:010d}.jpg]"

    def _bytes(self, frame: int) -> tuple[bytes, str]:
        where = self._bytes_where(frame)
        info = self._index.get(frame)
        if info is None:
            raise InputError(where, f"frame {frame} not in tar")
        try:
            f = self._tar.extractfile(info)
            return (f.read() if f else b""), where
        except (OSError, tarfile.TarError) as e:
            raise InputError(where, f"cannot read frame {frame}: {e}") from e

    def close(self) -> None:
        self._tar.close()


class VideoFile:
    """A video file read with PyAV; frame k (1-based, counted at ``frame_rate``) is the frame nearest (k-1)/F.

    ``frame_rate`` None means the stream's own average rate.
    """

    def __init__(self, path: Path, frame_rate: float | None = None):
        self.path = Path(path)
        try:
            self._container = av.open(str(self.path))
            self._stream = self._container.streams.video[0]
        except (av.FFmpegError, IndexError, OSError, UnicodeDecodeError) as e:  # garbled metadata: Unicode
            raise InputError(self.path, f"not a readable video file: {e}") from e
        self._stream.thread_type = "AUTO"
        native = self._stream.average_rate or self._stream.guessed_rate
        self.native_fps = float(native) if native else 30.0
        self.frame_rate = float(frame_rate) if frame_rate else self.native_fps
        tb = self._stream.time_base
        self._tb = float(tb) if tb else 1.0 / av.time_base
        self._start = self._stream.start_time or 0
        if self._stream.frames:
            duration = self._stream.frames / self.native_fps
        elif self._stream.duration:
            duration = self._stream.duration * self._tb
        else:
            duration = (self._container.duration or 0) / av.time_base
        self._num_frames = max(0, math.floor(duration * self.frame_rate + 1e-6))
        ctx = self._stream.codec_context
        self._size = (ctx.width, ctx.height)
        # A paused decode and its last two frames, so that reading on forward needs no new seek.
        self._decoder: Iterator[tuple[float, av.VideoFrame]] | None = None
        self._kept: list[tuple[float, av.VideoFrame]] = []

    @property
    def size(self) -> tuple[int, int]:
        return self._size

    @property
    def num_frames(self) -> int:
        return self._num_frames

    def time_of(self, frame: int) -> float:
        """Presentation time (s from the stream start) that frame number ``frame`` stands for."""
        return (frame - 1) / self.frame_rate

    def read(self, frame: int) -> np.ndarray:
        return self.read_many([frame])[frame]

    def read_many(self, frames: Sequence[int]) -> dict[int, np.ndarray]:
        """Decode the requested frames; one seek per window of nearby frames, decoding forward only."""
        wanted = sorted(set(frames))
        for k in wanted:
            if not 1 <= k <= self._num_frames:
                raise InputError(self.path, f"frame {k} outside 1..{self._num_frames}")
        out: dict[int, np.ndarray] = {}
        window: list[int] = []
        for k in wanted:
            if window and self.time_of(k) - self.time_of(window[-1]) > _RESEEK_GAP_S:
                out.update(self._decode_window(window))
                window = []
            window.append(k)
        if window:
            out.update(self._decode_window(window))
        return out

    def _frames_from(self, t: float) -> Iterable[tuple[float, av.VideoFrame]]:
        """(time, frame) from the keyframe at or before ``t`` onwards."""
        margin = 0.0
        while True:
            target = max(0.0, t - margin)
            self._container.seek(self._start + int(target / self._tb), stream=self._stream, backward=True)
            it = self._container.decode(self._stream)
            first = next(it, None)
            if first is None:
                return
            t0 = (first.pts - self._start) * self._tb if first.pts is not None else 0.0
            # Some demuxers land after the target; back off until the first frame is not late.
            if t0 <= t + 0.5 / self.native_fps or target == 0.0:
                yield t0, first
                for f in it:
                    yield ((f.pts - self._start) * self._tb if f.pts is not None else t0), f
                return
            margin = max(1.0, 2 * margin)

    def _frames_for(self, t: float) -> Iterable[tuple[float, av.VideoFrame]]:
        """Frames from before ``t`` on: continue the last decode if ``t`` lies just ahead of it, else seek."""
        kept = self._kept
        if self._decoder is not None and kept and kept[0][0] <= t <= kept[-1][0] + _RESEEK_GAP_S:
            yield from kept  # the two frames around where the last window stopped
        else:
            self._decoder = iter(self._frames_from(t))
        # Not ``yield from``: closing this generator must leave the decoder paused, not closed.
        for item in self._decoder:  # noqa: UP028
            yield item

    def _decode_window(self, ks: list[int]) -> dict[int, np.ndarray]:
        times = [self.time_of(k) for k in ks]
        out: dict[int, np.ndarray] = {}
        prev: tuple[float, av.VideoFrame] | None = None
        cur: tuple[float, av.VideoFrame] | None = None
        i = 0
        try:
            for cur in self._frames_for(times[0]):
                t, f = cur
                # Every target up to this frame's time is now settled: nearest of prev and this one.
                while i < len(ks) and times[i] <= t:
                    best = f if prev is None or abs(t - times[i]) < abs(prev[0] - times[i]) else prev[1]
                    out[ks[i]] = best.to_ndarray(format="bgr24")
                    i += 1
                if i == len(ks):
                    break
                prev = cur
        except av.FFmpegError as e:
            self._decoder = None
            raise InputError(self.path, f"corrupt video while decoding frame {ks[i]}: {e}") from e
        if i == len(ks):
            self._kept = [x for x in (prev, cur) if x is not None]
            return out
        self._decoder, self._kept = None, []
        # Targets after the last decoded frame: take it if within one native frame period.
        while i < len(ks) and prev is not None and times[i] - prev[0] <= 1.0 / self.native_fps:
            out[ks[i]] = prev[1].to_ndarray(format="bgr24")
            i += 1
        if i < len(ks):
            raise InputError(self.path, f"video ends before frame {ks[i]} (truncated or corrupt?)")
        return out

    def close(self) -> None:
        self._container.close()


def _rate(fps: float) -> Fraction:
    """Exact rate for ``fps``: NTSC rates (29.97, 59.94...) become N*1000/1001."""
    n = round(fps * 1.001)
    if abs(fps - n * 1000 / 1001) < 1e-3 and abs(fps - round(fps)) > 1e-3:
        return Fraction(n * 1000, 1001)
    return Fraction(fps).limit_denominator(1001)


def write_video_mp4(path: Path, frames: Iterable[np.ndarray], fps: float, *, crf: int = 18) -> None:
    """Encode uint8 BGR frames as an mp4 (h264 via libx264 if available, else mpeg4), yuv420p, atomically.

    Deterministic: the same frames give the same bytes (one encoder thread, x264 without mbtree)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix or '.mp4'}")
    rate = _rate(fps)
    codec = "libx264" if "libx264" in av.codecs_available else "mpeg4"
    try:
        with av.open(str(tmp), mode="w", format="mp4") as out:
            stream = None
            for img in frames:
                if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
                    raise ValueError(f"frames must be uint8 HxWx3 BGR, got {img.dtype} {img.shape}")
                if stream is None:
                    h, w = img.shape[:2]
                    if w % 2 or h % 2:
                        raise ValueError(f"yuv420p needs even width and height, got {w}x{h}")
                    stream = out.add_stream(codec, rate=rate)
                    stream.width, stream.height, stream.pix_fmt = w, h, "yuv420p"
                    # One thread: x264's output depends on its thread count (auto: from the core count).
                    stream.codec_context.thread_count = 1
                    gop = max(1, round(float(rate)))  # a keyframe per second keeps seeks cheap
                    if codec == "libx264":
                        # No macroblock tree: with it (x264's default) encoding the same frames again in
                        # one process gave other bytes, pixels up to 40 levels apart, threaded or not;
                        # mbtree=0 (or no-asm=1) gives the same bytes every time.
                        stream.options = {"crf": str(crf), "preset": "veryfast", "g": str(gop),
                                          "x264-params": "mbtree=0"}
                    else:
                        stream.codec_context.gop_size, stream.bit_rate = gop, 8_000_000
                elif img.shape[:2] != (stream.height, stream.width):
                    raise ValueError(f"frame size changed to {img.shape[1]}x{img.shape[0]}")
                out.mux(stream.encode(av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="bgr24")))
            if stream is None:
                raise ValueError("no frames to write")
            out.mux(stream.encode())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def open_frame_source(root: Path, participant_id: str, video_id: str, prefer: str = "auto",
                      frame_rate: float | None = None) -> FrameSource:
    """Open a video's frames in the EPIC layout: rgb_frames folder, rgb_frames tar, or videos/*.MP4.

    ``prefer`` is "rgb_frames", "videos" or "auto" (rgb_frames first, then videos). An empty
    ``participant_id`` means a layout without participant folders (``root/rgb_frames/<id>``...).
    ``frame_rate`` is the rate a video file's frames count at (None: the EPIC rule for EPIC ids,
    else the stream's own rate).
    """
    pid = validate_id(participant_id, "participant_id") if participant_id else ""
    vid = validate_id(video_id, "video_id")
    if prefer not in ("auto", "rgb_frames", "videos"):
        raise ValueError(f"prefer must be auto, rgb_frames or videos, got {prefer!r}")
    for kind, path in frame_candidates(root, pid, vid, prefer):
        if kind == "folder" and path.is_dir():
            return RgbFramesFolder(path)
        if kind == "tar" and path.is_file():
            return RgbFramesTar(path)
        if kind == "video" and path.is_file():
            if frame_rate is None and is_epic_video_id(vid):
                frame_rate = frame_rate_for(vid)
            return VideoFile(path, frame_rate)
    tried = [p for _, p in frame_candidates(root, pid, vid, prefer)]
    raise InputError(tried[0], f"no frames for video {vid}; tried {', '.join(map(str, tried))}")


def frame_candidates(
    root: Path, participant_id: str, video_id: str, prefer: str = "auto"
) -> list[tuple[str, Path]]:
    """(kind, path) of the places a video's frames may be, in the order they are tried."""
    rgb = [
        ("folder", safe_join(root, participant_id, "rgb_frames", video_id)),
        ("tar", safe_join(root, participant_id, "rgb_frames", f"{video_id}.tar")),
    ]
    vids = [
        ("video", safe_join(root, participant_id, "videos", f"{video_id}{ext}")) for ext in (".MP4", ".mp4")
    ]
    return {"rgb_frames": rgb, "videos": vids, "auto": rgb + vids}[prefer]


__all__ = [
    "FrameSource",
    "RgbFramesFolder",
    "RgbFramesTar",
    "VideoFile",
    "write_video_mp4",
    "open_frame_source",
    "frame_candidates",
]
