"""Engine contracts on a toy pipeline: caching, staleness, golden keys, crash safety, failures."""

from __future__ import annotations

import json

import pytest

from egomine.engine import runner
from egomine.engine.keys import stage_key
from egomine.engine.stage import discover
from egomine.engine.status import pipeline_status
from egomine.engine.store import Store
from egomine.errors import ManifestError
from egomine.fileio import canonical_json
from egomine.manifest import parse_manifest
from tests.engine import toy_stages

SPECS = discover("tests.engine.toy_stages")


def manifest(tmp_path, stages=None):
    data = {"name": "toy", "store": str(tmp_path / "store"),
            "dataset": {"root": str(tmp_path / "data"), "narrations": []}, "stages": stages or {}}
    return parse_manifest(data, tmp_path / "toy.yaml")


def run(m, target="total", **kw):
    toy_stages.CALLS.clear()
    return runner.run_pipeline(m, target, specs=SPECS, progress=False, **kw)


def test_second_run_executes_no_stage_body(tmp_path):
    m = manifest(tmp_path)
    first = run(m)
    assert first.stages["total"].ok == 4 and len(toy_stages.CALLS) == 1 + 4 + 4
    second = run(m)
    assert toy_stages.CALLS == []
    assert second.executed == 0
    assert second.stages["total"].cached == 4 and second.stages["double"].cached == 4


def test_changing_one_param_recomputes_exactly_that_stage_and_downstream(tmp_path):
    run(manifest(tmp_path), ["total", "side"])
    m2 = manifest(tmp_path, {"double": {"factor": 3}})
    before, n = pipeline_status(m2, SPECS)
    assert before["double"].stale == 4 and before["total"].stale == 4
    assert before["side"].ok == 4 and before["items"].ok == 1
    run(m2, ["total", "side"])
    assert sorted({s for s, _ in toy_stages.CALLS}) == ["double", "total"]
    st = Store(m2.store_path)
    key = st.latest_key("total", "it1")
    rec = st.read_record("total", key)
    assert st.get_json(rec.outputs["data"]) == {"value": 3}


def test_golden_key():
    key = stage_key("contact", 1, {"n_keep": 5, "tolerance_s": 0.5}, {"segment": {"name": "classical"}},
                    "P01_01_3", {"item": "ab" * 32, "detect": "cd" * 32})
    assert canonical_json({"b": [1, 2.5], "a": "é"}) == '{"a":"é","b":[1,2.5]}'.encode()
    # Pinned: a change here means every existing store recomputes; bump it only on purpose.
    assert key == "fafb20ed40b0a26c435f4e9dbb00bac906458acfbdabb2935b9e442ed39f5f7a"


def test_crash_between_objects_and_record_leaves_nothing_done(tmp_path, monkeypatch):
    m = manifest(tmp_path)
    real = Store.write_record
    calls = {"n": 0}

    def crash(self, rec):
        if rec.stage == "total":
            calls["n"] += 1
            if calls["n"] == 2:
                raise KeyboardInterrupt  # the process dies after its objects were written
        return real(self, rec)

    monkeypatch.setattr(Store, "write_record", crash)
    with pytest.raises(KeyboardInterrupt):
        run(m)
    monkeypatch.setattr(Store, "write_record", real)
    status, _ = pipeline_status(m, SPECS)
    assert status["total"].ok == 1 and status["total"].missing == 3
    again = run(m)
    assert again.stages["total"].ok == 4 and again.stages["total"].cached == 1
    assert [c for c in toy_stages.CALLS if c[0] == "total"] == [("total", f"it{i}") for i in (1, 2, 3)]


def test_corrupt_record_is_a_miss(tmp_path):
    m = manifest(tmp_path)
    run(m)
    st = Store(m.store_path)
    path = st.record_path("total", st.latest_key("total", "it2"))
    path.write_text("{not json")
    status, _ = pipeline_status(m, SPECS)
    assert status["total"].ok == 3
    run(m)
    assert toy_stages.CALLS == [("total", "it2")]


def test_a_record_with_a_field_from_a_newer_version_is_read_not_recomputed(tmp_path):
    m = manifest(tmp_path)
    run(m)
    st = Store(m.store_path)
    path = st.record_path("total", st.latest_key("total", "it2"))
    path.write_text(json.dumps({**json.loads(path.read_text()), "written_by_a_newer_egomine": {"x": 1}}))
    run(m)
    assert toy_stages.CALLS == []


def test_failures_and_skips_are_data_and_block_downstream(tmp_path):
    m = manifest(tmp_path, {"double": {"skip_value": 1, "fail_value": 2}})
    s = run(m)
    assert s.stages["double"].ok == 2 and s.stages["double"].skipped == 1 and s.stages["double"].failed == 1
    assert s.stages["double"].reasons == {"value_rejected": 1, "exception": 1}
    assert s.stages["total"].ok == 2 and s.stages["total"].reasons == {"upstream_not_ok": 2}
    st = Store(m.store_path)
    rec = st.read_record("double", st.latest_key("double", "it2"))
    assert rec.status == "failed" and "boom" in rec.message
    rec = st.read_record("double", st.latest_key("double", "it1"))
    assert rec.reason == "value_rejected" and rec.numbers == {"value": 1}
    with pytest.raises(runner.RunAborted, match="boom"):
        run(manifest(tmp_path / "ff", {"double": {"fail_value": 2}}), fail_fast=True)


def test_failures_are_retried_by_the_next_run_and_skips_are_not(tmp_path):
    m = manifest(tmp_path, {"double": {"skip_value": 1}})
    toy_stages.BROKEN.add("it2")
    try:
        s = run(m)
    finally:
        toy_stages.BROKEN.clear()
    assert s.stages["double"].failed == 1 and s.stages["total"].reasons == {"upstream_not_ok": 2}
    s = run(m)  # the cause is gone: the failed item and what it blocked run again, nothing else
    assert sorted(toy_stages.CALLS) == [("double", "it2"), ("total", "it2")]
    assert s.stages["double"].failed == 0 and s.stages["total"].ok == 3
    assert s.stages["total"].reasons == {"upstream_not_ok": 1}  # it1's skip is data: kept
    assert run(m).executed == 0


def test_records_name_objects_that_exist_and_objects_are_content_addressed(tmp_path):
    m = manifest(tmp_path)
    run(m)
    st = Store(m.store_path)
    for p in (m.store_path / "records").rglob("*.json"):
        rec = json.loads(p.read_text())
        for h in rec["outputs"].values():
            assert st.get_bytes(h)  # verifies the hash of the bytes
    assert not list(m.store_path.rglob(".tmp-*"))


def test_bad_manifest_fields_are_named(tmp_path):
    with pytest.raises(ManifestError, match=r"stages\.double\.factor.*expected int"):
        manifest(tmp_path, {"double": {"factor": "three"}}).stage_params("double", SPECS["double"].params)
    with pytest.raises(ManifestError, match=r"stages\.double\.nope: unknown parameter"):
        manifest(tmp_path, {"double": {"nope": 1}}).stage_params("double", SPECS["double"].params)
    with pytest.raises(ManifestError, match="dataset"):
        parse_manifest({"name": "x"}, tmp_path / "m.yaml")
    with pytest.raises(ManifestError, match=r"executor\.workers"):
        parse_manifest({"name": "x", "dataset": {"root": ".", "narrations": []}, "executor": {"workers": 0}})


def test_items_filter_and_process_pool_give_same_records(tmp_path):
    a = manifest(tmp_path / "a")
    b = manifest(tmp_path / "b")
    run(a, items=["it1", "it3"])
    assert sorted(i for s, i in toy_stages.CALLS if s == "total") == ["it1", "it3"]
    run(a)
    run(b, workers=2, executor="process")
    objs = lambda m: sorted(p.name for p in (m.store_path / "objects").rglob("*") if p.is_file())  # noqa: E731
    assert objs(a) == objs(b)


def test_scrub_command_removes_a_corrupt_object_and_the_run_recomputes_it(tmp_path):
    import yaml

    from egomine.cli import main

    m = manifest(tmp_path)
    run(m)
    st = Store(m.store_path)
    rec = st.read_record("total", st.latest_key("total", "it1"))
    st.object_path(rec.outputs["data"]).write_bytes(b"garbage")
    path = tmp_path / "toy.yaml"
    path.write_text(yaml.safe_dump({"name": "toy", "store": str(m.store_path),
                                    "dataset": {"root": str(tmp_path / "data"), "narrations": []}}))
    assert main(["scrub", "-m", str(path)]) == 0
    assert not st.object_path(rec.outputs["data"]).exists()
    # Objects are shared by content: double and total of it1 both hold {"value": 2}.
    status = pipeline_status(m, SPECS)[0]
    assert status["total"].ok == 3 and status["double"].ok == 3
    run(m)
    # Recomputing double rewrites the shared object, which makes total's record whole again.
    assert toy_stages.CALLS == [("double", "it1")]
    assert pipeline_status(m, SPECS)[0]["total"].ok == 4
