from __future__ import annotations

import json

import numpy as np
import pytest

from egomine.errors import InputError
from egomine.io.detections import (
    from_100doh,
    hand_object,
    read_detections_jsonl,
    scale_detections,
    write_detections_jsonl,
)
from egomine.types import FrameDetections, HandDetection, HandSide, HandState, ObjectDetection

OBJ_NEAR = ObjectDetection((100.0, 100.0, 140.0, 140.0), 0.9)  # centre (120, 120)
OBJ_FAR = ObjectDetection((0.0, 0.0, 20.0, 20.0), 0.95)  # centre (10, 10)


def _hand(state=HandState.PORTABLE_OBJECT, offset=(60.0, 60.0)) -> HandDetection:
    return HandDetection((40.0, 40.0, 80.0, 80.0), 0.9, state, HandSide.RIGHT, offset)  # centre (60, 60)


def test_hand_object_follows_the_offset():
    assert hand_object(_hand(), [OBJ_FAR, OBJ_NEAR]) is OBJ_NEAR
    assert hand_object(_hand(offset=(-50.0, -50.0)), [OBJ_NEAR, OBJ_FAR]) is OBJ_FAR
    assert hand_object(_hand(HandState.NO_CONTACT), [OBJ_NEAR]) is None
    assert hand_object(_hand(), []) is None


def test_scale_detections():
    d = FrameDetections(4, (_hand(),), (OBJ_NEAR,))
    s = scale_detections(d, 2.0, 0.5)
    assert s.hands[0].box == (80.0, 20.0, 160.0, 40.0) and s.hands[0].offset == (120.0, 30.0)
    assert s.objects[0].box == (200.0, 50.0, 280.0, 70.0) and s.frame == 4
    # Association is invariant to scaling both hand and objects the same way.
    assert hand_object(s.hands[0], s.objects) == s.objects[0]


def test_jsonl_round_trip_and_rescale(tmp_path):
    frames = [FrameDetections(k, (_hand(),), (OBJ_NEAR, OBJ_FAR)) for k in (3, 1, 2)]
    path = tmp_path / "v.jsonl"
    write_detections_jsonl(path, frames)
    got = read_detections_jsonl(path, 456, 256)
    assert sorted(got) == [1, 2, 3] and got[3] == frames[0]
    big = read_detections_jsonl(path, 456, 256, target_size=(912, 512))
    assert big[1] == scale_detections(frames[1], 2.0, 2.0)
    named = {
        "frame": 9,
        "hands": [{"box": [1, 2, 3, 4], "score": 0.5, "state": "portable_object", "side": "LEFT"}],
        "objects": [],
    }
    path.write_text(json.dumps(named) + "\n")
    h = read_detections_jsonl(path, 10, 10)[9].hands[0]
    assert (h.state, h.side, h.offset) == (HandState.PORTABLE_OBJECT, HandSide.LEFT, (0.0, 0.0))


@pytest.mark.parametrize(
    "bad",
    [
        "not json",
        '{"hands": []}',
        '{"frame": 1, "hands": [{"box": [1, 2, 3], "score": 0.5}]}',
        '{"frame": 1, "objects": [{"box": [1, 2, 3, 4]}]}',
        '{"frame": 1, "hands": [{"box": [1, 2, 3, 4], "score": 0.5, "state": 9}]}',
        '{"frame": 1, "objects": [{"box": [1, 2, 3, NaN], "score": 1}]}',
        '{"frame": 1}',  # duplicate of line 1
    ],
)
def test_jsonl_errors_name_file_and_line(tmp_path, bad):
    path = tmp_path / "v.jsonl"
    path.write_text('{"frame": 1}\n\n' + bad + "\n")
    with pytest.raises(InputError) as e:
        read_detections_jsonl(path, 456, 256)
    assert e.value.path == str(path) and e.value.line == 3


def test_from_100doh():
    hand = np.array([[10, 20, 50, 80, 0.97, 3, 0.004, 0.06, -0.08, 1]], dtype=np.float32)
    obj = np.array([[60, 10, 120, 40, 0.9]], dtype=np.float32)
    d = from_100doh(hand, obj, frame=7)
    h = d.hands[0]
    assert d.frame == 7 and (h.state, h.side) == (HandState.PORTABLE_OBJECT, HandSide.RIGHT)
    np.testing.assert_allclose(h.offset, (0.004 * 10000 * 0.06, 0.004 * 10000 * -0.08), rtol=1e-5)
    np.testing.assert_allclose(h.box, (10, 20, 50, 80))
    assert all(isinstance(v, float) for v in h.box)
    assert hand_object(h, d.objects) is d.objects[0]
    assert from_100doh(None, None, frame=1) == FrameDetections(1)
