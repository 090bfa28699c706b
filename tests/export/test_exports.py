from __future__ import annotations

import json
from pathlib import Path

import pytest

from egomine.errors import EgomineError
from egomine.export import export_gat, export_locate, export_ooal, make_split
from egomine.export.split import split_from_json
from egomine.shards import Sample, read_shard, write_shards
from tests.shards.helpers import make_sample, make_samples

PROV = {"review": {"rejected": ["s999"]}, "filters": {"min_quality": 0.0}}


@pytest.fixture(scope="module")
def sharded(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[Sample], set[str]]:
    """Samples as read back from shards (so they carry their shard hash)."""
    infos = write_shards(make_samples(12), tmp_path_factory.mktemp("shards"), samples_per_shard=5)
    return [s for i in infos for s in read_shard(i.path)], {i.sha256 for i in infos}


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_exports_are_deterministic_whatever_the_order(tmp_path: Path, sharded: tuple[list[Sample], set[str]]) -> None:
    samples, shards = sharded
    for fn in (export_gat, export_ooal, export_locate):
        a, b = tmp_path / f"{fn.__name__}-a", tmp_path / f"{fn.__name__}-b"
        fn(samples, a, provenance=PROV)
        fn(list(reversed(samples)), b, provenance=PROV)
        ta = _tree(a)
        assert len(ta) > 3 and ta == _tree(b)
        doc = json.loads((a / "export.json").read_text())
        assert doc["provenance"] == PROV and set(doc["source_shards"]) <= shards and doc["split"]["by"] == "video"


def test_refuses_a_different_export_and_overwrites_on_request(tmp_path: Path, sharded: tuple[list[Sample], set[str]]) -> None:
    samples, _ = sharded
    out = tmp_path / "gat"
    export_gat(samples, out, provenance=PROV)
    before = _tree(out)
    again = export_gat(samples, out, provenance=PROV)
    assert again.unchanged and _tree(out) == before
    with pytest.raises(EgomineError, match="different export"):
        export_gat(samples[:4], out, provenance=PROV)
    with pytest.raises(EgomineError, match="different export"):
        export_ooal(samples, out, provenance=PROV)
    assert _tree(out) == before  # a refused export leaves the old one untouched
    replaced = export_gat(samples[:4], out, provenance={"other": 1}, overwrite=True)
    doc = json.loads((out / "export.json").read_text())
    assert not replaced.unchanged and len(doc["sample_ids"]) == 3  # s001 has no depth, which GAT needs
    assert doc["skipped"] == {"s001": "no depth"}
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    with pytest.raises(EgomineError, match="not empty"):
        export_gat(samples, foreign, provenance=PROV, overwrite=True)
    assert (foreign / "notes.txt").read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gat", "mine"]  # no staging folders left


def test_unknown_affordance_is_a_clear_error(tmp_path: Path) -> None:
    s = make_sample(0)
    s.meta["affordances"] = ["grasp", "juggle"]
    with pytest.raises(EgomineError, match="juggle"):
        export_gat([s], tmp_path / "g", provenance=PROV, split=make_split([s.meta], "video", 1.0))
    assert not (tmp_path / "g").exists() and not list(tmp_path.iterdir())


def test_ooal_one_shot_is_the_best_train_image_per_noun(tmp_path: Path) -> None:
    samples = [make_sample(k, noun="knife", quality=q) for k, q in ((1, 0.5), (2, 0.9), (3, 0.9), (4, 0.99))]
    samples[3].meta["video_id"] = "P09_09"  # the best one is a test video's
    split = make_split([s.meta for s in samples], "video", 0.25)
    assert split.test_ids == {samples[3].sample_id}
    export_ooal(samples, tmp_path / "o", provenance=PROV, split=split)
    doc = json.loads((tmp_path / "o" / "export.json").read_text())
    assert doc["objects"] == {"knife": samples[1].sample_id}  # highest train quality, ties by id
    assert (tmp_path / "o" / "one-shot-seen" / "knife.jpg").read_bytes() == samples[1].image_jpeg


def test_split_is_group_disjoint_order_free_and_round_trips() -> None:
    metas = [{"sample_id": f"s{k}", "video_id": f"V{k % 4}", "noun": ("knife", "cup", "fork")[k % 3]}
             for k in range(24)]
    for by, key in (("video", "video_id"), ("object", "noun")):
        a = make_split(metas, by, 0.3, seed=1)
        assert a == make_split(list(reversed(metas)), by, 0.3, seed=1)
        assert a.test_ids and a.train_ids and not a.test_ids & a.train_ids
        assert a.test_ids | a.train_ids == {m["sample_id"] for m in metas}
        test_groups = {m[key] for m in metas if m["sample_id"] in a.test_ids}
        assert not test_groups & {m[key] for m in metas if m["sample_id"] in a.train_ids}
        assert split_from_json(json.loads(json.dumps(a.to_json())), "x") == a
    assert not make_split(metas, "video", 0.0).test_ids
    assert make_split(metas[:1], "video", 0.5).test_ids == {"s0"}  # one group: it is the test
    with pytest.raises(EgomineError, match="split by"):
        make_split(metas, "kitchen", 0.2)
    with pytest.raises(EgomineError, match="video_id"):
        make_split([{"sample_id": "x"}], "video", 0.2)
