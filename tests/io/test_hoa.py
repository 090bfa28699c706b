from __future__ import annotations

import logging
import os
import pickle
import re

import numpy as np
import pytest

from egomine.errors import InputError
from egomine.io.detections import hand_object
from egomine.io.hoa import (
    HOADetections,
    decode_frame,
    detections_message_class,
    encode_frame,
    load_hoa_pickle,
    write_hoa_pickle,
)
from egomine.types import FrameDetections, HandDetection, HandSide, HandState, ObjectDetection

SCALE4 = np.array([1920 / 456, 1080 / 256, 1920 / 456, 1080 / 256])


def _frame(k: int, rng: np.random.Generator, w: int = 456, h: int = 256) -> FrameDetections:
    def box():
        x1, y1 = rng.uniform(0, w - 20), rng.uniform(0, h - 20)
        return (x1, y1, rng.uniform(x1 + 1, w), rng.uniform(y1 + 1, h))

    hands = tuple(
        HandDetection(
            box(),
            float(rng.uniform(0.05, 1)),
            HandState(int(rng.integers(5))),
            HandSide(int(rng.integers(2))),
            tuple(rng.uniform(-100, 100, 2)),
        )
        for _ in range(rng.integers(0, 3))
    )
    objects = tuple(ObjectDetection(box(), float(rng.uniform(0.01, 1))) for _ in range(rng.integers(0, 4)))
    return FrameDetections(k, hands, objects)


def _close(a: FrameDetections, b: FrameDetections, tol: float) -> None:
    assert a.frame == b.frame and len(a.hands) == len(b.hands) and len(a.objects) == len(b.objects)
    for ha, hb in zip(a.hands, b.hands, strict=True):
        assert (ha.state, ha.side) == (hb.state, hb.side)
        np.testing.assert_allclose(
            ha.box + ha.offset + (ha.score,), hb.box + hb.offset + (hb.score,), atol=tol
        )
    for oa, ob in zip(a.objects, b.objects, strict=True):
        np.testing.assert_allclose(oa.box + (oa.score,), ob.box + (ob.score,), atol=tol)


def test_encode_decode_round_trip_and_scaling():
    rng = np.random.default_rng(0)
    for k in range(1, 40):
        d = _frame(k, rng)
        data = encode_frame("P01_01", k, d, 456, 256)
        _close(decode_frame(data, 456, 256), d, tol=1e-3)  # float32 normalised: ~1e-5 of the size
        big = decode_frame(data, 1920, 1080)
        for a, b in zip(big.hands, d.hands, strict=True):
            np.testing.assert_allclose(a.box, np.array(b.box) * SCALE4, atol=5e-3)
            np.testing.assert_allclose(a.offset, np.array(b.offset) * SCALE4[:2], atol=5e-3)


def test_encode_clips_boxes_to_the_frame():
    d = FrameDetections(3, objects=(ObjectDetection((-10.0, -5.0, 500.0, 300.0), 0.9),))
    assert decode_frame(encode_frame("P01_01", 3, d, 456, 256), 456, 256).objects[0].box == (
        0.0,
        0.0,
        456.0,
        256.0,
    )


def _real_record(text: str):
    msg = detections_message_class()()
    msg.video_id = re.search(r"video_id='(\w+)'", text)[1]
    msg.frame_number = int(re.search(r"frame_number=(\d+)", text)[1])
    boxes = re.findall(
        r"BBox\(top_left_x=([\d.]+), top=([\d.]+), right=([\d.]+), bottom=([\d.]+)\), score=([\d.]+)", text
    )
    hands = re.findall(
        r"HandState\.\w+: (\d)>, side=<HandSide\.\w+: (\d)>, object_offset=FloatVector\(x=([-\d.e]+), "
        r"y=([-\d.e]+)\)",
        text,
    )
    objects, hand_boxes = boxes[: len(boxes) - len(hands)], boxes[len(boxes) - len(hands) :]
    for b in objects:
        o = msg.objects.add(score=float(b[4]))
        o.bbox.left, o.bbox.top, o.bbox.right, o.bbox.bottom = map(float, b[:4])
    for b, (state, side, dx, dy) in zip(hand_boxes, hands, strict=True):
        h = msg.hands.add(score=float(b[4]), state=int(state), side=int(side))
        h.bbox.left, h.bbox.top, h.bbox.right, h.bbox.bottom = map(float, b[:4])
        h.object_offset.x, h.object_offset.y = float(dx), float(dy)
    return msg


def test_real_record_decodes_to_detector_pixels(formats):
    text = (formats / "epic100_hoa_FrameDetections_repr_P01_09_frame13404.txt").read_text()
    msg = _real_record(text)
    d = decode_frame(msg.SerializeToString(), 456, 256)
    assert d.frame == 13404 and len(d.objects) == 2 and len(d.hands) == 2
    # The detector ran on 456x256 frames: decoded boxes land on whole pixels there.
    for box in [h.box for h in d.hands] + [o.box for o in d.objects]:
        np.testing.assert_allclose(box, np.round(box), atol=2e-3)
    left, right = d.hands
    assert (left.side, right.side) == (HandSide.LEFT, HandSide.RIGHT)
    assert left.state == right.state == HandState.PORTABLE_OBJECT
    np.testing.assert_allclose(left.box, (180, 109, 225, 195), atol=2e-3)
    # The left hand's offset points at the large object (the board), the right hand's at the small one.
    assert hand_object(left, d.objects) is d.objects[0]
    assert hand_object(right, d.objects) is d.objects[1]
    full = decode_frame(msg.SerializeToString(), 1920, 1080)
    np.testing.assert_allclose(full.hands[0].box, np.array(left.box) * SCALE4, rtol=1e-6)


class _Evil:
    def __reduce__(self):
        return (os.system, ("touch PWNED_MARKER",))


@pytest.mark.parametrize(
    "payload",
    [
        pickle.dumps([b"ok", _Evil()], protocol=2),
        pickle.dumps(_Evil()),
        pickle.dumps([1, 2, 3]),
        pickle.dumps({"a": b"x"}),
        pickle.dumps([b"a", [b"b"]]),
        pickle.dumps([b"a" * 100, b"b" * 100], protocol=2)[:-30],
        b"",
        b"not a pickle at all",
    ],
)
def test_hostile_or_broken_pickles_raise_input_error(tmp_path, payload, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "P01_01.pkl"
    path.write_bytes(payload)
    with pytest.raises(InputError) as e:
        load_hoa_pickle(path)
    assert e.value.path == str(path)
    assert not (tmp_path / "PWNED_MARKER").exists()


def test_hoa_detections_file(tmp_path, caplog):
    rng = np.random.default_rng(1)
    frames = [_frame(k, rng) for k in range(1, 21)]
    path = tmp_path / "P01" / "P01_01.pkl"
    write_hoa_pickle(path, [encode_frame("P01_01", f.frame, f, 456, 256) for f in frames])
    assert pickle.loads(path.read_bytes())[0] == encode_frame("P01_01", 1, frames[0], 456, 256)
    src = HOADetections(path, 456, 256, hand_threshold=0.5, object_threshold=0.3)
    assert len(src) == 20
    for f in frames:
        got = src.get(f.frame)
        assert got.frame == f.frame
        assert len(got.hands) == sum(h.score >= 0.5 for h in f.hands)
        assert len(got.objects) == sum(o.score >= 0.3 for o in f.objects)
    assert src.get(0) == FrameDetections(0) and src.get(21) == FrameDetections(21)
    caplog.set_level(logging.WARNING)
    bad = tmp_path / "P01_109.pkl"
    write_hoa_pickle(bad, [b"\xff\xff\xff\xff"])
    src = HOADetections(bad, 456, 256)
    assert "known bad" in caplog.text
    with pytest.raises(InputError) as e:
        src.get(1)
    assert e.value.path == str(bad) and "item 0" in str(e.value)


def test_codecs_encode_is_only_a_latin1_bytes_builder(tmp_path):
    # Protocol-2 bytes go through _codecs.encode; any other use of it is refused.
    class Rot:
        def __reduce__(self):
            import _codecs

            return (_codecs.encode, ("abc", "rot13"))

    path = tmp_path / "x.pkl"
    path.write_bytes(pickle.dumps([Rot()], protocol=2))
    with pytest.raises(InputError):
        load_hoa_pickle(path)
    path.write_bytes(pickle.dumps([b"\x00\xff", b""], protocol=2))
    assert load_hoa_pickle(path) == [b"\x00\xff", b""]
