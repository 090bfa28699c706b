"""EPIC-KITCHENS-100 official 100DOH hand-object detections (``hand-objects/PXX/PXX_YY.pkl``).

A file is a pickle (protocol 2) of a list of bytes; item i is frame i+1, a ``model.detections``
protobuf ``Detections`` message with coordinates normalised by the frame the detector ran on
(456x256). The release was extracted with thresholds hand 0.1 / object 0.01, so low-score
detections are in the files; 0.5 / 0.5 is the suggested working threshold (our defaults).
Known bad files in the release: P01_109 and P27_103 (a warning is logged when one is opened).

This module is the one place normalised coordinates become pixels.
"""

from __future__ import annotations

import io
import logging
import math
import pickle
from functools import cache
from pathlib import Path

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.message import DecodeError

from egomine.errors import InputError
from egomine.fileio import atomic_write
from egomine.io.detections import threshold_detections
from egomine.types import (
    HAND_SIDES,
    HAND_STATES,
    FrameDetections,
    HandDetection,
    HandSide,
    HandState,
    ObjectDetection,
)

log = logging.getLogger(__name__)

KNOWN_BAD_VIDEOS = frozenset({"P01_109", "P27_103"})
RELEASE_THRESHOLDS = {"hand": 0.1, "object": 0.01}

_F = descriptor_pb2.FieldDescriptorProto


def _add_message(
    fp: descriptor_pb2.FileDescriptorProto, name: str, fields: list[tuple]
) -> descriptor_pb2.DescriptorProto:
    msg = fp.message_type.add(name=name)
    for fname, number, ftype, type_name, repeated in fields:
        f = msg.field.add(
            name=fname, number=number, type=ftype, label=_F.LABEL_REPEATED if repeated else _F.LABEL_OPTIONAL
        )
        if type_name:
            f.type_name = type_name
    return msg


@cache
def _classes() -> dict[str, type]:
    """Message classes of the ``model.detections`` schema, built at run time (no generated code)."""
    fp = descriptor_pb2.FileDescriptorProto(
        name="egomine_hoa_detections.proto", package="model.detections", syntax="proto3"
    )
    flt, enum, msg, s, i32 = _F.TYPE_FLOAT, _F.TYPE_ENUM, _F.TYPE_MESSAGE, _F.TYPE_STRING, _F.TYPE_INT32
    p = ".model.detections."
    _add_message(fp, "FloatVector", [("x", 1, flt, None, False), ("y", 2, flt, None, False)])
    _add_message(
        fp,
        "BBox",
        [
            ("left", 1, flt, None, False),
            ("top", 2, flt, None, False),
            ("right", 3, flt, None, False),
            ("bottom", 4, flt, None, False),
        ],
    )
    hand = _add_message(
        fp,
        "HandDetection",
        [
            ("bbox", 1, msg, p + "BBox", False),
            ("score", 2, flt, None, False),
            ("state", 3, enum, p + "HandDetection.HandState", False),
            ("object_offset", 4, msg, p + "FloatVector", False),
            ("side", 5, enum, p + "HandDetection.HandSide", False),
        ],
    )
    for enum_cls in (HandState, HandSide):
        e = hand.enum_type.add(name=enum_cls.__name__)
        for member in enum_cls:
            e.value.add(name=member.name, number=int(member))
    _add_message(fp, "ObjectDetection", [("bbox", 1, msg, p + "BBox", False), ("score", 2, flt, None, False)])
    _add_message(
        fp,
        "Detections",
        [
            ("video_id", 1, s, None, False),
            ("frame_number", 2, i32, None, False),
            ("hands", 3, msg, p + "HandDetection", True),
            ("objects", 4, msg, p + "ObjectDetection", True),
        ],
    )
    pool = descriptor_pool.DescriptorPool()
    pool.Add(fp)
    names = ("FloatVector", "BBox", "HandDetection", "ObjectDetection", "Detections")
    return {
        n: message_factory.GetMessageClass(pool.FindMessageTypeByName(f"model.detections.{n}")) for n in names
    }


def detections_message_class() -> type:
    """The protobuf class of one frame's ``model.detections.Detections`` message."""
    return _classes()["Detections"]


def _clip01(v: float) -> float:
    return min(1.0, max(0.0, v))


def encode_frame(
    video_id: str, frame_number: int, detections: FrameDetections, width: int, height: int
) -> bytes:
    """Serialise pixel detections of a ``width`` x ``height`` frame as a normalised Detections message."""
    msg = detections_message_class()(video_id=video_id, frame_number=frame_number)
    for h in detections.hands:
        m = msg.hands.add(score=h.score, state=int(h.state), side=int(h.side))
        m.bbox.left, m.bbox.top = _clip01(h.box[0] / width), _clip01(h.box[1] / height)
        m.bbox.right, m.bbox.bottom = _clip01(h.box[2] / width), _clip01(h.box[3] / height)
        m.object_offset.x, m.object_offset.y = h.offset[0] / width, h.offset[1] / height
    for o in detections.objects:
        m = msg.objects.add(score=o.score)
        m.bbox.left, m.bbox.top = _clip01(o.box[0] / width), _clip01(o.box[1] / height)
        m.bbox.right, m.bbox.bottom = _clip01(o.box[2] / width), _clip01(o.box[3] / height)
    return msg.SerializeToString()


def _check_finite(kind: str, j: int, d, path: str | Path, index: int | None, video_id: str) -> None:
    """Raise naming the detection if one of its values is not finite (else return: the sum overflowed)."""
    b = d.bbox
    values = [b.left, b.top, b.right, b.bottom, d.score]
    if kind == "hand":
        values += [d.object_offset.x, d.object_offset.y]
    if all(math.isfinite(v) for v in values):
        return
    where = f"item {index} (frame {index + 1})" if index is not None else "detections"
    video = f" of video {video_id or Path(path).stem}" if str(path) != "<bytes>" or video_id else ""
    raise InputError(path, f"{where}{video}: {kind} {j} has a non-finite coordinate or score "
                     f"(box {b.left}, {b.top}, {b.right}, {b.bottom}, score {d.score})")


def decode_frame(
    data: bytes, width: int, height: int, *, path: str | Path = "<bytes>", index: int | None = None
) -> FrameDetections:
    """Parse one Detections message into pixels of a ``width`` x ``height`` frame.

    Pixel x = normalised x * width (and y * height): the release normalised by dividing pixel
    coordinates by the detector's frame size, so this is its exact inverse at any resolution.
    """
    msg = detections_message_class()()
    try:
        msg.ParseFromString(bytes(data))
    except (DecodeError, TypeError, ValueError) as e:
        where = f"item {index}" if index is not None else "data"
        raise InputError(path, f"{where} is not a hand-object Detections protobuf: {e}") from e

    def box(b) -> tuple[float, float, float, float]:
        return (b.left * width, b.top * height, b.right * width, b.bottom * height)

    # One sum per detection: it is finite exactly when every value is (NaN and inf propagate; an
    # overflow of finite values only sends it to the per-value check, which then passes).
    for kind, group in (("hand", msg.hands), ("object", msg.objects)):
        for j, d in enumerate(group):
            b = d.bbox
            total = b.left + b.top + b.right + b.bottom + d.score
            if kind == "hand":
                total += d.object_offset.x + d.object_offset.y
            if not math.isfinite(total):
                _check_finite(kind, j, d, path, index, msg.video_id)

    try:
        hands = tuple(
            HandDetection(
                box=box(h.bbox),
                score=h.score,
                state=HAND_STATES[h.state],
                side=HAND_SIDES[h.side],
                offset=(h.object_offset.x * width, h.object_offset.y * height),
            )
            for h in msg.hands
        )
    except KeyError:  # proto3 enums are open: an unknown state/side means a corrupt item
        for h in msg.hands:  # the enum constructors word which value is wrong
            try:
                HandState(h.state), HandSide(h.side)
            except ValueError as e:
                raise InputError(path, f"item {index}: {e}") from e
        raise
    objects = tuple(ObjectDetection(box=box(o.bbox), score=o.score) for o in msg.objects)
    frame = msg.frame_number if msg.frame_number else (index + 1 if index is not None else 0)
    return FrameDetections(frame=frame, hands=hands, objects=objects)


def _latin1_bytes(text: str, encoding: str = "latin1") -> bytes:
    if not isinstance(text, str) or encoding not in ("latin1", "latin-1"):
        raise pickle.UnpicklingError(f"_codecs.encode({type(text).__name__}, {encoding!r}) refused")
    return text.encode("latin1")


def _empty_bytes(*args: object) -> bytes:
    if args:
        raise pickle.UnpicklingError("bytes(...) with arguments refused")
    return b""


class RestrictedUnpickler(pickle.Unpickler):
    """Unpickler that refuses every global: only plain containers, bytes, str and numbers load.

    Exceptions: protocol 2 (the release's) stores Python 3 bytes as ``_codecs.encode(s, 'latin1')``
    and ``b""`` as ``bytes()``; these resolve to checked stand-ins that build bytes and nothing else.
    """

    def find_class(self, module: str, name: str):
        if (module, name) == ("_codecs", "encode"):
            return _latin1_bytes
        if (module, name) in (("__builtin__", "bytes"), ("builtins", "bytes")):
            return _empty_bytes  # protocol 2 writes b"" as bytes()
        raise pickle.UnpicklingError(f"global {module}.{name} refused")


def load_hoa_pickle(path: Path) -> list[bytes]:
    """Load a HOA pickle that must be a list of bytes; anything else is an InputError naming the file."""
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise InputError(path, f"cannot read hand-object detections: {e}") from e
    try:
        value = RestrictedUnpickler(io.BytesIO(data), encoding="bytes").load()  # py2 str -> bytes
    except Exception as e:  # noqa: BLE001 - any unpickling failure is bad input, never a crash
        raise InputError(path, f"not a hand-object detections pickle ({type(e).__name__}: {e})") from e
    if not isinstance(value, list):
        raise InputError(path, f"expected a pickled list of bytes, got {type(value).__name__}")
    for i, item in enumerate(value):
        if not isinstance(item, bytes):
            raise InputError(path, f"item {i} is {type(item).__name__}, expected bytes")
    return value


def write_hoa_pickle(path: Path, frames: list[bytes]) -> None:
    """Write a HOA detections file (pickle protocol 2 of a list of bytes), atomically."""
    atomic_write(path, pickle.dumps([bytes(f) for f in frames], protocol=2))


class HOADetections:
    """One video's HOA detections in pixels of a ``width`` x ``height`` frame, decoded on each ``get``."""

    def __init__(
        self, path: Path, width: int, height: int, hand_threshold: float = 0.5, object_threshold: float = 0.5
    ):
        self.path = Path(path)
        self.width, self.height = width, height
        self.hand_threshold, self.object_threshold = hand_threshold, object_threshold
        if self.path.stem in KNOWN_BAD_VIDEOS:
            log.warning(
                "%s: %s is a known bad file in the EPIC-KITCHENS-100 hand-object release; "
                "its detections may be wrong or misaligned",
                self.path,
                self.path.stem,
            )
        self._items = load_hoa_pickle(self.path)

    def __len__(self) -> int:
        return len(self._items)

    def get(self, frame_number: int) -> FrameDetections:
        """Detections of 1-based ``frame_number`` above the thresholds; empty outside the file."""
        if not 1 <= frame_number <= len(self._items):
            return FrameDetections(frame=frame_number)
        # No cache: decoding a frame takes tens of microseconds, and a cache would grow to the video.
        d = decode_frame(
            self._items[frame_number - 1], self.width, self.height, path=self.path, index=frame_number - 1
        )
        # Item order, not the message's frame_number field, defines the frame (item i is frame i+1).
        d = FrameDetections(frame_number, d.hands, d.objects)
        return threshold_detections(d, self.hand_threshold, self.object_threshold)
