"""Malformed dataset inputs, one by one: frames, narration and class CSVs, video info, HOA pickles,
generic narrations and JSON-lines detections. Each is built from the synthetic demo by one change, and
``egomine check`` must name the file (and the line, frame or item) with a clear reason, exit with the
problems code and print no traceback. Inputs that concern one item are also mined: that item fails or
is left out with the file named, and the other items still reach a shard."""

from __future__ import annotations

import gzip
import math
import os
import pickle
import shutil
import tarfile
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from egomine.cli import main
from egomine.engine.runner import run_pipeline
from egomine.engine.store import Store
from egomine.errors import EXIT_PROBLEMS
from egomine.io.detections import write_detections_jsonl
from egomine.io.epic import read_narrations
from egomine.io.generic import write_generic_narrations_csv
from egomine.io.hoa import HOADetections, detections_message_class
from tests.conftest import make_manifest

VIDEO, PID = "P01_101", "P01"
NARR = "EPIC_100_train.csv"
VERBS, NOUNS, INFO = "EPIC_100_verb_classes.csv", "EPIC_100_noun_classes.csv", "EPIC_100_video_info.csv"
FRAMES = f"{PID}/rgb_frames/{VIDEO}"
HOA = f"hand-objects/{PID}/{VIDEO}.pkl"
# The synthetic video's rows (line: narration): 2 take knife 44-89, 3 cut, 4 take spoon 225-268,
# 5 scoop, 6 take spatula 382-426.
FIRST = 44  # the first narrated frame: check always decodes it and its detections


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    from egomine.synth import generate

    root = tmp_path_factory.mktemp("fuzz-base")
    generate(root, preset="easy", seed=3, n_videos=1, interactions_per_video=3)
    rows = read_narrations(root / NARR).rows
    assert [(n.start_frame, n.stop_frame) for n in rows][::2] == [(44, 89), (225, 268), (382, 426)]
    # The same data as "any other video": simple CSV and JSON-lines detections in 456x256 pixels.
    g = root / "generic"
    hoa = HOADetections(root / HOA, 456, 256, 0.0, 0.0)
    write_detections_jsonl(g / "detections" / f"{VIDEO}.jsonl", [hoa.get(k) for k in range(1, len(hoa) + 1)])
    write_generic_narrations_csv(g / "narrations.csv", rows)
    os.symlink(root / PID / "rgb_frames", g / "rgb_frames")
    return root


def _copy(base: Path, dst: Path) -> Path:
    """A hard-linked copy (files are replaced, never written through, by the helpers below)."""
    shutil.copytree(base, dst, copy_function=os.link, symlinks=True,
                    ignore=lambda d, names: {"ground_truth"} & set(names))
    os.unlink(dst / "generic" / "rgb_frames")
    os.symlink(dst / PID / "rgb_frames", dst / "generic" / "rgb_frames")
    return dst


def _put(path: Path, data: bytes) -> None:
    if path.is_symlink() or path.exists():
        path.unlink()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)


def _lines(path: Path) -> list[bytes]:
    return path.read_bytes().splitlines(keepends=True)


def _set_line(path: Path, line: int, text: bytes) -> None:
    lines = _lines(path)
    if line > len(lines):
        lines.append(text + b"\n")
    else:
        lines[line - 1] = text + b"\n"
    _put(path, b"".join(lines))


def _set_field(path: Path, line: int, col: int, value: str) -> None:
    """Replace one field of a simple (unquoted up to ``col``) CSV line."""
    raw = _lines(path)[line - 1].rstrip(b"\n").decode()
    fields = raw.split(",")
    fields[col] = value
    _set_line(path, line, ",".join(fields).encode())


def _frame(k: int) -> str:
    return f"{FRAMES}/frame_{k:010d}.jpg"


def _garble_after_header(data: bytes, seed: int = 1) -> bytes:
    sos = data.index(b"\xff\xda") + 40
    junk = np.random.default_rng(seed).integers(0, 256, len(data) - sos, dtype=np.uint8).tobytes()
    return data[:sos] + junk


def _hoa_items(root: Path) -> list[bytes]:
    return pickle.loads((root / HOA).read_bytes())


def _put_hoa(root: Path, items: list) -> None:
    _put(root / HOA, pickle.dumps(items, protocol=2))


def _hoa_with(root: Path, frame: int, **values: float) -> None:
    """Detections of ``frame`` replaced by one hand whose box/score fields take ``values``."""
    items = _hoa_items(root)
    msg = detections_message_class()(video_id=VIDEO, frame_number=frame)
    h = msg.hands.add(score=values.get("score", 0.9), state=values.get("state", 3), side=1)
    h.bbox.left, h.bbox.top = values.get("left", 0.1), values.get("top", 0.1)
    h.bbox.right, h.bbox.bottom = values.get("right", 0.3), values.get("bottom", 0.3)
    items[frame - 1] = msg.SerializeToString()
    _put_hoa(root, items)


class _Evil:
    def __reduce__(self):
        return (os.system, ("echo pwned",))


# -- the cases: (id, change, file named, line or None, words in the reason) ------------------------
Case = tuple[str, Callable[[Path], None], str, int | None, str]
CASES: list[Case] = []


def case(cid: str, target: str, line: int | None, words: str):
    def deco(fn: Callable[[Path], None]):
        CASES.append((cid, fn, target, line, words))
        return fn
    return deco


def _narr_field(cid: str, line: int, col: int, value: str, words: str) -> None:
    case(cid, NARR, line, words)(lambda r: _set_field(r / NARR, line, col, value))


# Narration rows: each is a problem at its line; the other rows are read.
_narr_field("narr-bad-start-timestamp", 2, 4, "00:00:xx.00", "timestamp")
_narr_field("narr-bad-stop-timestamp", 4, 5, "0:0:1", "timestamp")
_narr_field("narr-61-seconds", 2, 4, "00:00:61.00", "timestamp")
_narr_field("narr-61-minutes", 6, 5, "00:61:00.00", "timestamp")
_narr_field("narr-bad-narration-timestamp", 2, 3, "yesterday", "timestamp")
_narr_field("narr-start-frame-word", 2, 6, "abc", "invalid literal")
_narr_field("narr-start-frame-float", 4, 6, "225.5", "invalid literal")
_narr_field("narr-stop-frame-empty", 6, 7, "", "invalid literal")
_narr_field("narr-stop-before-start", 2, 7, "10", "before start_frame")
_narr_field("narr-start-frame-zero", 4, 6, "0", "counts from 1")
_narr_field("narr-start-frame-negative", 6, 6, "-5", "counts from 1")
_narr_field("narr-video-id-dotdot", 2, 2, "../P01_101", "video_id")
_narr_field("narr-video-id-space", 4, 2, "P01 101", "video_id")
_narr_field("narr-video-id-empty", 2, 2, "", "video_id")
_narr_field("narr-participant-slash", 2, 1, "P01/x", "participant_id")
_narr_field("narr-narration-id-empty", 4, 0, "", "narration_id")
_narr_field("narr-narration-id-dotdot", 6, 0, "a..b", "narration_id")
_narr_field("narr-verb-class-word", 2, 10, "seven", "invalid literal")
_narr_field("narr-noun-class-float", 4, 12, "1.5", "invalid literal")
_narr_field("narr-all-nouns-bare-word", 2, 13, "knife", "list literal")
_narr_field("narr-all-nouns-ints", 2, 13, "[4]", "list of str")
_narr_field("narr-all-nouns-call", 6, 13, "__import__('os')", "list literal")
_narr_field("narr-all-noun-classes-strs", 2, 14, "['4']", "list of int")
_narr_field("narr-all-noun-classes-dict", 4, 14, "{1: 2}", "list of int")


@case("narr-too-few-columns", NARR, 4, "expected 15 columns, got 8")
def _(r):
    _set_line(r / NARR, 4, b"P01_101_2,P01,P01_101,00:00:04.500,00:00:04.50,00:00:05.36,225,268")


@case("narr-too-many-columns", NARR, 2, "expected 15 columns, got 16")
def _(r):
    _set_line(r / NARR, 2, _lines(r / NARR)[1].rstrip(b"\n") + b",extra")


@case("narr-non-utf8-narration", NARR, 2, "not UTF-8")
def _(r):
    _set_line(r / NARR, 2, _lines(r / NARR)[1].rstrip(b"\n").replace(b"grab knife", b"grab kn\xff\xfeife"))


@case("narr-latin1-noun", NARR, 6, "not UTF-8")
def _(r):
    _set_line(r / NARR, 6, _lines(r / NARR)[5].rstrip(b"\n").replace(b"grab spatula", b"grab spatul\xe9"))


@case("narr-cp1252-quote", NARR, 4, "not UTF-8")
def _(r):
    _set_line(r / NARR, 4, _lines(r / NARR)[3].rstrip(b"\n").replace(b"pick up spoon", b"pick up \x93spoon\x94"))


@case("narr-nul-byte", NARR, 2, "video_id")
def _(r):
    _set_field(r / NARR, 2, 2, "P01_\x00101")


@case("narr-duplicate-id", NARR, 7, "duplicate narration_id P01_101_0")
def _(r):
    _set_line(r / NARR, 7, _lines(r / NARR)[1].rstrip(b"\n"))


@case("narr-unterminated-quote", NARR, 6, "columns")
def _(r):
    _set_line(r / NARR, 6, _lines(r / NARR)[5].rstrip(b"\n").replace(b"['spatula']", b"\"['spatula']"))


@case("narr-window-past-the-frames", FRAMES, None, "missing (frames 444-500")
def _(r):
    _set_field(r / NARR, 6, 7, "500")


@case("narr-video-without-frames", f"{PID}/rgb_frames/P01_102", None, "no frames for video P01_102")
def _(r):
    _set_line(r / NARR, 7, _lines(r / NARR)[1].rstrip(b"\n").replace(b"P01_101", b"P01_102"))


# Whole narration files.
@case("narr-header-renamed", NARR, 1, "not an EPIC-KITCHENS narration CSV")
def _(r):
    _set_line(r / NARR, 1, _lines(r / NARR)[0].rstrip(b"\n").replace(b"stop_frame", b"end_frame"))


@case("narr-empty-file", NARR, 1, "empty file")
def _(r):
    _put(r / NARR, b"")


@case("narr-missing-file", NARR, None, "cannot read")
def _(r):
    (r / NARR).unlink()


@case("narr-is-a-directory", NARR, None, "cannot read")
def _(r):
    (r / NARR).unlink()
    (r / NARR).mkdir()


@case("narr-random-bytes", NARR, 1, "")
def _(r):
    _put(r / NARR, np.random.default_rng(5).integers(0, 256, 3000, dtype=np.uint8).tobytes())


@case("narr-non-utf8-header", NARR, 1, "not UTF-8")
def _(r):
    _set_line(r / NARR, 1, b"\xffnarration_id" + _lines(r / NARR)[0][12:].rstrip(b"\n"))


@case("narr-utf16", NARR, 1, "")
def _(r):
    _put(r / NARR, (r / NARR).read_text().encode("utf-16"))


@case("narr-gzipped", NARR, 1, "")
def _(r):
    _put(r / NARR, gzip.compress((r / NARR).read_bytes()))


# Class files: the whole file is refused, at the line.
for _name, _file in (("verbs", VERBS), ("nouns", NOUNS)):
    case(f"{_name}-header", _file, 1, "expected header id,key,instances,category")(
        lambda r, f=_file: _set_line(r / f, 1, b"id,name,instances,category"))
    case(f"{_name}-id-word", _file, 2, "invalid literal")(lambda r, f=_file: _set_field(r / f, 2, 0, "zero"))
    case(f"{_name}-duplicate-id", _file, 3, "duplicate class id")(
        lambda r, f=_file: _set_line(r / f, 3, _lines(r / f)[1].rstrip(b"\n")))
    case(f"{_name}-instances-not-list", _file, 3, "list literal")(
        lambda r, f=_file: _set_line(r / f, 3, b"90,put,put-down,leave"))
    case(f"{_name}-three-columns", _file, 2, "expected 4 columns, got 3")(
        lambda r, f=_file: _set_line(r / f, 2, b"0,take,\"['take']\""))
    case(f"{_name}-non-utf8", _file, 2, "not UTF-8")(
        lambda r, f=_file: _set_line(r / f, 2, b"0,t\xe4ke,\"['take']\",retrieve"))
    case(f"{_name}-empty", _file, 1, "not an EPIC-KITCHENS class CSV")(lambda r, f=_file: _put(r / f, b""))
    case(f"{_name}-missing", _file, None, "cannot read")(lambda r, f=_file: (r / f).unlink())


# Video info.
_INFO_OK = "P01_101,8.86,50.0,1920x1080"
for _cid, _row, _words in (
    ("info-fps-word", "P01_101,8.86,fifty,1920x1080", "could not convert"),
    ("info-duration-word", "P01_101,long,50.0,1920x1080", "could not convert"),
    ("info-resolution-by", "P01_101,8.86,50.0,1920by1080", "invalid literal"),
    ("info-resolution-one-number", "P01_101,8.86,50.0,1920", "expected 2"),
    ("info-video-id-dotdot", "../P01_101,8.86,50.0,1920x1080", "video_id"),
    ("info-three-columns", "P01_101,8.86,50.0", "expected 4 columns, got 3"),
    ("info-non-utf8", "P01_101,8.86,50.0,1920\xd71080", "not UTF-8"),
):
    case(_cid, INFO, 2, _words)(lambda r, row=_row: _set_line(
        r / INFO, 2, row.encode("latin-1") if "\xd7" in row else row.encode()))
case("info-header", INFO, 1, "expected header video_id,duration,fps,resolution")(
    lambda r: _set_line(r / INFO, 1, b"video,duration,fps,resolution"))
case("info-empty", INFO, 1, "expected header")(lambda r: _put(r / INFO, b""))
case("info-missing", INFO, None, "cannot read")(lambda r: (r / INFO).unlink())


# HOA detections.
case("hoa-truncated", HOA, None, "not a hand-object detections pickle")(
    lambda r: _put(r / HOA, (r / HOA).read_bytes()[:500]))
case("hoa-text", HOA, None, "not a hand-object detections pickle")(lambda r: _put(r / HOA, b"frame,box\n1,2\n"))
case("hoa-empty", HOA, None, "not a hand-object detections pickle")(lambda r: _put(r / HOA, b""))
case("hoa-dict", HOA, None, "expected a pickled list of bytes, got dict")(
    lambda r: _put(r / HOA, pickle.dumps({"frames": []}, protocol=2)))
case("hoa-int-item", HOA, None, "item 3 is int")(lambda r: _put_hoa(r, _hoa_items(r)[:3] + [7] + _hoa_items(r)[4:]))
case("hoa-str-item", HOA, None, "item 0 is str")(lambda r: _put_hoa(r, ["x"] + _hoa_items(r)[1:]))
case("hoa-hostile-global", HOA, None, "refused")(lambda r: _put(r / HOA, pickle.dumps([_Evil()], protocol=2)))
case("hoa-numpy-array", HOA, None, "refused")(lambda r: _put(r / HOA, pickle.dumps(np.zeros(3), protocol=2)))
case("hoa-missing", HOA, None, "no detections file for video P01_101")(lambda r: (r / HOA).unlink())
case("hoa-directory", HOA, None, "no detections file for video P01_101")(
    lambda r: ((r / HOA).unlink(), (r / HOA).mkdir()))
case("hoa-short", HOA, None, "100 detection frames for 443 video frames")(
    lambda r: _put_hoa(r, _hoa_items(r)[:100]))


def _garbled_item(r: Path) -> None:
    items = _hoa_items(r)
    items[FIRST - 1] = b"\xff\xfe\xfd garbage"
    _put_hoa(r, items)


case("hoa-garbled-item", HOA, None, f"item {FIRST - 1} is not a hand-object Detections protobuf")(_garbled_item)
case("hoa-nan-left", HOA, None, f"item {FIRST - 1} (frame {FIRST}) of video {VIDEO}")(
    lambda r: _hoa_with(r, FIRST, left=math.nan))
case("hoa-nan-bottom", HOA, None, "non-finite coordinate")(lambda r: _hoa_with(r, FIRST, bottom=math.nan))
case("hoa-inf-right", HOA, None, "non-finite coordinate")(lambda r: _hoa_with(r, FIRST, right=math.inf))
case("hoa-nan-score", HOA, None, "non-finite")(lambda r: _hoa_with(r, FIRST, score=math.nan))
case("hoa-unknown-state", HOA, None, f"item {FIRST - 1}")(lambda r: _hoa_with(r, FIRST, state=9))


# Frames.
case("frame-garbled-after-header", _frame(FIRST), None, "corrupt JPEG")(
    lambda r: _put(r / _frame(FIRST), _garble_after_header((r / _frame(FIRST)).read_bytes())))
def _garble_window(r: Path) -> None:
    # Every frame of the first take's window (44-89): whichever frames the stages read, one is bad.
    for k in range(FIRST, 90):
        _put(r / _frame(k), _garble_after_header((r / _frame(k)).read_bytes()))


case("frames-garbled-in-window", _frame(FIRST), None, "corrupt JPEG")(_garble_window)
case("frame-truncated", _frame(FIRST), None, "cut short")(
    lambda r: _put(r / _frame(FIRST), (r / _frame(FIRST)).read_bytes()[:-2000]))
case("frame-empty", _frame(FIRST), None, "corrupt JPEG: empty file")(lambda r: _put(r / _frame(FIRST), b""))
case("frame-header-only", _frame(FIRST), None, "corrupt JPEG")(
    lambda r: _put(r / _frame(FIRST), (r / _frame(FIRST)).read_bytes()[:400]))
case("frame-png-named-jpg", _frame(FIRST), None, "not a JPEG")(
    lambda r: _put(r / _frame(FIRST), cv2.imencode(".png", np.zeros((256, 456, 3), np.uint8))[1].tobytes()))
case("frame-text", _frame(FIRST), None, "not a JPEG")(lambda r: _put(r / _frame(FIRST), b"not an image"))
case("frame-stray-marker", _frame(FIRST), None, "stray marker")(
    lambda r: _put(r / _frame(FIRST), (lambda d: d[:len(d) // 2] + b"\xff\x5a" + d[len(d) // 2 + 2:])(
        (r / _frame(FIRST)).read_bytes())))
case("frame-wrong-size", _frame(FIRST), None, "is 228x128, the video's frames are 456x256")(
    lambda r: _put(r / _frame(FIRST), cv2.imencode(".jpg", np.zeros((128, 228, 3), np.uint8))[1].tobytes()))
case("frame-directory", _frame(FIRST), None, "cannot read frame")(
    lambda r: ((r / _frame(FIRST)).unlink(), (r / _frame(FIRST)).mkdir()))
case("frame-dangling-link", _frame(FIRST), None, "cannot read frame")(
    lambda r: ((r / _frame(FIRST)).unlink(), os.symlink(r / "nowhere.jpg", r / _frame(FIRST))))
case("frame-missing-one", FRAMES, None, f"1 of the 249 frames inside its narrated windows are missing (frames {FIRST};")(
    lambda r: (r / _frame(FIRST)).unlink())
case("frame-missing-run", FRAMES, None, "missing (frames 230-239")(
    lambda r: [(r / _frame(k)).unlink() for k in range(230, 240)])
case("frame-missing-before-extraction", FRAMES, None, "missing (frames 44-60;")(
    lambda r: [(r / _frame(k)).unlink() for k in range(1, 61)])
case("frames-folder-missing", FRAMES, None, "no frames for video P01_101")(lambda r: shutil.rmtree(r / FRAMES))
case("frames-folder-empty", FRAMES, None, "no frames to take the frame size from")(
    lambda r: [p.unlink() for p in (r / FRAMES).iterdir()])
case("frames-folder-is-a-file", FRAMES, None, "no frames for video P01_101")(
    lambda r: (shutil.rmtree(r / FRAMES), _put(r / FRAMES, b"x")))
case("frames-folder-dangling-link", FRAMES, None, "no frames for video P01_101")(
    lambda r: (shutil.rmtree(r / FRAMES), os.symlink(r / "gone", r / FRAMES)))
case("frames-folder-link-loop", FRAMES, None, "no frames for video P01_101")(
    lambda r: (shutil.rmtree(r / FRAMES), os.symlink(r / FRAMES, r / FRAMES)))


def _tar_instead(r: Path, mode: str = "w", drop: set[int] = frozenset()) -> None:
    tar = r / f"{PID}/rgb_frames/{VIDEO}.tar"
    with tarfile.open(tar, mode) as t:
        for p in sorted((r / FRAMES).iterdir()):
            if int(p.stem.split("_")[1]) not in drop:
                t.add(p, arcname=f"./{p.name}")
    shutil.rmtree(r / FRAMES)


case("tar-gzipped", f"{PID}/rgb_frames/{VIDEO}.tar", None, "not a readable uncompressed tar")(
    lambda r: _tar_instead(r, "w:gz"))
case("tar-truncated", f"{PID}/rgb_frames/{VIDEO}.tar", None, "")(
    lambda r: (_tar_instead(r), (lambda t: _put(t, t.read_bytes()[:5000]))(r / f"{PID}/rgb_frames/{VIDEO}.tar")))
case("tar-missing-frames", f"{PID}/rgb_frames/{VIDEO}.tar", None, "missing (frames 225-230")(
    lambda r: _tar_instead(r, drop=set(range(225, 231))))
case("tar-random-bytes", f"{PID}/rgb_frames/{VIDEO}.tar", None, "not a readable uncompressed tar")(
    lambda r: (shutil.rmtree(r / FRAMES), _put(r / f"{PID}/rgb_frames/{VIDEO}.tar", os.urandom(0) + b"\x00\x01" * 700)))
case("video-garbage", f"{PID}/videos/{VIDEO}.MP4", None, "not a readable video file")(
    lambda r: (shutil.rmtree(r / FRAMES), _put(r / f"{PID}/videos/{VIDEO}.MP4", b"\x00\x00\x00\x18ftypmp42" + b"\x07" * 3000)))


# Generic narrations and JSON-lines detections (the layout of "any other video").
GN, GD = "generic/narrations.csv", f"generic/detections/{VIDEO}.jsonl"
for _cid, _col, _value, _words in (
    ("generic-start-word", 2, "soon", "start_sec"),
    ("generic-start-negative", 2, "-1", "start_sec"),
    ("generic-start-nan", 2, "nan", "start_sec"),
    ("generic-stop-inf", 3, "inf", "stop_sec"),
    ("generic-stop-before-start", 3, "0.1", "before start_sec"),
    ("generic-video-dotdot", 1, "../x", "video_id"),
    ("generic-id-slash", 0, "a/b", "narration_id"),
):
    case(_cid, GN, 3, _words)(lambda r, c=_col, v=_value: _set_field(r / GN, 3, c, v))
case("generic-non-utf8-row", GN, 2, "not UTF-8")(
    lambda r: _set_line(r / GN, 2, _lines(r / GN)[1].rstrip(b"\n").replace(b"knife", b"kn\xefe", 1)))
case("generic-extra-column", GN, 4, "expected 7 columns, got 8")(
    lambda r: _set_line(r / GN, 4, _lines(r / GN)[3].rstrip(b"\n") + b",x"))
case("generic-unknown-column", GN, 1, "unknown column(s) colour")(
    lambda r: _set_line(r / GN, 1, _lines(r / GN)[0].rstrip(b"\n") + b",colour"))
case("generic-header-missing-noun", GN, 1, "expected a header with columns")(
    lambda r: _set_line(r / GN, 1, _lines(r / GN)[0].replace(b"noun", b"object").rstrip(b"\n")))
for _cid, _text, _words in (
    ("jsonl-truncated-record", b'{"frame": 5, "hands": [', "bad detections record"),
    ("jsonl-not-an-object", b"[1, 2, 3]", "integer 'frame'"),
    ("jsonl-frame-string", b'{"frame": "five", "hands": [], "objects": []}', "integer 'frame'"),
    ("jsonl-box-three-numbers", b'{"frame": 5, "objects": [{"box": [1, 2, 3], "score": 0.9}]}', "list of 4 numbers"),
    ("jsonl-box-nan", b'{"frame": 5, "objects": [{"box": [1, NaN, 3, 4], "score": 0.9}]}', "finite numbers"),
    ("jsonl-score-string", b'{"frame": 5, "objects": [{"box": [1, 2, 3, 4], "score": "high"}]}', "finite numbers"),
    ("jsonl-state-unknown", b'{"frame": 5, "hands": [{"box": [1, 2, 3, 4], "score": 1, "state": "GLUED"}]}',
     "bad detections record"),
    ("jsonl-duplicate-frame", b'{"frame": 4, "hands": [], "objects": []}', "frame 4 appears twice"),
    ("jsonl-non-utf8", b'{"frame": 5, "hands": [], "objects": [], "note": "\xff"}', "not UTF-8"),
):
    case(_cid, GD, 5, _words)(lambda r, t=_text: _set_line(r / GD, 5, t))


def _manifest_file(root: Path, tmp: Path, generic: bool) -> Path:
    if generic:
        ds = {"format": "generic", "root": str(root / "generic"), "narrations": ["narrations.csv"],
              "detections": "detections", "frame_rate": 50.0}
    else:
        ds = {"root": str(root), "narrations": [NARR], "verb_classes": VERBS, "noun_classes": NOUNS,
              "video_info": INFO}
    path = tmp / "manifest.yaml"
    path.write_text(yaml.safe_dump({"name": "fuzz", "store": str(tmp / "store"), "dataset": ds}))
    return path


def test_there_are_at_least_90_distinct_inputs():
    assert len({c[0] for c in CASES}) == len(CASES) >= 90


def test_the_unchanged_inputs_check_clean(base, tmp_path, capsys):
    root = _copy(base, tmp_path / "data")
    for generic in (False, True):
        assert main(["check", "-m", str(_manifest_file(root, tmp_path, generic))]) == 0
    assert "manifest and data look complete" in capsys.readouterr().out


@pytest.mark.parametrize(("cid", "change", "target", "line", "words"), CASES, ids=[c[0] for c in CASES])
def test_check_names_the_file_and_place(base, tmp_path, capsys, cid, change, target, line, words):
    root = _copy(base, tmp_path / "data")
    change(root)
    rc = main(["check", "-m", str(_manifest_file(root, tmp_path, target.startswith("generic/")))])
    out = capsys.readouterr()
    text = out.out + out.err
    assert rc == EXIT_PROBLEMS, text
    assert "Traceback" not in text
    where = str(root / target) + (f":{line}:" if line is not None else "")
    hits = [ln for ln in text.splitlines() if where in ln and words in ln]
    assert hits, f"expected {where!r} with {words!r} in:\n{text}"


# -- per-item inputs through the pipeline: the item fails or is left out, the others are mined ---------
PER_ITEM = {
    "frames-garbled-in-window": ("P01_101_0", "corrupt JPEG"),
    "hoa-nan-left": ("P01_101_0", "non-finite coordinate"),
    "narr-non-utf8-narration": ("P01_101_0", None),  # the row is dropped: no item
    "frame-missing-run": ("P01_101_2", None),  # frames 230-239 of the spoon's take window
}


@pytest.mark.parametrize("cid", sorted(PER_ITEM))
def test_per_item_inputs_leave_the_other_items_mined(base, tmp_path, cid):
    change = next(c[1] for c in CASES if c[0] == cid)
    item, message = PER_ITEM[cid]
    root = _copy(base, tmp_path / "data")
    change(root)
    m = make_manifest(root, tmp_path / "store")
    summary = run_pipeline(m, "shard", progress=False)
    store = Store(m.store_path)
    recs = {(stage, it): store.read_record(stage, key) for (stage, it), key in summary.keys.items()}
    others = {"P01_101_0", "P01_101_2", "P01_101_4"} - {item}
    for other in others:
        assert recs[("shard", other)].status == "ok", (other, recs[("shard", other)])
    mine = {stage: rec for (stage, it), rec in recs.items() if it == item}
    if message is None and cid.startswith("narr"):
        assert not mine  # the malformed row makes no item
    elif message is not None:
        failed = [rec for rec in mine.values() if rec.status == "failed"]
        assert failed and message in failed[0].message and str(root) in failed[0].message
    else:
        # Missing frames inside the window: the item is mined around them or fails naming the frame.
        failed = [rec for rec in mine.values() if rec.status == "failed"]
        assert mine["shard"].status == "ok" or (failed and all("frame_000000023" in r.message for r in failed))
