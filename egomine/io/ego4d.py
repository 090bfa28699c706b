"""Ego4D readers: narration.json (both passes) and fho_main.json (critical frames and boxes).

Ego4D canonical videos are 30 fps and number frames from 0. egomine numbers frames from 1 in
every source (frame k is at t = (k - 1) / F, see frames.py), so Ego4D frame f becomes egomine
frame f + 1 here and nowhere else.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from egomine.errors import InputError
from egomine.io.detections import scale_detections
from egomine.io.epic import NarrationTable
from egomine.io.paths import validate_id
from egomine.io.problems import InputProblem
from egomine.types import (
    Box,
    FrameDetections,
    HandDetection,
    HandSide,
    HandState,
    Narration,
    ObjectDetection,
    box_centre,
    box_intersection,
)

EGO4D_FPS = 30
# '#C C', '#c C', '#CC', '#C': the camera-wearer tag with its subject 'C'; the action follows.
_WEARER_TAG = re.compile(r"^\s*#\s*c\s*c?\b\s*", re.IGNORECASE)
_SKIP_WORDS = frozenset(
    "a an the some his her its their this that these those another other up down out back on off in into "
    "onto from with to of over around away at by for through again".split()
)
# Words that open a further noun phrase: 'cuts the bread WITH the knife' names the knife too.
_PREPOSITIONS = frozenset("with from using into in on onto to off of at under over inside".split())
# FHO critical frames, in time order; the pre-contact ones nearest to contact first in PRE_FRAMES.
CRITICAL_FRAMES = ("pre_45", "pre_30", "pre_15", "pre_frame", "contact_frame", "pnr_frame", "post_frame")
PRE_FRAMES = ("pre_frame", "pre_15", "pre_30", "pre_45")
_HAND_SIDES = {"left_hand": HandSide.LEFT, "right_hand": HandSide.RIGHT}


def _load_json(path: Path) -> object:
    try:
        data = Path(path).read_bytes()
        return json.loads(data.decode("utf-8-sig"))
    except OSError as e:
        raise InputError(path, f"cannot read: {e.strerror or e}") from e
    except UnicodeDecodeError as e:
        line = data[:e.start].count(b"\n") + 1
        raise InputError(path, f"bytes that are not UTF-8 text ({data[e.start:e.start + 4]!r})", line) from e
    except json.JSONDecodeError as e:
        raise InputError(path, f"invalid JSON: {e.msg}", e.lineno) from e


def lemma(word: str) -> str:
    """A small lemmatiser for narration verbs and nouns: -ies, -es, -s, -ing (cutting -> cut)."""
    w = word.lower()
    if w.endswith("ing") and len(w) > 5:
        w = w[:-3]
        return w[:-1] if len(w) > 2 and w[-1] == w[-2] and w[-1] not in "lsz" else w
    if w.endswith("ies") and len(w) > 4:
        return w[:-3] + "y"
    if w.endswith(("ches", "shes", "sses", "xes", "zes", "oes")):
        return w[:-2]
    if w.endswith("s") and not w.endswith(("ss", "us")) and len(w) > 3:
        return w[:-1]
    return w


def parse_verb_noun(text: str) -> tuple[str, str]:
    """(verb, noun) of a camera-wearer narration without its tag: 'C picks a knife' -> ('pick', 'knife')."""
    words = re.findall(r"[A-Za-z][A-Za-z'-]*", text)
    if words and words[0] in ("C", "c"):
        words = words[1:]
    if not words:
        return "", ""
    noun = next((w for w in words[1:] if w.lower() not in _SKIP_WORDS), "")
    return lemma(words[0]), lemma(noun) if noun else ""


def parse_nouns(text: str) -> tuple[str, ...]:
    """The first noun (as ``parse_verb_noun``) and the head noun of each later prepositional phrase:
    'C cuts the bread with the knife' -> ('bread', 'knife')."""
    words = re.findall(r"[A-Za-z][A-Za-z'-]*", text)
    if words and words[0] in ("C", "c"):
        words = words[1:]
    first = parse_verb_noun(text)[1]
    out = [first] if first else []
    phrase: list[str] = []
    for w in [*words[1:], "with"]:  # a closing preposition ends the last phrase
        if w.lower() in _PREPOSITIONS:
            head = next((x for x in reversed(phrase) if x.lower() not in _SKIP_WORDS), None)
            if head and out and lemma(head) not in out:
                out.append(lemma(head))
            phrase = []
        else:
            phrase.append(w)
    return tuple(out)


def read_ego4d_narrations(path: Path) -> NarrationTable:
    """Camera-wearer narrations of both passes; #unsure, #summary and #O entries are reported, not kept."""
    data = _load_json(path)
    if not isinstance(data, dict):
        raise InputError(path, "expected an object of video_uid -> narration passes", 1)
    table = NarrationTable()
    for uid, passes in data.items():
        try:
            validate_id(uid, "video_uid")
        except ValueError as e:
            table.problems.append(InputProblem(str(path), None, str(e)))
            continue
        if not isinstance(passes, dict):
            continue
        for pass_no in (1, 2):
            pass_obj = passes.get(f"narration_pass_{pass_no}") or {}
            entries = pass_obj.get("narrations") if isinstance(pass_obj, dict) else None
            if not isinstance(entries, list):
                if pass_obj:
                    reason = f"{uid}.narration_pass_{pass_no}: expected an object with a 'narrations' list"
                    table.problems.append(InputProblem(str(path), None, reason))
                continue
            for k, entry in enumerate(entries):
                where = f"{uid}.narration_pass_{pass_no}.narrations[{k}]"
                try:
                    text = str(entry["narration_text"])
                    t = float(entry["timestamp_sec"])
                    f = entry.get("timestamp_frame")
                    frame0 = int(f) if f is not None else int(t * EGO4D_FPS)
                except (KeyError, TypeError, ValueError) as e:
                    table.problems.append(InputProblem(str(path), None, f"{where}: malformed entry ({e})"))
                    continue
                low = text.lower()
                tag = next((t for t in ("#unsure", "#summary") if t in low), None)
                if tag is None and not _WEARER_TAG.match(text):
                    tag = "not a camera-wearer (#C) narration"
                if tag:
                    table.problems.append(
                        InputProblem(str(path), None, f"{where}: skipped ({tag}): {text!r}")
                    )
                    continue
                clean = _WEARER_TAG.sub("", text, count=1).strip()
                verb, noun = parse_verb_noun(clean)
                nouns = parse_nouns(clean)
                table.rows.append(
                    Narration(
                        narration_id=f"{uid}_{pass_no}_{k}",
                        video_id=uid,
                        participant_id="",
                        start_frame=frame0 + 1,
                        stop_frame=frame0 + 1,
                        start_sec=t,
                        stop_sec=t,
                        narration=clean,
                        verb=verb,
                        verb_class=-1,
                        noun=noun,
                        noun_class=-1,
                        all_nouns=nouns,
                        source=f"{path}:{where}",
                    )
                )
    return table


@dataclass(frozen=True)
class FhoBox:
    object_type: str  # left_hand, right_hand, object_of_change, tool
    noun: str | None
    box: Box  # x1, y1, x2, y2 pixels of the canonical video


@dataclass(frozen=True)
class FhoAction:
    """One FHO narrated action; frame numbers are egomine's (Ego4D frame + 1)."""

    video_uid: str
    clip_uid: str | None
    index: int
    start_frame: int
    end_frame: int
    narration: str
    verb: str | None
    fps: float
    width: int
    height: int
    critical_frames: dict[str, int] = field(default_factory=dict)
    boxes: dict[str, tuple[FhoBox, ...]] = field(default_factory=dict)  # frame type -> boxes
    narration_sec: float | None = None  # narration_timestamp_sec of the record, where given


def _fho_box(b: dict) -> FhoBox:
    bb = b["bbox"]
    x, y, w, h = float(bb["x"]), float(bb["y"]), float(bb["width"]), float(bb["height"])
    return FhoBox(str(b["object_type"]), b.get("structured_noun"), (x, y, x + w, y + h))


def _optional_float(v: object) -> float | None:
    return None if v is None else float(v)


def read_fho(path: Path) -> list[FhoAction]:
    """Narrated actions of fho_main.json with critical frames and boxes (x, y, w, h -> x1, y1, x2, y2)."""
    data = _load_json(path)
    if not isinstance(data, dict) or not isinstance(data.get("videos"), list):
        raise InputError(path, "expected an object with a 'videos' list (fho_main.json)", 1)
    out: list[FhoAction] = []
    for vi, video in enumerate(data["videos"]):
        where = f"videos[{vi}]"
        try:
            uid = validate_id(video["video_uid"], "video_uid")
            meta = video.get("video_metadata") or {}
            fps, w, h = (
                float(meta.get("fps", EGO4D_FPS)),
                int(meta.get("width", 0)),
                int(meta.get("height", 0)),
            )
            for ii, interval in enumerate(video.get("annotated_intervals") or []):
                if interval.get("redacted"):
                    continue
                for ai, a in enumerate(interval.get("narrated_actions") or []):
                    where = f"videos[{vi}].annotated_intervals[{ii}].narrated_actions[{ai}]"
                    crit = {
                        k: int(v) + 1 for k, v in (a.get("critical_frames") or {}).items() if v is not None
                    }
                    boxes = {
                        str(fr["frame_type"]): tuple(_fho_box(b) for b in fr.get("boxes") or [])
                        for fr in a.get("frames") or []
                    }
                    out.append(
                        FhoAction(
                            video_uid=uid,
                            clip_uid=interval.get("clip_uid"),
                            index=len(out),
                            start_frame=int(a["start_frame"]) + 1,
                            end_frame=int(a["end_frame"]) + 1,
                            narration=str(a.get("narration_text", "")),
                            verb=a.get("structured_verb") or a.get("freeform_verb"),
                            fps=fps,
                            width=w,
                            height=h,
                            critical_frames=crit,
                            boxes=boxes,
                            narration_sec=_optional_float(a.get("narration_timestamp_sec")),
                        )
                    )
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            raise InputError(path, f"{where}: malformed FHO record ({type(e).__name__}: {e})") from e
    return out


def _normalised(text: str) -> str:
    return " ".join(re.findall(r"[a-z0-9']+", _WEARER_TAG.sub("", text, count=1).lower()))


def match_action(n: Narration, actions: Sequence[FhoAction], tolerance_frames: int = 2) -> FhoAction | None:
    """The FHO action a narration names: the same video and text, and the narration's time at the
    action's ``narration_timestamp_sec`` (where given) or inside its frame window; the nearest wins."""
    text = _normalised(n.narration)

    def gap(a: FhoAction) -> float | None:
        if a.video_uid != n.video_id or _normalised(a.narration) != text:
            return None
        if a.narration_sec is not None:
            d = abs(a.narration_sec - n.start_sec) * a.fps
            return d if d <= tolerance_frames else None
        if not a.start_frame <= n.start_frame <= a.end_frame:
            return None
        return abs((a.start_frame + a.end_frame) / 2 - n.start_frame)

    scored = [(g, a.index, a) for a in actions if (g := gap(a)) is not None]
    return min(scored, key=lambda x: x[:2])[2] if scored else None


def action_detections(a: FhoAction) -> dict[int, FrameDetections]:
    """Detections at an action's annotated critical frames (score 1): hands, object of change, tool.

    A hand whose box meets the ``tool`` box holds that tool (in any frame: the tool is in hand before
    it meets its object). Otherwise, from ``contact_frame`` on, a hand whose box meets the object of
    change holds it; before contact (``pre_*``, annotated so) it does not. The offset points at the
    held box, as the hand-object detector's would."""
    out: dict[int, FrameDetections] = {}
    for ft, boxes in a.boxes.items():
        frame = a.critical_frames.get(ft)
        if frame is None or not boxes:
            continue
        objects = tuple(ObjectDetection(b.box, 1.0) for b in boxes if b.object_type in ("object_of_change", "tool"))
        tools = [b.box for b in boxes if b.object_type == "tool"]
        changed = [] if ft in PRE_FRAMES else [b.box for b in boxes if b.object_type == "object_of_change"]
        hands = []
        for b in boxes:
            if b.object_type not in _HAND_SIDES:
                continue
            held = next((o for o in tools + changed if box_intersection(b.box, o) is not None), None)
            state, offset = HandState.NO_CONTACT, (0.0, 0.0)
            if held is not None:
                (hx, hy), (ox, oy) = box_centre(b.box), box_centre(held)
                state, offset = HandState.PORTABLE_OBJECT, (ox - hx, oy - hy)
            hands.append(HandDetection(b.box, 1.0, state, _HAND_SIDES[b.object_type], offset))
        out.setdefault(frame, FrameDetections(frame, tuple(hands), objects))  # first action wins a shared frame
    return out


class FhoDetections:
    """A DetectionSource of one video's FHO critical-frame boxes (other frames: nothing detected).

    Boxes are in pixels of the annotated video (``video_metadata`` width x height); ``size`` rescales
    them to the frames actually read (e.g. a downscaled copy)."""

    def __init__(self, actions: Sequence[FhoAction], size: tuple[int, int] | None = None):
        self._frames: dict[int, FrameDetections] = {}
        for a in sorted(actions, key=lambda a: a.index):
            sx = size[0] / a.width if size and a.width > 0 else 1.0
            sy = size[1] / a.height if size and a.height > 0 else 1.0
            for f, d in action_detections(a).items():
                self._frames.setdefault(f, scale_detections(d, sx, sy) if (sx, sy) != (1.0, 1.0) else d)

    def __len__(self) -> int:
        return max(self._frames, default=0)

    def frames(self) -> list[int]:
        """The annotated frame numbers."""
        return sorted(self._frames)

    def get(self, frame: int) -> FrameDetections:
        return self._frames.get(frame) or FrameDetections(frame=frame)
