from __future__ import annotations

import json

import pytest

from egomine.errors import InputError
from egomine.io.ego4d import lemma, parse_verb_noun, read_ego4d_narrations, read_fho

UID = "77cc4654-4eec-44c6-af05-dbdf71f9a401"


def _entry(t: float, text: str) -> dict:
    return {
        "timestamp_sec": t,
        "timestamp_frame": int(t * 30),
        "_unmapped_timestamp_sec": t,
        "narration_text": text,
        "annotation_uid": "920182f7",
    }


def test_narrations_both_passes_tags_and_skips(tmp_path):
    data = {
        UID: {
            "narration_pass_1": {
                "narrations": [
                    _entry(0.0, "#C C picks a knife from the table"),
                    _entry(4.53806, "#c C cutting the onions"),
                    _entry(5.0, "#CC washes the spoon"),
                    _entry(6.0, "#C C picks #unsure"),
                    _entry(7.0, "#summary C cooks a meal"),
                    _entry(8.0, "#O a man X opens the door"),
                ],
                "summaries": [],
            },
            "narration_pass_2": {"narrations": [_entry(12.92098, "#C C opens a shelf")], "summaries": []},
            "status": "complete",
        }
    }
    path = tmp_path / "narration.json"
    path.write_text(json.dumps(data))
    table = read_ego4d_narrations(path)
    got = [(n.narration_id, n.start_frame, n.verb, n.noun) for n in table.rows]
    assert got == [
        (f"{UID}_1_0", 1, "pick", "knife"),
        (f"{UID}_1_1", 137, "cut", "onion"),
        (f"{UID}_1_2", 151, "wash", "spoon"),
        (f"{UID}_2_0", 388, "open", "shelf"),
    ]
    assert [n.narration for n in table.rows[:3]] == [
        "picks a knife from the table",
        "cutting the onions",
        "washes the spoon",
    ]
    reasons = " | ".join(p.reason for p in table.problems)
    assert len(table.problems) == 3
    assert "#unsure" in reasons and "#summary" in reasons and "camera-wearer" in reasons


def test_lemma_and_parse():
    assert [lemma(w) for w in ("picks", "washes", "carries", "cutting", "stirring", "glass")] == [
        "pick",
        "wash",
        "carry",
        "cut",
        "stir",
        "glass",
    ]
    assert parse_verb_noun("C puts the small bowl down") == ("put", "small")  # first noun-ish word: imperfect
    assert parse_verb_noun("C scoops up some rice") == ("scoop", "rice")


def test_fho_boxes_and_critical_frames(tmp_path):
    action = {
        "start_frame": 100,
        "end_frame": 220,
        "narration_text": "#C C cuts the onion with a knife",
        "structured_verb": "cut_(trim,_slice,_chop)",
        "freeform_verb": "cut",
        "critical_frames": {
            "pre_45": 110,
            "pre_frame": 155,
            "contact_frame": 160,
            "pnr_frame": 170,
            "post_frame": None,
        },
        "frames": [
            {
                "frame_type": "contact_frame",
                "frame_number": 160,
                "boxes": [
                    {
                        "object_type": "tool",
                        "structured_noun": "knife",
                        "bbox": {"x": 10.5, "y": 20.0, "width": 100.0, "height": 50.25},
                    },
                    {
                        "object_type": "right_hand",
                        "structured_noun": None,
                        "bbox": {"x": 0, "y": 0, "width": 5, "height": 5},
                    },
                ],
            }
        ],
    }
    data = {
        "videos": [
            {
                "video_uid": "v1",
                "video_metadata": {"fps": 30.0, "width": 1920, "height": 1440},
                "annotated_intervals": [
                    {"clip_uid": "c1", "redacted": False, "narrated_actions": [action]},
                    {"clip_uid": "c2", "redacted": True, "narrated_actions": [action]},
                ],
            }
        ]
    }
    path = tmp_path / "fho_main.json"
    path.write_text(json.dumps(data))
    (a,) = read_fho(path)
    assert (a.video_uid, a.clip_uid, a.start_frame, a.end_frame, a.verb) == ("v1", "c1", 101, 221, a.verb)
    assert a.critical_frames == {"pre_45": 111, "pre_frame": 156, "contact_frame": 161, "pnr_frame": 171}
    tool, hand = a.boxes["contact_frame"]
    assert (
        tool.box == (10.5, 20.0, 110.5, 70.25) and tool.noun == "knife" and hand.object_type == "right_hand"
    )
    del data["videos"][0]["annotated_intervals"][0]["narrated_actions"][0]["start_frame"]
    path.write_text(json.dumps(data))
    with pytest.raises(InputError, match="narrated_actions\\[0\\]"):
        read_fho(path)
    path.write_text("{not json")
    with pytest.raises(InputError) as e:
        read_fho(path)
    assert e.value.line == 1
