from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from egomine.errors import InputError
from egomine.fileio import sha256_hex
from egomine.shards import make_label_map, read_shard, write_shards
from egomine.shards.mcap_io import CompressedImage
from tests.shards.helpers import make_samples, tool_arrays


def test_round_trip_gives_back_identical_bytes_and_meta(tmp_path: Path) -> None:
    samples = make_samples(7)
    infos = write_shards(samples, tmp_path, samples_per_shard=3)
    assert [len(i.sample_ids) for i in infos] == [3, 3, 1]
    back = [s for info in infos for s in read_shard(info.path)]
    assert [s.sample_id for s in back] == [s.sample_id for s in samples]
    for a, b in zip(samples, back, strict=True):
        assert b.meta == a.meta
        assert b.image_jpeg == a.image_jpeg and b.label_png == a.label_png
        assert b.depth_png == a.depth_png and b.attachments == a.attachments
    assert any(s.depth_png is None for s in back) and any(not s.attachments for s in back)
    assert {s.shard for s in back} == {i.sha256 for i in infos}


def test_shards_are_content_addressed_and_deterministic(tmp_path: Path) -> None:
    a = write_shards(make_samples(5), tmp_path / "a", samples_per_shard=2)
    b = write_shards(make_samples(5), tmp_path / "b", samples_per_shard=2)
    assert [i.path.name for i in a] == [i.path.name for i in b]
    for info in a:
        assert info.path.name == f"{sha256_hex(info.path.read_bytes())}.mcap"
    # rewriting into the same folder is harmless and gives the same files
    again = write_shards(make_samples(5), tmp_path / "a", samples_per_shard=2)
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == sorted(i.path.name for i in again)


def test_no_wall_clock_and_images_are_foxglove_compressed_images(tmp_path: Path) -> None:
    (info,) = write_shards(make_samples(3), tmp_path)
    with open(info.path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        schemas = {s.name: s.encoding for s in summary.schemas.values()}
        assert schemas == {"egomine.SampleMeta": "jsonschema", "foxglove.CompressedImage": "protobuf"}
        assert {c.topic for c in summary.channels.values()} >= {"/sample/meta", "/sample/image", "/sample/label"}
        for _, channel, msg in reader.iter_messages():
            assert msg.log_time == msg.publish_time < 3
            if channel.message_encoding == "protobuf":
                assert CompressedImage.FromString(msg.data).format in ("jpeg", "png")


@pytest.mark.parametrize("cut", ["half", "tail"])
def test_damaged_shard_is_an_input_error_naming_the_file(tmp_path: Path, cut: str) -> None:
    (info,) = write_shards(make_samples(4), tmp_path)
    data = info.path.read_bytes()
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(data[: len(data) // 2] if cut == "half" else data[:-40])
    with pytest.raises(InputError) as err:
        list(read_shard(bad))
    assert "bad.mcap" in str(err.value)


def test_bad_inputs_are_refused(tmp_path: Path) -> None:
    s = make_samples(1)[0]
    with pytest.raises(ValueError, match="duplicate"):
        write_shards([s, s], tmp_path)
    s.attachments["Bad Name"] = s.image_jpeg
    with pytest.raises(ValueError, match="attachment name"):
        write_shards([s], tmp_path)
    with pytest.raises(ValueError, match="shape"):
        make_label_map((4, 4), [np.ones((3, 3), bool)])


def test_label_map_later_mask_wins_and_values_name_affordances() -> None:
    _, (handle, blade), _ = tool_arrays(0)
    label = make_label_map(handle.shape, [handle, blade])
    assert set(np.unique(label)) == {0, 1, 2}
    assert (label == 1).sum() == handle.sum() and (label == 2).sum() == blade.sum()
    overlap = make_label_map((2, 2), [np.ones((2, 2), bool), np.eye(2, dtype=bool)])
    assert overlap.tolist() == [[2, 1], [1, 2]]


def _rerun_cli() -> str | None:
    beside = Path(sys.executable).parent / "rerun"  # the venv's CLI even when the venv is not activated
    return str(beside) if beside.exists() else shutil.which("rerun")


@pytest.mark.skipif(_rerun_cli() is None, reason="rerun CLI not installed")
def test_rerun_mcap_reader_shows_images(tmp_path: Path) -> None:
    from rerun.chunk import RrdReader

    (info,) = write_shards(make_samples(3), tmp_path)
    rrd = tmp_path / "shard.rrd"
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    subprocess.run([_rerun_cli(), "mcap", "convert", str(info.path), "-o", str(rrd)],
                   check=True, capture_output=True, env=env, timeout=120)
    images: dict[str, int] = {}
    for chunk in RrdReader(rrd).stream().to_chunks():
        cols = chunk.to_record_batch().schema.names
        if any("EncodedImage:blob" in c for c in cols):
            images[chunk.entity_path] = images.get(chunk.entity_path, 0) + chunk.num_rows
    assert images.get("/sample/image") == 3 and images.get("/sample/label") == 3
    assert "/sample/depth" in images and "/sample/contact_jpeg" in images


@pytest.mark.parametrize("damage", ["garbage", "truncated", "empty"])
def test_an_existing_damaged_shard_is_rewritten_not_trusted_by_its_name(tmp_path: Path, damage: str) -> None:
    from egomine.shards.index import damaged_shards, write_indexed_shards

    index = write_indexed_shards(make_samples(4), tmp_path, samples_per_shard=2)
    path = tmp_path / index.shards[0].name
    good = path.read_bytes()
    path.write_bytes({"garbage": b"x" * len(good), "truncated": good[:100], "empty": b""}[damage])
    assert [name for name, _ in damaged_shards(tmp_path / "index.json")] == [path.name]
    write_indexed_shards(make_samples(4), tmp_path, samples_per_shard=2)
    assert path.read_bytes() == good and damaged_shards(tmp_path / "index.json") == []


def test_a_shard_that_reads_back_wrong_after_writing_is_an_error(tmp_path: Path, monkeypatch) -> None:
    from egomine.errors import StoreError
    from egomine.shards import mcap_io

    real = mcap_io.atomic_write

    def lossy(path, data, **kw):
        return real(path, data[:-1] + bytes([data[-1] ^ 1]), **kw)  # a disk that flips a bit

    monkeypatch.setattr(mcap_io, "atomic_write", lossy)
    with pytest.raises(StoreError, match="read back corrupt"):
        write_shards(make_samples(2), tmp_path)
