"""The one object stages use to reach a dataset: narrations, classes, frames, detections, fingerprints.

Layouts under ``root``:

* epic100 — ``PXX/rgb_frames/PXX_YY/`` (or ``.tar``) or ``PXX/videos/PXX_YY.MP4``; detections
  ``<detections>/PXX/PXX_YY.pkl`` (the official HOA release, normalised coordinates).
* ego4d / generic — the same without the participant folder (``rgb_frames/<id>/``,
  ``videos/<id>.mp4``) when rows have no participant id; detections ``<detections>/<id>.jsonl``
  in pixels of ``detection_size``.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Literal, Protocol

import pydantic

from egomine.errors import InputError, ManifestError
from egomine.io.detections import read_detections_jsonl, threshold_detections
from egomine.io.ego4d import FhoAction, read_ego4d_narrations, read_fho
from egomine.io.epic import ClassTable, NarrationTable, read_classes, read_narrations, read_video_info
from egomine.io.frames import FrameSource, RgbFramesFolder, RgbFramesTar, VideoFile, open_frame_source
from egomine.io.hoa import HOADetections
from egomine.io.paths import safe_join, validate_id
from egomine.io.problems import InputProblem
from egomine.types import FrameDetections, VideoInfo

_SHA_CACHE: dict[tuple[str, int, int], str] = {}


class DatasetConfig(pydantic.BaseModel, extra="forbid"):
    format: Literal["epic100", "ego4d", "generic"] = "epic100"
    root: str
    narrations: list[str]
    verb_classes: str | None = None
    noun_classes: str | None = None
    video_info: str | None = None
    frames: Literal["auto", "rgb_frames", "videos"] = "auto"
    detections: str | None = "hand-objects"
    # Width x height of the frames jsonl detections are given in (HOA files are normalised: not needed).
    detection_size: tuple[int, int] = (456, 256)
    hand_threshold: float = 0.5
    object_threshold: float = 0.5
    fho: str | None = None


class DetectionSource(Protocol):
    def __len__(self) -> int: ...

    def get(self, frame: int) -> FrameDetections: ...


class JsonlDetections:
    """Detections from a JSON-lines file, rescaled to a frame source's size and thresholded."""

    def __init__(
        self,
        path: Path,
        given_size: tuple[int, int],
        target_size: tuple[int, int],
        hand_threshold: float,
        object_threshold: float,
    ):
        self.path = Path(path)
        raw = read_detections_jsonl(self.path, *given_size, target_size=target_size)
        self._frames = {k: threshold_detections(d, hand_threshold, object_threshold) for k, d in raw.items()}

    def __len__(self) -> int:
        return max(self._frames, default=0)

    def get(self, frame: int) -> FrameDetections:
        return self._frames.get(frame) or FrameDetections(frame=frame)


def file_sha256(path: Path) -> str:
    """sha256 of a file's bytes, cached within the process by (path, size, mtime)."""
    st = os.stat(path)
    key = (str(Path(path).resolve()), st.st_size, st.st_mtime_ns)
    if key not in _SHA_CACHE:
        h = hashlib.sha256()
        with open(path, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
        _SHA_CACHE[key] = h.hexdigest()
    return _SHA_CACHE[key]


class Dataset:
    def __init__(self, config: DatasetConfig, base_dir: Path):
        self.config = config
        self.root = (Path(base_dir) / config.root).resolve()
        self._narrations: NarrationTable | None = None
        self._classes: dict[str, ClassTable | None] = {}
        self._frames: dict[str, FrameSource] = {}
        self._detections: dict[str, DetectionSource] = {}
        self._video_info: dict[str, VideoInfo] | None = None
        self._folder_stats: dict[str, tuple[int, int]] = {}

    # ------------------------------------------------------------ annotations

    def _path(self, rel: str, field: str) -> Path:
        try:
            return safe_join(self.root, rel)
        except ValueError as e:
            raise ManifestError(field, str(e)) from e

    def _read_narration_file(self, i: int) -> NarrationTable:
        reader = read_ego4d_narrations if self.config.format == "ego4d" else read_narrations
        return reader(self._path(self.config.narrations[i], f"narrations[{i}]"))

    @staticmethod
    def _merge(parts: list[NarrationTable]) -> NarrationTable:
        """One table of all parts; a repeated narration id is a problem and its later row is dropped."""
        table = NarrationTable()
        seen: set[str] = set()
        for part in parts:
            table.problems.extend(part.problems)
            for n in part.rows:
                if n.narration_id in seen:
                    path, _, line = n.source.rpartition(":")
                    table.problems.append(
                        InputProblem(
                            path,
                            int(line) if line.isdigit() else None,
                            f"duplicate narration_id {n.narration_id}",
                        )
                    )
                    continue
                seen.add(n.narration_id)
                table.rows.append(n)
        return table

    def narrations(self) -> NarrationTable:
        """All narration files, read once and cached (never rescanned per video)."""
        if self._narrations is None:
            self._narrations = self._merge(
                [self._read_narration_file(i) for i in range(len(self.config.narrations))]
            )
        return self._narrations

    def _class_table(self, field: str) -> ClassTable | None:
        if field not in self._classes:
            rel = getattr(self.config, field)
            self._classes[field] = read_classes(self._path(rel, field)) if rel else None
        return self._classes[field]

    def verb_classes(self) -> ClassTable | None:
        return self._class_table("verb_classes")

    def noun_classes(self) -> ClassTable | None:
        return self._class_table("noun_classes")

    def video_info(self) -> dict[str, VideoInfo]:
        if self._video_info is None:
            rel = self.config.video_info
            self._video_info = read_video_info(self._path(rel, "video_info")) if rel else {}
        return self._video_info

    def fho(self) -> list[FhoAction]:
        return read_fho(self._path(self.config.fho, "fho")) if self.config.fho else []

    def video_ids(self) -> list[str]:
        return sorted({n.video_id for n in self.narrations().rows})

    def participant_of(self, video_id: str) -> str:
        """Participant folder of a video ('' for layouts without one)."""
        if self.config.format == "ego4d":
            return ""
        for n in self.narrations().rows:
            if n.video_id == video_id:
                return n.participant_id
        return video_id.split("_")[0] if self.config.format == "epic100" else ""

    # ------------------------------------------------------------ frames and detections

    def frames(self, video_id: str) -> FrameSource:
        """The video's frame source, opened on first use and cached."""
        if video_id not in self._frames:
            self._frames[video_id] = open_frame_source(
                self.root, self.participant_of(video_id), video_id, prefer=self.config.frames
            )
        return self._frames[video_id]

    def detection_path(self, video_id: str) -> Path:
        if self.config.detections is None:
            raise ManifestError("detections", "no detections folder configured")
        validate_id(video_id, "video_id")
        if self.config.format == "epic100":
            return self._path(
                f"{self.config.detections}/{self.participant_of(video_id)}/{video_id}.pkl", "detections"
            )
        return self._path(f"{self.config.detections}/{video_id}.jsonl", "detections")

    def detections(self, video_id: str) -> DetectionSource:
        """Detections of the video in pixels of its frame source (opened on first use and cached)."""
        if video_id not in self._detections:
            path = self.detection_path(video_id)
            if not path.is_file():
                raise InputError(path, f"no detections file for video {video_id}")
            size = self.frames(video_id).size
            c = self.config
            if c.format == "epic100":
                # Normalised coordinates: decode straight into this source's pixels.
                src: DetectionSource = HOADetections(path, *size, c.hand_threshold, c.object_threshold)
            else:
                src = JsonlDetections(path, c.detection_size, size, c.hand_threshold, c.object_threshold)
            self._detections[video_id] = src
        return self._detections[video_id]

    def fingerprint(self, video_id: str) -> dict:
        """A small stable dict naming a video's inputs, for cache keys.

        Detections by content hash; frames by relative path, kind, count and bytes (no mtimes, so the
        key is the same on another machine with the same data).
        """
        frames = self.frames(video_id)
        if isinstance(frames, RgbFramesFolder):
            if video_id not in self._folder_stats:  # one scan per video and process (EPIC: ~1e5 files)
                entries = [e for e in os.scandir(frames.folder) if e.name.endswith(".jpg")]
                self._folder_stats[video_id] = (len(entries), sum(e.stat().st_size for e in entries))
            count, size = self._folder_stats[video_id]
            fr = {
                "kind": "rgb_frames",
                "path": frames.folder.relative_to(self.root).as_posix(),
                "count": count,
                "bytes": size,
            }
        else:
            path = frames.path if isinstance(frames, RgbFramesTar | VideoFile) else None
            kind = "rgb_frames_tar" if isinstance(frames, RgbFramesTar) else "video"
            fr = {
                "kind": kind,
                "path": path.relative_to(self.root).as_posix() if path else None,
                "count": frames.num_frames,
                "bytes": path.stat().st_size if path else None,
            }
        det = None
        if self.config.detections is not None:
            p = self.detection_path(video_id)
            if p.is_file():
                det = {"path": p.relative_to(self.root).as_posix(), "sha256": file_sha256(p)}
        return {"video_id": video_id, "format": self.config.format, "frames": fr, "detections": det}

    # ------------------------------------------------------------ check

    def check(self) -> list[InputProblem]:
        """Walk what the manifest needs and return every problem found, with paths and line numbers."""
        problems: list[InputProblem] = []

        def attempt(fn, *args):
            try:
                return fn(*args)
            except (InputError, ManifestError, ValueError) as e:
                problems.append(
                    InputProblem(
                        getattr(e, "path", None) or str(self.root),
                        getattr(e, "line", None),
                        getattr(e, "reason", None) or str(e),
                    )
                )
                return None

        # File by file, so that one unreadable file is reported and the others are still walked.
        parts = [attempt(self._read_narration_file, i) for i in range(len(self.config.narrations))]
        table = self._merge([p for p in parts if p is not None])
        problems.extend(table.problems)
        for field in ("verb_classes", "noun_classes"):
            attempt(self._class_table, field)
        attempt(self.video_info)
        if self.config.fho:
            attempt(self.fho)
        by_video = table.by_video()
        for vid, rows in by_video.items():
            frames = attempt(self.frames, vid)
            if frames is None:
                continue
            last = max(rows, key=lambda n: n.stop_frame)
            if last.stop_frame > frames.num_frames:
                path, _, line = last.source.rpartition(":")
                problems.append(
                    InputProblem(
                        path,
                        int(line) if line.isdigit() else None,
                        f"{last.narration_id} stops at frame {last.stop_frame} but {vid} "
                        f"has {frames.num_frames} frames",
                    )
                )
            if self.config.detections is None:
                continue
            dets = attempt(self.detections, vid)
            if dets is not None and len(dets) < frames.num_frames and self.config.format == "epic100":
                problems.append(
                    InputProblem(
                        str(self.detection_path(vid)),
                        None,
                        f"{len(dets)} detection frames for {frames.num_frames} video frames",
                    )
                )
        return problems

    def close(self) -> None:
        for src in self._frames.values():
            src.close()
        self._frames.clear()
