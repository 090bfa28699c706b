"""The one object stages use to reach a dataset: narrations, classes, frames, detections, fingerprints.

Layouts under ``root``:

* epic100 — ``PXX/rgb_frames/PXX_YY/`` (or ``.tar``) or ``PXX/videos/PXX_YY.MP4``; detections
  ``<detections>/PXX/PXX_YY.pkl`` (the official HOA release, normalised coordinates).
* ego4d / generic — the same without the participant folder (``rgb_frames/<id>/``,
  ``videos/<id>.mp4``) when rows have no participant id; detections ``<detections>/<id>.jsonl``
  in pixels of ``detection_size``. Ego4D videos are looked for first in ``v2/full_scale/<uid>.mp4``
  (or ``video_dir``); Ego4D detections are the FHO critical-frame boxes merged with the JSON
  lines where both exist. Generic narrations may be the simple CSV of ``egomine.io.generic``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from pathlib import Path
from typing import Literal, Protocol

import pydantic

from egomine.errors import InputError, ManifestError
from egomine.io.detections import merge_detections, read_detections_jsonl, threshold_detections
from egomine.io.ego4d import (
    CRITICAL_FRAMES,
    EGO4D_FPS,
    FhoAction,
    FhoDetections,
    match_action,
    read_ego4d_narrations,
    read_fho,
)
from egomine.io.epic import (
    NARRATION_COLUMNS,
    TEST_COLUMNS,
    ClassTable,
    NarrationTable,
    _records,
    frame_rate_for,
    is_epic_video_id,
    read_classes,
    read_narrations,
    read_video_info,
)
from egomine.io.frames import FrameSource, RgbFramesFolder, RgbFramesTar, VideoFile, open_frame_source
from egomine.io.generic import GENERIC_COLUMNS, is_generic_header, read_generic_narrations
from egomine.io.hoa import HOADetections
from egomine.io.paths import safe_join, validate_id
from egomine.io.problems import InputProblem
from egomine.types import FrameDetections, Narration, VideoInfo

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
    # Folder under root of <video_id>.mp4 files, the only place looked at when set. Unset: the
    # format's layout (ego4d: v2/full_scale/, then videos/ and rgb_frames/ as for generic).
    video_dir: str | None = None
    # generic only: rate F (frames/s) frame numbers count at; needed for frames folders (default: a
    # video file's own rate, the EPIC rule for EPIC-style ids). EPIC follows its rule, Ego4D is 30.
    frame_rate: float | None = pydantic.Field(None, gt=0)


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


class MergedDetections:
    """Annotated detections (FHO) where a frame has them, completed by a detector's (merge_detections)."""

    def __init__(self, primary: DetectionSource, secondary: DetectionSource):
        self.primary, self.secondary = primary, secondary

    def __len__(self) -> int:
        return max(len(self.primary), len(self.secondary))

    def get(self, frame: int) -> FrameDetections:
        p, s = self.primary.get(frame), self.secondary.get(frame)
        return merge_detections(p, s) if p.hands or p.objects else s


def file_sha256(path: Path) -> str:
    """sha256 of a file's bytes, cached within the process by (path, size, mtime)."""
    try:
        st = os.stat(path)
        key = (str(Path(path).resolve()), st.st_size, st.st_mtime_ns)
        if key not in _SHA_CACHE:
            h = hashlib.sha256()
            with open(path, "rb") as f:
                for chunk in iter(lambda: f.read(1 << 20), b""):
                    h.update(chunk)
            _SHA_CACHE[key] = h.hexdigest()
    except OSError as e:
        raise InputError(path, f"cannot read: {e.strerror or e}") from e
    return _SHA_CACHE[key]


def _folder_digest(folder: Path) -> tuple[int, int, str]:
    """(count, total bytes, sha256 of sorted name/size/mtime_ns) of a folder's JPEGs."""
    entries = []
    try:
        for e in os.scandir(folder):
            if e.name.endswith(".jpg"):
                st = e.stat()  # follows links: a linked frame counts as the file it names
                entries.append((e.name, st.st_size, st.st_mtime_ns))
    except OSError as e:
        raise InputError(getattr(e, "filename", None) or folder, f"cannot read frames folder: {e.strerror or e}") from e
    entries.sort()
    h = hashlib.sha256()
    for name, size, mtime in entries:
        h.update(f"{name} {size} {mtime}\n".encode())
    return len(entries), sum(e[1] for e in entries), h.hexdigest()


def _file_digest(path: Path, edge: int = 1 << 16) -> str:
    """sha256 of a file's size, mtime_ns and its first and last ``edge`` bytes."""
    try:
        st = os.stat(path)
        h = hashlib.sha256(f"{st.st_size} {st.st_mtime_ns}\n".encode())
        with open(path, "rb") as f:
            h.update(f.read(edge))
            if st.st_size > edge:
                f.seek(max(edge, st.st_size - edge))
                h.update(f.read(edge))
    except OSError as e:
        raise InputError(path, f"cannot read: {e.strerror or e}") from e
    return h.hexdigest()


def _ranges(frames: set[int], most: int = 6) -> str:
    """``1-9, 12, 15-20`` (the first ``most`` runs, then how many more)."""
    runs: list[list[int]] = []
    for k in sorted(frames):
        if runs and k == runs[-1][1] + 1:
            runs[-1][1] = k
        else:
            runs.append([k, k])
    text = ", ".join(f"{a}-{b}" if b > a else str(a) for a, b in runs[:most])
    return text + (f" and {len(runs) - most} more runs" if len(runs) > most else "")


class Dataset:
    def __init__(self, config: DatasetConfig, base_dir: Path):
        self.config = config
        self.root = (Path(base_dir) / config.root).resolve()
        self._narrations: NarrationTable | None = None
        self._classes: dict[str, ClassTable | None] = {}
        self._frames: dict[str, FrameSource] = {}
        self._detections: dict[str, DetectionSource] = {}
        self._video_info: dict[str, VideoInfo] | None = None
        self._folder_stats: dict[str, tuple[int, int, str]] = {}
        self._fho: list[FhoAction] | None = None
        self._fho_by_video: dict[str, list[FhoAction]] | None = None
        self._participants: dict[str, str] = {}  # told by callers that know (egomine.engine.runner)

    # ------------------------------------------------------------ annotations

    def _path(self, rel: str, field: str) -> Path:
        try:
            return safe_join(self.root, rel)
        except ValueError as e:
            raise ManifestError(field, str(e)) from e

    def _read_narration_file(self, i: int) -> NarrationTable:
        path = self._path(self.config.narrations[i], f"narrations[{i}]")
        table = self._read_narrations_at(path)
        # Rows name their file relative to the root: a row is part of an item's key, and the same
        # dataset under another root must give the same keys. Problems keep the full path (for users).
        prefix, rel = f"{path}:", f"{self._relative(path)}:"
        table.rows = [dataclasses.replace(n, source=rel + n.source[len(prefix):])
                      if n.source.startswith(prefix) else n for n in table.rows]
        return table

    def _read_narrations_at(self, path: Path) -> NarrationTable:
        if self.config.format == "ego4d":
            return read_ego4d_narrations(path)
        if self.config.format == "generic":
            header = next(_records(path, per_row_text=True), (1, []))[1]
            if is_generic_header(header):
                return read_generic_narrations(path, self.frame_rate)
            if tuple(header) not in (NARRATION_COLUMNS, TEST_COLUMNS):
                raise InputError(path, f"expected a header with columns {','.join(GENERIC_COLUMNS)} (or an "
                                 f"EPIC-KITCHENS narration CSV), got {','.join(header)!r}", line=1)
        return read_narrations(path)

    def source_place(self, n: Narration) -> tuple[str, int | None]:
        """(full path, line) of the row a narration came from."""
        path, _, line = n.source.rpartition(":")
        full = path if not path or Path(path).is_absolute() else str(self.root / path)
        return full, int(line) if line.isdigit() else None

    def _merge(self, parts: list[NarrationTable]) -> NarrationTable:
        """One table of all parts; a repeated narration id is a problem and its later row is dropped."""
        table = NarrationTable()
        seen: set[str] = set()
        for part in parts:
            table.problems.extend(part.problems)
            for n in part.rows:
                if n.narration_id in seen:
                    table.problems.append(InputProblem(*self.source_place(n), f"duplicate narration_id {n.narration_id}"))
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
        """The FHO narrated actions (read once; [] without an ``fho`` file)."""
        if self._fho is None:
            self._fho = read_fho(self._path(self.config.fho, "fho")) if self.config.fho else []
        return self._fho

    def fho_actions(self, video_id: str) -> list[FhoAction]:
        if self._fho_by_video is None:
            by: dict[str, list[FhoAction]] = {}
            for a in self.fho():
                by.setdefault(a.video_uid, []).append(a)
            self._fho_by_video = by
        return self._fho_by_video.get(video_id, [])

    def critical_frames(self, video_id: str, narration: Narration) -> dict[str, int] | None:
        """Annotated critical frames (FHO, egomine numbers, in time order) of the action a narration
        names; None where there is no FHO file or no matching action."""
        if not self.config.fho:
            return None
        a = match_action(narration, self.fho_actions(video_id))
        if a is None or not a.critical_frames:
            return None
        return {k: a.critical_frames[k] for k in CRITICAL_FRAMES if k in a.critical_frames}

    def video_ids(self) -> list[str]:
        return sorted({n.video_id for n in self.narrations().rows})

    def know_participant(self, video_id: str, participant_id: str) -> None:
        """Tell the participant folder of a video (an item's), so that finding it reads no narrations."""
        self._participants.setdefault(video_id, participant_id)

    def participant_of(self, video_id: str) -> str:
        """Participant folder of a video ('' for layouts without one)."""
        if self.config.format == "ego4d":
            return ""
        if video_id in self._participants:
            return self._participants[video_id]
        for n in self.narrations().rows:
            if n.video_id == video_id:
                return n.participant_id
        return video_id.split("_")[0] if self.config.format == "epic100" else ""

    # ------------------------------------------------------------ frames and detections

    def frames(self, video_id: str, participant_id: str | None = None) -> FrameSource:
        """The video's frame source, opened on first use and cached. ``participant_id`` None: the
        narrations' (given, it is not looked up: the generic reader asks for rates while reading)."""
        if video_id not in self._frames:
            self._frames[video_id] = self._open_frames(video_id, participant_id)
        return self._frames[video_id]

    def _open_frames(self, video_id: str, participant_id: str | None) -> FrameSource:
        c = self.config
        vid = validate_id(video_id, "video_id")
        pid = self.participant_of(vid) if participant_id is None else participant_id
        rate = {"ego4d": EGO4D_FPS, "generic": c.frame_rate}.get(c.format)
        folder = c.video_dir or ("v2/full_scale" if c.format == "ego4d" else None)
        path = self._path(f"{folder}/{vid}.mp4", "video_dir") if folder else None
        if path is not None and path.is_file():
            return VideoFile(path, rate)
        if c.video_dir:
            raise InputError(path, f"no video file for video {vid}")
        try:
            return open_frame_source(self.root, pid, vid, prefer=c.frames, frame_rate=rate)
        except InputError as e:
            if path is None:
                raise
            raise InputError(path, f"no video file for video {vid} (also tried: {e.reason})") from e

    def frame_rate(self, video_id: str, participant_id: str | None = None) -> float:
        """Rate F (frames/s) at which the video's frame numbers count (``participant_id`` as for frames)."""
        c = self.config
        if c.format == "ego4d":
            return float(EGO4D_FPS)
        if c.format == "generic" and c.frame_rate:
            return float(c.frame_rate)
        if is_epic_video_id(video_id):
            return float(frame_rate_for(video_id))
        src = self.frames(video_id, participant_id)
        if isinstance(src, VideoFile):
            return src.frame_rate
        if c.format == "epic100":
            return 30.0
        raise ManifestError("dataset.frame_rate", f"needed for the frames folder of video {video_id} "
                            "(a folder of JPEGs has no rate of its own)")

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
        """Detections of the video in pixels of its frame source (opened on first use and cached).

        Ego4D with an FHO file: the annotated critical-frame boxes, completed by the JSON-lines file
        where there is one; either alone is enough."""
        if video_id not in self._detections:
            c = self.config
            if c.format == "ego4d" and c.fho:
                fho = FhoDetections(self.fho_actions(validate_id(video_id, "video_id")), self.frames(video_id).size)
                path = self.detection_path(video_id) if c.detections is not None else None
                if path is not None and path.is_file():
                    src: DetectionSource = MergedDetections(fho, self._read_detections(video_id, path))
                elif fho.frames():
                    src = fho
                else:
                    raise InputError(path or self._path(c.fho, "fho"),
                                     f"no FHO boxes and no detections file for video {video_id}")
            else:
                path = self.detection_path(video_id)
                if not path.is_file():
                    raise InputError(path, f"no detections file for video {video_id}")
                src = self._read_detections(video_id, path)
            self._detections[video_id] = src
        return self._detections[video_id]

    def _read_detections(self, video_id: str, path: Path) -> DetectionSource:
        size = self.frames(video_id).size
        c = self.config
        if c.format == "epic100":
            # Normalised coordinates: decode straight into this source's pixels.
            return HOADetections(path, *size, c.hand_threshold, c.object_threshold)
        return JsonlDetections(path, c.detection_size, size, c.hand_threshold, c.object_threshold)

    def fingerprint(self, video_id: str) -> dict:
        """A small stable dict naming a video's inputs, for cache keys.

        Detections by content hash. Frames by path relative to the root, kind, count, bytes and a
        digest that sees a frame replaced by another of the same size: of every JPEG's name, size and
        mtime_ns (a folder), or of the size, mtime_ns and first and last 64 KiB (a tar or video
        file). Reading every frame would cost as much as mining; mtimes are kept by ``mv``,
        ``cp -a``, ``rsync -a`` and by extracting the same tar, so a dataset moved or copied that
        way keeps its keys, while a copy that resets mtimes recomputes (never a stale result).
        """
        frames = self.frames(video_id)
        if isinstance(frames, RgbFramesFolder):
            if video_id not in self._folder_stats:  # one scan per video and process (EPIC: ~1e5 files)
                self._folder_stats[video_id] = _folder_digest(frames.folder)
            count, size, digest = self._folder_stats[video_id]
            fr = {
                "kind": "rgb_frames",
                "path": self._relative(frames.folder),
                "count": count,
                "bytes": size,
                "digest": digest,
            }
        else:
            path = frames.path if isinstance(frames, RgbFramesTar | VideoFile) else None
            kind = "rgb_frames_tar" if isinstance(frames, RgbFramesTar) else "video"
            fr = {
                "kind": kind,
                "path": self._relative(path) if path else None,
                "count": frames.num_frames,
                "bytes": path.stat().st_size if path else None,
                "digest": _file_digest(path) if path else None,
            }
        det = None
        if self.config.detections is not None:
            p = self.detection_path(video_id)
            if p.is_file():
                det = {"path": self._relative(p), "sha256": file_sha256(p)}
        out = {"video_id": video_id, "format": self.config.format, "frames": fr, "detections": det}
        if self.config.fho:
            # This video's annotated actions only: another video's edits leave its items' keys alone.
            actions = [dataclasses.asdict(a) for a in self.fho_actions(video_id)]
            out["fho"] = hashlib.sha256(json.dumps(actions, sort_keys=True).encode()).hexdigest()
        return out

    def _relative(self, path: Path) -> str:
        """``path`` relative to the root, as joined (links the user made are not resolved)."""
        try:
            return Path(path).relative_to(self.root).as_posix()
        except ValueError:
            return Path(path).as_posix()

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
        for vid, rows in table.by_video().items():
            frames = attempt(self.frames, vid)
            if frames is not None:
                self._check_video(vid, rows, frames, problems, attempt)
        # One cause (an unreadable FHO file, say) can surface through several readers: report it once.
        return list(dict.fromkeys(problems))

    def _check_video(self, vid: str, rows: list[Narration], frames: FrameSource,
                     problems: list[InputProblem], attempt) -> None:
        """Frames inside every narrated window present, a few of them and of the detections decodable."""
        where = str(getattr(frames, "folder", None) or getattr(frames, "path", self.root))
        present = getattr(frames, "frames_present", None)
        n = frames.num_frames
        missing: set[int] = set()
        first_row: Narration | None = None
        for row in rows:
            window = range(max(1, row.start_frame), row.stop_frame + 1)
            gone = [k for k in window if k > n] if present is None else [k for k in window if k not in present]
            if gone:
                missing.update(gone)
                first_row = first_row or row
        if first_row is not None:
            path, line = self.source_place(first_row)
            wanted = len({k for r in rows for k in range(max(1, r.start_frame), r.stop_frame + 1)})
            have = f"{n} frames" if present is None else f"{len(present)} frames, up to {n}"
            problems.append(InputProblem(
                where, None,
                f"video {vid}: {len(missing)} of the {wanted} frames inside its narrated windows are missing "
                f"(frames {_ranges(missing)}; {where} has {have}; first narration {first_row.narration_id} "
                f"at {path}:{line})"))
        # A few frames inside the windows, decoded (corrupt JPEGs, a video cut short).
        inside = sorted({k for r in rows for k in (r.start_frame, (r.start_frame + r.stop_frame) // 2, r.stop_frame)
                         if 1 <= k <= n and (present is None or k in present)})
        sample = [inside[i] for i in sorted({round(j * (len(inside) - 1) / 4) for j in range(5)})] if inside else []
        if attempt(lambda: frames.size) is None:
            return
        for k in sample:
            attempt(frames.read, k)
        if self.config.detections is None and not self.config.fho:
            return
        dets = attempt(self.detections, vid)
        if dets is None:
            return
        if len(dets) < n and self.config.format == "epic100":
            problems.append(InputProblem(str(self.detection_path(vid)), None,
                                         f"{len(dets)} detection frames for {n} video frames"))
        count = len(dets)
        spread = [1 + round(j * (count - 1) / 15) for j in range(16)] if count else []
        for k in sorted(set(sample) | set(spread)):
            attempt(dets.get, k)

    def close(self) -> None:
        for src in self._frames.values():
            src.close()
        self._frames.clear()
