from __future__ import annotations

import csv
import math
from fractions import Fraction

import pytest
from hypothesis import given
from hypothesis import strategies as st

from egomine.errors import InputError
from egomine.io.epic import (
    NARRATION_COLUMNS,
    format_timestamp,
    frame_rate_for,
    parse_timestamp,
    read_classes,
    read_frame_counts,
    read_narrations,
    read_video_info,
    timestamp_to_frame,
    write_classes_csv,
    write_frame_counts_csv,
    write_narrations_csv,
    write_video_info_csv,
)
from egomine.types import Narration, VideoInfo

ROW_FILES = [
    "epic100_train_rows.csv",
    "epic100_validation_rows.csv",
    "epic100_ext50fps_rows.csv",
    "epic100_test_timestamps_rows.csv",
]


def test_frame_rate_rule():
    assert frame_rate_for("P01_01") == 60
    assert frame_rate_for("P37_99") == 60
    assert frame_rate_for("P01_101") == 50
    with pytest.raises(ValueError):
        frame_rate_for("P01_1")


@pytest.mark.parametrize("name", ROW_FILES)
def test_frame_rule_matches_real_rows(formats, name):
    rows = list(csv.DictReader(open(formats / name, newline="")))
    assert rows
    for r in rows:
        for k in ("start", "stop"):
            t = parse_timestamp(r[f"{k}_timestamp"])
            assert timestamp_to_frame(t, r["video_id"]) == int(r[f"{k}_frame"]), (r["narration_id"], k)


@given(st.integers(0, 10 * 3600 * 100), st.sampled_from(["P01_01", "P01_101"]))
def test_frame_rule_is_exact_floor_of_decimal_timestamp(hundredths, vid):
    text = format_timestamp(hundredths / 100, 2)
    exact = Fraction(hundredths, 100) * frame_rate_for(vid)
    assert timestamp_to_frame(parse_timestamp(text), vid) == max(1, math.floor(exact))


@given(st.integers(0, 99 * 3600 * 1000))
def test_timestamp_round_trip(ms):
    text = format_timestamp(ms / 1000, 3)
    assert len(text.split(".")[1]) == 3
    assert round(parse_timestamp(text) * 1000) == ms


@pytest.mark.parametrize("bad", ["", "1:2:3", "00:00:60.00", "00:61:00.00", "aa:00:00.00", "00:00:01"])
def test_parse_timestamp_rejects(bad):
    with pytest.raises(ValueError):
        parse_timestamp(bad)


@pytest.mark.parametrize("name", ROW_FILES)
def test_reads_real_rows(formats, name):
    table = read_narrations(formats / name)
    assert table.problems == []
    lines = sum(1 for _ in open(formats / name)) - 1
    assert len(table.rows) == lines
    n = table.rows[0]
    assert n.source == f"{formats / name}:2"
    if "test" in name:
        assert (n.verb, n.verb_class, n.noun_class) == ("", -1, -1)
    else:
        assert n.all_nouns and len(n.all_nouns) == len(n.all_noun_classes)


def _narration(i: int, vid: str = "P01_01") -> Narration:
    start = 1.5 + i * 2.25
    return Narration(
        narration_id=f"{vid}_{i}",
        video_id=vid,
        participant_id=vid[:3],
        start_sec=start,
        stop_sec=start + 1.25,
        start_frame=timestamp_to_frame(start, vid),
        stop_frame=timestamp_to_frame(start + 1.25, vid),
        narration="put knife, spoon on board",
        verb="put-on",
        verb_class=1,
        noun="knife:bread",
        noun_class=4,
        all_nouns=("knife:bread", "spoon", "board:chopping"),
        all_noun_classes=(4, 1, 9),
    )


def test_narrations_round_trip(tmp_path):
    rows = [_narration(i) for i in range(5)] + [_narration(0, "P02_103")]
    path = tmp_path / "EPIC_100_train.csv"
    write_narrations_csv(path, rows)
    with open(path, newline="") as f:
        header = next(csv.reader(f))
    assert tuple(header) == NARRATION_COLUMNS
    table = read_narrations(path)
    assert table.problems == []
    for line, (a, b) in enumerate(zip(rows, table.rows, strict=True), start=2):
        assert b.source == f"{path}:{line}"
        assert b == Narration(**{**a.__dict__, "source": b.source})


def test_written_literals_match_epic_style(tmp_path, formats):
    path = tmp_path / "out.csv"
    write_narrations_csv(path, read_narrations(formats / "epic100_train_rows.csv").rows)

    # Byte-identical except narration_timestamp, which Narration does not keep (written as the start).
    def rows(p):
        return [r[:3] + r[4:] for r in csv.reader(p.read_text().splitlines())]

    assert rows(path) == rows(formats / "epic100_train_rows.csv")
    assert path.read_text().count('"') == (formats / "epic100_train_rows.csv").read_text().count('"')


def test_malformed_rows_are_reported_with_line_numbers(tmp_path, formats):
    lines = (formats / "epic100_train_rows.csv").read_text().splitlines()
    good = lines[1]
    fields = next(csv.reader([good]))

    def row(**change):
        f = dict(zip(NARRATION_COLUMNS, fields, strict=True))
        f.update(change)
        return ",".join(f'"{v}"' if "," in v else v for v in f.values())

    bad = [
        good + ",extra",  # 2: column count
        row(start_frame="x12"),  # 3: bad int
        row(stop_timestamp="00:00:3.37"),  # 4: bad timestamp
        row(all_nouns="['door', __import__('os')]"),  # 5: not a literal list
        row(all_noun_classes="['3']"),  # 6: list of str, not int
        row(video_id="../P01_01"),  # 7: bad id
        row(narration_id="P01_01_900", narration_timestamp=""),  # 8: kept, reported
        row(narration_id="P01_01_901"),  # 9: fine
    ]
    path = tmp_path / "bad.csv"
    path.write_text("\n".join([lines[0], *bad]) + "\n")
    table = read_narrations(path)
    assert [p.line for p in table.problems] == [2, 3, 4, 5, 6, 7, 8]
    assert all(p.path == str(path) for p in table.problems)
    assert "missing narration_timestamp" in table.problems[-1].reason
    assert "video_id" in table.problems[5].reason
    assert [n.narration_id for n in table.rows] == ["P01_01_900", "P01_01_901"]


def test_not_a_narration_csv_raises_naming_file(tmp_path):
    path = tmp_path / "other.csv"
    path.write_text("a,b,c\n1,2,3\n")
    with pytest.raises(InputError) as e:
        read_narrations(path)
    assert e.value.path == str(path) and e.value.line == 1
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(InputError, match="empty.csv:1"):
        read_narrations(tmp_path / "empty.csv")


def test_class_mapping_real_rows(formats):
    verbs = read_classes(formats / "epic100_verb_classes_rows.csv")
    nouns = read_classes(formats / "epic100_noun_classes_rows.csv")
    assert verbs.id_of("grab") == 0 and verbs.key(0) == "take"
    assert verbs.id_of("pick-up") == 0 and verbs.id_of("put-down") == 1
    assert nouns.id_of("knife:bread") == 4 and nouns.key(4) == "knife"
    assert nouns.id_of("knife:unlisted") == 4  # head-word fallback
    assert nouns.id_of("spoon:slotted") == 1
    assert nouns.id_of("zebra") is None
    assert "blade" in nouns.instances(4)


def test_classes_round_trip_and_errors(tmp_path):
    entries = [(0, "take", ["take", "grab", "pick-up"], "retrieve"), (7, "cut", ["cut", "slice"], "divide")]
    path = tmp_path / "verbs.csv"
    write_classes_csv(path, entries)
    t = read_classes(path)
    assert [(i, t.key(i), t.instances(i)) for i in (0, 7)] == [(e[0], e[1], e[2]) for e in entries]
    assert t.id_of("slice") == 7
    path.write_text(path.read_text() + "9,bad,\"['x', 1]\",cat\n")
    with pytest.raises(InputError) as e:
        read_classes(path)
    assert e.value.line == 4


def test_video_info_and_frame_counts(tmp_path, formats):
    info = read_video_info(formats / "epic100_video_info_rows.csv")
    assert info["P01_01"].frame_rate == 60 and abs(info["P01_01"].fps - 59.94) < 0.01
    assert info["P01_101"].frame_rate == 50 and (info["P01_101"].width, info["P01_101"].height) == (
        1920,
        1080,
    )
    assert info["P18_09"].frame_rate == 60  # 90 fps native, still counted at 60
    out = tmp_path / "vi.csv"
    write_video_info_csv(out, list(info.values()))
    assert read_video_info(out) == info
    counts = read_frame_counts(formats / "epic100_hoa_frame_counts_rows.csv")
    assert counts["P01_01"] == 99135
    write_frame_counts_csv(tmp_path / "fc.csv", counts)
    assert read_frame_counts(tmp_path / "fc.csv") == counts
    synth = VideoInfo("P01_02", 456, 256, fps=50.0, frame_rate=60, num_frames=600)
    write_video_info_csv(out, [synth])
    assert read_video_info(out)["P01_02"].extra["duration"] == pytest.approx(10.0)
