"""EPIC-KITCHENS-100 annotation CSVs: narrations, verb/noun classes, video info, frame counts.

Everything is read with the csv module (never the pandas pickle twins); Python-literal list
columns are parsed with ``ast.literal_eval`` and then checked to be lists of str / int.
"""

from __future__ import annotations

import ast
import csv
import io
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from egomine.errors import InputError
from egomine.fileio import atomic_write
from egomine.io.paths import validate_id
from egomine.io.problems import InputProblem
from egomine.types import Narration, VideoInfo

NARRATION_COLUMNS = (
    "narration_id",
    "participant_id",
    "video_id",
    "narration_timestamp",
    "start_timestamp",
    "stop_timestamp",
    "start_frame",
    "stop_frame",
    "narration",
    "verb",
    "verb_class",
    "noun",
    "noun_class",
    "all_nouns",
    "all_noun_classes",
)
TEST_COLUMNS = NARRATION_COLUMNS[:8]
CLASS_COLUMNS = ("id", "key", "instances", "category")
VIDEO_INFO_COLUMNS = ("video_id", "duration", "fps", "resolution")
FRAME_COUNT_COLUMNS = ("participant_id", "video_id", "rgb_n_frames", "flow_n_frames")

_EPIC55 = re.compile(r"P\d{2}_\d{2}")
_EPIC100_EXT = re.compile(r"P\d{2}_1\d{2}")
_TIMESTAMP = re.compile(r"(\d{1,3}):(\d{2}):(\d{2})\.(\d{1,6})")
# Timestamps are decimals with at most 3 digits; this absorbs float error in t*F (e.g. 1.15*60 =
# 68.999...) so that a timestamp lying exactly on a frame boundary gives that frame.
_FRAME_EPS = 1e-6


def frame_rate_for(video_id: str) -> int:
    """Rate F at which EPIC frame numbers count: 60 for EPIC-55-era ``PXX_YY``, 50 for ``PXX_1YY``."""
    if _EPIC55.fullmatch(video_id):
        return 60
    if _EPIC100_EXT.fullmatch(video_id):
        return 50
    raise ValueError(f"not an EPIC-KITCHENS video id: {video_id!r} (expected PXX_YY or PXX_1YY)")


def is_epic_video_id(video_id: str) -> bool:
    return bool(_EPIC55.fullmatch(video_id) or _EPIC100_EXT.fullmatch(video_id))


def parse_timestamp(text: str) -> float:
    """Seconds of an ``HH:MM:SS.ff`` / ``HH:MM:SS.fff`` timestamp; ValueError if malformed."""
    m = _TIMESTAMP.fullmatch(text.strip())
    if not m or int(m[2]) >= 60 or int(m[3]) >= 60:
        raise ValueError(f"bad timestamp {text!r} (expected HH:MM:SS.ff)")
    h, mi, s, frac = m.groups()
    # Integer arithmetic first, one division last: the float is the correctly rounded decimal.
    units = ((int(h) * 60 + int(mi)) * 60 + int(s)) * 10 ** len(frac) + int(frac)
    return units / 10 ** len(frac)


def format_timestamp(sec: float, digits: int) -> str:
    """``HH:MM:SS.`` plus ``digits`` fraction digits, rounded to the nearest unit."""
    if sec < 0 or not math.isfinite(sec):
        raise ValueError(f"cannot format timestamp of {sec!r} s")
    units = round(sec * 10**digits)
    whole, frac = divmod(units, 10**digits)
    mi, s = divmod(whole, 60)
    h, mi = divmod(mi, 60)
    return f"{h:02d}:{mi:02d}:{s:02d}." + f"{frac:0{digits}d}"


def timestamp_to_frame(t_sec: float, video_id: str) -> int:
    """EPIC frame rule: ``floor(t * F)``, F from :func:`frame_rate_for`; 1-based, so t = 0 gives 1."""
    return max(1, math.floor(t_sec * frame_rate_for(video_id) + _FRAME_EPS))


# ---------------------------------------------------------------- narrations


@dataclass
class NarrationTable:
    rows: list[Narration] = field(default_factory=list)
    problems: list[InputProblem] = field(default_factory=list)

    def by_video(self) -> dict[str, list[Narration]]:
        """Rows grouped by video id, each group sorted by start frame (files sort by id string)."""
        out: dict[str, list[Narration]] = {}
        for n in self.rows:
            out.setdefault(n.video_id, []).append(n)
        for rows in out.values():
            rows.sort(key=lambda n: (n.start_frame, n.stop_frame, n.narration_id))
        return out


def _records(path: Path, per_row_text: bool = False) -> Iterator[tuple[int, list[str]]]:
    """(first line number, fields) for each CSV record; InputError if the file is unreadable.

    Bytes that are not UTF-8 are an InputError at their line, or, with ``per_row_text``, left in
    the fields as surrogates for the caller to report per row (:func:`bad_text`)."""
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise InputError(path, f"cannot read: {e.strerror or e}") from e
    text = data.decode("utf-8-sig", errors="surrogateescape")
    reader = csv.reader(io.StringIO(text, newline=""))
    start = 1
    try:
        for fields in reader:
            if not per_row_text and (bad := bad_text(fields)):
                raise InputError(path, bad, line=start)
            yield start, fields
            start = reader.line_num + 1
    except csv.Error as e:
        raise InputError(path, f"malformed CSV: {e}", line=reader.line_num) from e


def bad_text(fields: list[str]) -> str | None:
    """A message when a record holds bytes that are not UTF-8 (read as surrogates), else None."""
    for f in fields:
        try:
            f.encode("utf-8")
        except UnicodeEncodeError as e:
            raw = f.encode("utf-8", errors="surrogateescape")[e.start:e.start + 4]
            return f"bytes that are not UTF-8 text ({raw!r}); save the file as UTF-8"
    return None


def _literal_list(text: str, kind: type) -> tuple:
    try:
        value = ast.literal_eval(text)
    except (ValueError, SyntaxError, MemoryError, RecursionError) as e:
        raise ValueError(f"not a Python list literal: {text!r}") from e
    if not isinstance(value, list) or not all(type(v) is kind for v in value):
        raise ValueError(f"expected a list of {kind.__name__}: {text!r}")
    return tuple(value)


def _narration(row: dict[str, str], source: str, full: bool) -> Narration:
    vid = validate_id(row["video_id"], "video_id")
    start, stop = parse_timestamp(row["start_timestamp"]), parse_timestamp(row["stop_timestamp"])
    start_frame, stop_frame = int(row["start_frame"]), int(row["stop_frame"])
    if start_frame < 1:  # EPIC-100 frames are 1-based
        raise ValueError(f"start_frame {start_frame} is not a frame number (EPIC-100 counts from 1)")
    if stop_frame < start_frame:
        raise ValueError(f"stop_frame {stop_frame} before start_frame {start_frame}")
    return Narration(
        narration_id=validate_id(row["narration_id"], "narration_id"),
        video_id=vid,
        participant_id=validate_id(row["participant_id"], "participant_id"),
        start_frame=start_frame,
        stop_frame=stop_frame,
        start_sec=start,
        stop_sec=stop,
        narration=row.get("narration", ""),
        verb=row["verb"] if full else "",
        verb_class=int(row["verb_class"]) if full else -1,
        noun=row["noun"] if full else "",
        noun_class=int(row["noun_class"]) if full else -1,
        all_nouns=_literal_list(row["all_nouns"], str) if full else (),
        all_noun_classes=_literal_list(row["all_noun_classes"], int) if full else (),
        source=source,
    )


def read_narrations(path: Path) -> NarrationTable:
    """Read an EPIC_100 train/validation (15 columns) or test-timestamps (8 columns) CSV.

    Malformed rows become problems with their line number and are skipped; rows with an empty
    narration_timestamp are reported and kept (their start/stop frames are all egomine uses).
    """
    records = _records(path, per_row_text=True)
    first = next(records, None)
    if first is None:
        raise InputError(path, "empty file, expected an EPIC-KITCHENS narration CSV header", line=1)
    if bad := bad_text(first[1]):
        raise InputError(path, bad, line=1)
    header = tuple(first[1])
    if header not in (NARRATION_COLUMNS, TEST_COLUMNS):
        raise InputError(path, f"not an EPIC-KITCHENS narration CSV: header {','.join(header)!r}", line=1)
    full = header == NARRATION_COLUMNS
    table = NarrationTable()
    for line, fields in records:
        if not fields:
            continue
        if bad := bad_text(fields):
            table.problems.append(InputProblem(str(path), line, bad))
            continue
        if len(fields) != len(header):
            table.problems.append(
                InputProblem(str(path), line, f"expected {len(header)} columns, got {len(fields)}")
            )
            continue
        row = dict(zip(header, fields, strict=True))
        try:
            narration = _narration(row, f"{path}:{line}", full)
            if row["narration_timestamp"].strip():
                parse_timestamp(row["narration_timestamp"])
        except (ValueError, KeyError) as e:
            table.problems.append(InputProblem(str(path), line, str(e)))
            continue
        if not row["narration_timestamp"].strip():
            table.problems.append(InputProblem(str(path), line, "missing narration_timestamp"))
        table.rows.append(narration)
    return table


def _csv_bytes(header: tuple[str, ...], rows: list[list]) -> bytes:
    buf = io.StringIO(newline="")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue().encode("utf-8")


def write_narrations_csv(path: Path, rows: list[Narration]) -> None:
    """Write rows in the exact 15-column EPIC_100_train.csv format (narration_timestamp = start)."""
    out = [
        [
            n.narration_id,
            n.participant_id,
            n.video_id,
            format_timestamp(n.start_sec, 3),
            format_timestamp(n.start_sec, 2),
            format_timestamp(n.stop_sec, 2),
            n.start_frame,
            n.stop_frame,
            n.narration,
            n.verb,
            n.verb_class,
            n.noun,
            n.noun_class,
            repr(list(n.all_nouns)),
            repr(list(n.all_noun_classes)),
        ]
        for n in rows
    ]
    atomic_write(path, _csv_bytes(NARRATION_COLUMNS, out))


# ---------------------------------------------------------------- classes


@dataclass
class ClassTable:
    """EPIC verb or noun classes: id -> key, instances (raw words), category."""

    keys: dict[int, str]
    instance_lists: dict[int, list[str]]
    categories: dict[int, str]
    _index: dict[str, int] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        for cid, words in self.instance_lists.items():
            for w in [self.keys[cid], *words]:
                self._index.setdefault(w.lower(), cid)

    def id_of(self, word: str) -> int | None:
        """Class id of a raw word (``grab`` -> take, ``knife:bread`` -> knife); None if unknown.

        Unlisted compounds fall back to their head word: EPIC nouns put it first (``knife:xyz``),
        verbs too (``grab-xyz``).
        """
        w = word.strip().lower()
        if w in self._index:
            return self._index[w]
        head = re.split(r"[:\-]", w, maxsplit=1)[0]
        return self._index.get(head)

    def key(self, class_id: int) -> str:
        return self.keys[class_id]

    def instances(self, class_id: int) -> list[str]:
        return list(self.instance_lists[class_id])

    def __len__(self) -> int:
        return len(self.keys)


def read_classes(path: Path) -> ClassTable:
    """Read EPIC_100_verb_classes.csv / noun_classes.csv (``id,key,instances,category``)."""
    records = _records(path)
    first = next(records, None)
    if first is None or tuple(first[1]) != CLASS_COLUMNS:
        raise InputError(path, "not an EPIC-KITCHENS class CSV: expected header id,key,instances,category", 1)
    keys: dict[int, str] = {}
    insts: dict[int, list[str]] = {}
    cats: dict[int, str] = {}
    for line, fields in records:
        if not fields:
            continue
        try:
            if len(fields) != 4:
                raise ValueError(f"expected 4 columns, got {len(fields)}")
            cid = int(fields[0])
            if cid in keys:
                raise ValueError(f"duplicate class id {cid}")
            keys[cid], insts[cid], cats[cid] = fields[1], list(_literal_list(fields[2], str)), fields[3]
        except ValueError as e:
            raise InputError(path, str(e), line) from e
    return ClassTable(keys, insts, cats)


def write_classes_csv(path: Path, entries: list[tuple[int, str, list[str], str]]) -> None:
    """Write ``(id, key, instances, category)`` entries in the EPIC class CSV format."""
    atomic_write(path, _csv_bytes(CLASS_COLUMNS, [[i, k, repr(list(inst)), c] for i, k, inst, c in entries]))


# ---------------------------------------------------------------- videos


def _simple_rows(path: Path, columns: tuple[str, ...]) -> Iterator[tuple[int, dict[str, str]]]:
    records = _records(path)
    first = next(records, None)
    if first is None or tuple(first[1]) != columns:
        raise InputError(path, f"expected header {','.join(columns)}", line=1)
    for line, fields in records:
        if not fields:
            continue
        if len(fields) != len(columns):
            raise InputError(path, f"expected {len(columns)} columns, got {len(fields)}", line)
        yield line, dict(zip(columns, fields, strict=True))


def read_video_info(path: Path) -> dict[str, VideoInfo]:
    """Read EPIC_100_video_info.csv; frame_rate is the EPIC numbering rate (native fps for other ids)."""
    out: dict[str, VideoInfo] = {}
    for line, row in _simple_rows(path, VIDEO_INFO_COLUMNS):
        try:
            vid = validate_id(row["video_id"], "video_id")
            fps, duration = float(row["fps"]), float(row["duration"])
            w, h = (int(v) for v in row["resolution"].lower().split("x"))
        except ValueError as e:
            raise InputError(path, str(e), line) from e
        rate = frame_rate_for(vid) if is_epic_video_id(vid) else fps
        out[vid] = VideoInfo(vid, w, h, fps=fps, frame_rate=rate, extra={"duration": duration})
    return out


def write_video_info_csv(path: Path, infos: list[VideoInfo]) -> None:
    """Write ``video_id,duration,fps,resolution``; duration: extra['duration'] or num_frames / frame_rate."""
    rows = []
    for v in infos:
        duration = v.extra.get("duration")
        if duration is None:
            duration = (v.num_frames or 0) / v.frame_rate
        rows.append([v.video_id, repr(float(duration)), repr(float(v.fps)), f"{v.width}x{v.height}"])
    atomic_write(path, _csv_bytes(VIDEO_INFO_COLUMNS, rows))


def read_frame_counts(path: Path) -> dict[str, int]:
    """Read EPIC_100_frame_counts.csv: video id -> number of extracted RGB frames."""
    out: dict[str, int] = {}
    for line, row in _simple_rows(path, FRAME_COUNT_COLUMNS):
        try:
            out[validate_id(row["video_id"], "video_id")] = int(row["rgb_n_frames"])
        except ValueError as e:
            raise InputError(path, str(e), line) from e
    return out


def write_frame_counts_csv(path: Path, counts: dict[str, int]) -> None:
    """Write ``participant_id,video_id,rgb_n_frames,flow_n_frames`` (flow = rgb // 2, as EPIC-55 flow)."""
    rows = [[vid.split("_")[0], vid, n, n // 2] for vid, n in counts.items()]
    atomic_write(path, _csv_bytes(FRAME_COUNT_COLUMNS, rows))
