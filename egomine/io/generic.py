"""Narrations of any other video: a simple CSV, one narrated action per row.

Required columns (any order): ``video_id,start_sec,stop_sec,verb,noun``; optional:
``narration_id`` (default ``<video_id>_<row number>``), ``participant_id``, ``narration`` (default
``"<verb> <noun>"``). ``noun`` may list several nouns separated by ``;`` (``bread;knife``), the main
noun first: a tool use is paired with its take through the tool named there. Times are seconds
from the video's start; frame k shows time (k - 1) / F (frames.py), so a time t is frame
round(t * F) + 1, with F the dataset's frame rate for the video.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

from egomine.errors import EgomineError, InputError
from egomine.fileio import atomic_write
from egomine.io.epic import NarrationTable, _csv_bytes, _records, bad_text
from egomine.io.paths import validate_id
from egomine.io.problems import InputProblem
from egomine.types import Narration

GENERIC_COLUMNS = ("video_id", "start_sec", "stop_sec", "verb", "noun")
OPTIONAL_COLUMNS = ("narration_id", "participant_id", "narration")


def is_generic_header(fields: list[str]) -> bool:
    """Whether a CSV header row is the simple narrations format (all required columns present)."""
    return set(GENERIC_COLUMNS) <= {f.strip() for f in fields}


def time_to_frame(t_sec: float, rate: float) -> int:
    """The 1-based frame showing time ``t_sec`` at ``rate`` (nearest, halves up)."""
    return math.floor(t_sec * rate + 0.5) + 1


def _seconds(text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not math.isfinite(v) or v < 0:
        raise ValueError(f"{what} must be a finite number of seconds >= 0, got {text!r}")
    return v


def read_generic_narrations(path: Path, frame_rate: Callable[[str, str], float]) -> NarrationTable:
    """Read a simple narrations CSV; ``frame_rate(video_id, participant_id)`` gives each video's F.

    Malformed rows (and rows of a video whose rate cannot be found) become problems with their line."""
    records = _records(path, per_row_text=True)
    first = next(records, None)
    if first is not None and (bad := bad_text(first[1])):
        raise InputError(path, bad, line=1)
    if first is None or not is_generic_header(first[1]):
        raise InputError(path, f"expected a header with columns {','.join(GENERIC_COLUMNS)}", line=1)
    header = tuple(f.strip() for f in first[1])
    unknown = sorted(set(header) - set(GENERIC_COLUMNS) - set(OPTIONAL_COLUMNS))
    if unknown:
        raise InputError(path, f"unknown column(s) {', '.join(unknown)}; known: "
                         f"{', '.join(GENERIC_COLUMNS + OPTIONAL_COLUMNS)}", line=1)
    rates: dict[str, float | str] = {}
    table = NarrationTable()
    for row_no, (line, fields) in enumerate(records, start=1):
        if not fields:
            continue
        if bad := bad_text(fields):
            table.problems.append(InputProblem(str(path), line, bad))
            continue
        if len(fields) != len(header):
            table.problems.append(InputProblem(str(path), line, f"expected {len(header)} columns, got {len(fields)}"))
            continue
        row = dict(zip(header, fields, strict=True))
        try:
            vid = validate_id(row["video_id"], "video_id")
            start, stop = _seconds(row["start_sec"], "start_sec"), _seconds(row["stop_sec"], "stop_sec")
            if stop < start:
                raise ValueError(f"stop_sec {stop} before start_sec {start}")
            nouns = tuple(w.strip().lower() for w in row["noun"].split(";") if w.strip())
            pid = validate_id(row["participant_id"], "participant_id") if row.get("participant_id") else ""
            if vid not in rates:
                try:
                    rates[vid] = float(frame_rate(vid, pid))
                except (EgomineError, ValueError) as e:
                    rates[vid] = f"no frame rate for video {vid}: {e}"
            rate = rates[vid]
            if isinstance(rate, str):
                raise ValueError(rate)
            verb = row["verb"].strip().lower()
            table.rows.append(Narration(
                narration_id=validate_id(row.get("narration_id") or f"{vid}_{row_no}", "narration_id"),
                video_id=vid,
                participant_id=pid,
                start_frame=time_to_frame(start, rate),
                stop_frame=time_to_frame(stop, rate),
                start_sec=start,
                stop_sec=stop,
                narration=row.get("narration") or f"{verb} {' '.join(nouns[:1])}".strip(),
                verb=verb,
                verb_class=-1,
                noun=nouns[0] if nouns else "",
                noun_class=-1,
                all_nouns=nouns,
                source=f"{path}:{line}",
            ))
        except ValueError as e:
            table.problems.append(InputProblem(str(path), line, str(e)))
    return table


def write_generic_narrations_csv(path: Path, rows: list[Narration]) -> None:
    """Write rows in the simple format (with narration_id and narration); nouns joined by ';'."""
    header = ("narration_id", *GENERIC_COLUMNS, "narration")
    out = [[n.narration_id, n.video_id, f"{n.start_sec:.3f}", f"{n.stop_sec:.3f}", n.verb,
            ";".join(n.all_nouns or (n.noun,)), n.narration] for n in rows]
    atomic_write(path, _csv_bytes(header, out))
