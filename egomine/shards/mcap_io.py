"""Content-addressed MCAP shards of samples (DESIGN.md "Shards").

Layout of one shard (zstd chunks, profile "", library ``egomine-shards/1``):

- ``/sample/meta``: the sample's metadata, JSON (schema encoding ``jsonschema``);
- ``/sample/image`` (JPEG crop), ``/sample/label`` (8-bit PNG label map), ``/sample/depth``
  (16-bit PNG, optional) and ``/sample/<attachment>`` (e.g. ``/sample/contact_jpeg``): each a
  ``foxglove.CompressedImage`` in protobuf encoding, which both Foxglove and rerun
  (``rerun mcap convert``, its "foxglove" decoder) show as images.

Every message of sample *i* of a shard has log_time = publish_time = sequence = *i*, and the meta
message comes first, so no wall-clock time enters a shard and the same samples give the same
bytes. The file is named ``<sha256 of its bytes>.mcap``.
"""

from __future__ import annotations

import io
import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory, timestamp_pb2
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from egomine.errors import InputError, StoreError
from egomine.fileio import atomic_write, canonical_json, sha256_hex
from egomine.shards.sample import Sample, image_format, load_meta, meta_json

LIBRARY = "egomine-shards/1"
META_TOPIC = "/sample/meta"
IMAGE_TOPICS = {"image": "/sample/image", "label": "/sample/label", "depth": "/sample/depth"}
ATTACHMENT_PREFIX = "/sample/"
_ATTACHMENT_NAME = re.compile(r"^[a-z][a-z0-9_]{0,63}$")
META_SCHEMA = {
    "title": "egomine.SampleMeta",
    "type": "object",
    "required": ["sample_id", "noun", "affordances"],
    "properties": {
        "sample_id": {"type": "string"},
        "noun": {"type": "string"},
        "affordances": {"type": "array", "items": {"type": "string"},
                        "description": "label value i+1 is affordances[i]; 0 is background"},
        "video_id": {"type": "string"},
        "frames": {"type": "object"},
        "points": {"type": "object"},
        "boxes": {"type": "object"},
        "crop_box": {"type": "array", "items": {"type": "number"}, "description": "x1,y1,x2,y2 source pixels"},
        "quality": {"type": "number", "minimum": 0, "maximum": 1},
        "scores": {"type": "object"},
        "stage_keys": {"type": "object"},
    },
}


def _compressed_image_schema() -> tuple[bytes, Any]:
    """foxglove.CompressedImage (field numbers as in foxglove's schemas) and its message class.

    Built here rather than imported so shards need only ``protobuf``; a private pool avoids
    clashing with a foxglove package that registers the same file in the default pool.
    """
    ts_file = descriptor_pb2.FileDescriptorProto.FromString(timestamp_pb2.DESCRIPTOR.serialized_pb)
    f = descriptor_pb2.FileDescriptorProto(
        name="foxglove/CompressedImage.proto", package="foxglove", syntax="proto3",
        dependency=["google/protobuf/timestamp.proto"],
    )
    m = f.message_type.add(name="CompressedImage")
    fd = descriptor_pb2.FieldDescriptorProto
    for name, number, kind, type_name in (
        ("timestamp", 1, fd.TYPE_MESSAGE, ".google.protobuf.Timestamp"),
        ("frame_id", 4, fd.TYPE_STRING, None),
        ("data", 2, fd.TYPE_BYTES, None),
        ("format", 3, fd.TYPE_STRING, None),
    ):
        field = m.field.add(name=name, number=number, type=kind, label=fd.LABEL_OPTIONAL)
        if type_name:
            field.type_name = type_name
    pool = descriptor_pool.DescriptorPool()
    pool.Add(ts_file)
    pool.Add(f)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName("foxglove.CompressedImage"))
    schema = descriptor_pb2.FileDescriptorSet(file=[ts_file, f]).SerializeToString(deterministic=True)
    return schema, cls


COMPRESSED_IMAGE_SCHEMA, CompressedImage = _compressed_image_schema()


@dataclass(frozen=True)
class ShardInfo:
    path: Path
    sha256: str
    sample_ids: list[str]


def _topic_for(name: str) -> str:
    if name in IMAGE_TOPICS or name == "meta" or not _ATTACHMENT_NAME.match(name):
        raise ValueError(f"attachment name {name!r} must be lower-case [a-z0-9_] and not meta/image/label/depth")
    return ATTACHMENT_PREFIX + name


def encode_shard(samples: list[Sample]) -> bytes:
    """The MCAP bytes of one shard holding ``samples`` in order."""
    buf = io.BytesIO()
    writer = Writer(buf, compression=CompressionType.ZSTD)
    writer.start(profile="", library=LIBRARY)
    meta_schema = writer.register_schema("egomine.SampleMeta", "jsonschema", canonical_json(META_SCHEMA))
    img_schema = writer.register_schema("foxglove.CompressedImage", "protobuf", COMPRESSED_IMAGE_SCHEMA)
    channels = {META_TOPIC: writer.register_channel(META_TOPIC, "json", meta_schema)}
    for t in IMAGE_TOPICS.values():
        channels[t] = writer.register_channel(t, "protobuf", img_schema)
    for i, s in enumerate(samples):
        if s.meta.get("sample_id", s.sample_id) != s.sample_id:
            raise ValueError(f"sample {s.sample_id}: meta sample_id is {s.meta['sample_id']!r}")
        payloads: list[tuple[str, bytes]] = [(IMAGE_TOPICS["image"], s.image_jpeg), (IMAGE_TOPICS["label"], s.label_png)]
        if s.depth_png is not None:
            payloads.append((IMAGE_TOPICS["depth"], s.depth_png))
        for name in sorted(s.attachments):
            payloads.append((_topic_for(name), s.attachments[name]))
        writer.add_message(channels[META_TOPIC], i, meta_json({**s.meta, "sample_id": s.sample_id}, s.sample_id), i, i)
        for topic, data in payloads:
            try:
                fmt = image_format(data)
            except ValueError as exc:
                raise ValueError(f"sample {s.sample_id}: {topic}: {exc}") from exc
            if topic not in channels:
                channels[topic] = writer.register_channel(topic, "protobuf", img_schema)
            msg = CompressedImage(data=data, format=fmt)
            msg.timestamp.nanos = i  # the sample index, like log_time: no wall clock
            writer.add_message(channels[topic], i, msg.SerializeToString(deterministic=True), i, i)
    writer.finish()
    return buf.getvalue()


def write_shards(samples: Iterable[Sample], out_dir: Path, *, samples_per_shard: int = 256) -> list[ShardInfo]:
    """Write samples into ``out_dir/<sha256>.mcap`` shards of ``samples_per_shard`` samples each."""
    if samples_per_shard < 1:
        raise ValueError("samples_per_shard must be at least 1")
    out_dir = Path(out_dir)
    seen: set[str] = set()
    infos: list[ShardInfo] = []
    batch: list[Sample] = []

    def flush() -> None:
        data = encode_shard(batch)
        sha = sha256_hex(data)
        path = out_dir / f"{sha}.mcap"
        # Content-addressed: an existing file is kept only if it holds these bytes; a damaged one
        # is rewritten, and what is written is read back and checked.
        if shard_damage(path, len(data)) is not None:
            atomic_write(path, data)
            why = shard_damage(path, len(data))
            if why is not None:
                raise StoreError(f"{path}: shard read back {why} after writing (a failing disk?)")
        infos.append(ShardInfo(path, sha, [s.sample_id for s in batch]))
        batch.clear()

    for s in samples:
        if s.sample_id in seen:
            raise ValueError(f"duplicate sample id {s.sample_id!r}")
        seen.add(s.sample_id)
        batch.append(s)
        if len(batch) == samples_per_shard:
            flush()
    if batch:
        flush()
    return infos


def shard_damage(path: Path, size: int | None = None) -> str | None:
    """Why the shard file at ``path`` does not hold the bytes its name says (None: it does)."""
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except FileNotFoundError:
        return "missing"
    except OSError as e:
        return f"unreadable ({e.strerror or e})"
    if size is not None and len(data) != size:
        return f"with {len(data)} bytes instead of {size}"
    if sha256_hex(data) != Path(path).stem:
        return "corrupt (content hash mismatch)"
    return None


class ShardReader:
    """An open shard: iterate all samples or fetch sample *i* by its log time (chunk index seek)."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.sha256 = self.path.stem
        try:
            self._fh = open(self.path, "rb")  # noqa: SIM115 - held open for seeks, closed by close()
            self._reader = make_reader(self._fh, validate_crcs=True)
        except OSError as exc:
            raise InputError(self.path, f"cannot open shard: {exc.strerror or exc}") from exc
        except Exception as exc:
            self._fh.close()
            raise InputError(self.path, f"corrupt or truncated shard: {exc}") from exc

    def close(self) -> None:
        self._fh.close()

    def __enter__(self) -> ShardReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __iter__(self) -> Iterator[Sample]:
        return self._samples(None, None)

    def sample_at(self, order: int) -> Sample:
        """The sample with message order (log time) ``order``."""
        for s in self._samples(order, order + 1):
            return s
        raise InputError(self.path, f"no sample at position {order}")

    def _samples(self, start: int | None, end: int | None) -> Iterator[Sample]:
        current: Sample | None = None
        current_time = -1
        try:
            bounds = {} if start is None else {"starting_at": start, "ending_before": end}
            for _schema, channel, msg in self._reader.iter_messages(log_time_order=False, **bounds):
                if channel.topic == META_TOPIC:
                    if current is not None:
                        yield self._finish(current)
                    meta = load_meta(msg.data, f"message at log time {msg.log_time}")
                    current = Sample(meta["sample_id"], meta, b"", b"", shard=self.sha256)
                    current_time = msg.log_time
                    continue
                if current is None or msg.log_time != current_time:
                    raise ValueError(f"{channel.topic} message at log time {msg.log_time} has no metadata")
                data = CompressedImage.FromString(msg.data).data
                if channel.topic == IMAGE_TOPICS["image"]:
                    current.image_jpeg = data
                elif channel.topic == IMAGE_TOPICS["label"]:
                    current.label_png = data
                elif channel.topic == IMAGE_TOPICS["depth"]:
                    current.depth_png = data
                elif channel.topic.startswith(ATTACHMENT_PREFIX):
                    current.attachments[channel.topic[len(ATTACHMENT_PREFIX):]] = data
        except InputError:
            raise
        except Exception as exc:  # mcap, zstd and protobuf raise many types for damaged bytes
            raise InputError(self.path, f"corrupt or truncated shard: {type(exc).__name__}: {exc}") from exc
        if current is not None:
            yield self._finish(current)

    def _finish(self, s: Sample) -> Sample:
        if not s.image_jpeg or not s.label_png:
            raise InputError(self.path, f"sample {s.sample_id} lacks its image or label message")
        return s


def read_shard(path: Path) -> Iterator[Sample]:
    """All samples of one shard, in order; a damaged shard raises InputError naming the file."""
    with ShardReader(path) as reader:
        yield from reader
