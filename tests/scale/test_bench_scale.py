"""The scale benchmark's replicated datasets: every copy is a distinct, valid item."""

from __future__ import annotations

from egomine.bench.scale import format_scale, replicate
from egomine.engine.runner import run_pipeline
from egomine.io.epic import read_narrations
from tests.conftest import make_manifest


def test_replicated_dataset_has_copies_of_every_item(synth_root, tmp_path):
    base = run_pipeline(make_manifest(synth_root, tmp_path / "s0"), "clips", progress=False).items
    root = replicate(synth_root, tmp_path / "x3", 3)
    table = read_narrations(root / "EPIC_100_train.csv")
    assert not table.problems
    ids = [n.narration_id for n in table.rows]
    assert len(ids) == len(set(ids)) == 3 * len(read_narrations(synth_root / "EPIC_100_train.csv").rows)
    assert run_pipeline(make_manifest(root, tmp_path / "s3"), "clips", progress=False).items == 3 * base
    assert (synth_root / "EPIC_100_train.csv").read_text() != (root / "EPIC_100_train.csv").read_text()


def test_items_beyond_the_video_fail_fast_and_rerun_as_no_ops(synth_root, tmp_path):
    m = make_manifest(replicate(synth_root, tmp_path / "noop", 2, beyond_video=True), tmp_path / "s")
    first = run_pipeline(m, "shard", progress=False)
    assert first.items > 0 and first.stages["shard"].ok == 0
    again = run_pipeline(m, "shard", progress=False)
    assert again.executed == 0


def test_format_scale_names_every_measurement():
    res = {"memory": {"x1": {"items": 3, "peak_rss_mb": 100.0, "run_s": 5.0},
                      "x10": {"items": 30, "peak_rss_mb": 101.0, "run_s": 50.0}, "growth": 1.01},
           "throughput": {"local-1": {"items": 12, "run_s": 20.0, "items_per_min": 36.0},
                          "ray-2": {"items": 12, "run_s": 20.0, "items_per_min": 36.0, "first_item_s": 4.5,
                                    "last_item_s": 19.0, "steady_items_per_min": 45.5}},
           "noop": {"items": 999, "run_s": 3.0, "fixed_s": 1.0, "s_per_1000_items": 2.0},
           "noop_big": {"items": 10002, "run_s": 0.9, "cli_s": 1.4, "first_rerun_s": 11.6}}
    text = format_scale(res)
    for word in ("peak RSS", "x1.01", "local-1", "36.0 items/min", "start-up 4.5 s", "then 45.5 items/min",
                 "per 1,000 cached items",
                 "10,002 cached items", "0.9 s in-process"):
        assert word in text


def test_noop_rerun_of_a_cached_store_starts_no_worker_and_imports_no_model_library(synth_root, tmp_path):
    import json
    import subprocess
    import sys

    from tests.scale.helpers import write_manifest

    m = write_manifest(tmp_path / "m.yaml", synth_root, tmp_path / "store")
    run_pipeline(make_manifest(synth_root, tmp_path / "store"), "shard", progress=False)
    code = (
        "import json, sys, multiprocessing\n"
        "import concurrent.futures.process as p\n"
        "def refuse(*a, **k):\n    raise SystemExit('a worker pool was started')\n"
        "p.ProcessPoolExecutor.__init__ = refuse\n"
        "from egomine.cli import main\n"
        "rc = main(['run', 'shard', '-m', sys.argv[1], '-q', '--workers', '2', '--executor', 'process'])\n"
        "print(json.dumps({'rc': rc, 'children': len(multiprocessing.active_children()),\n"
        "                  'models': [n for n in ('torch', 'transformers', 'ray') if n in sys.modules]}))\n"
    )
    p = subprocess.run([sys.executable, "-c", code, str(m)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert " 0 stage results computed" in p.stdout
    assert json.loads(p.stdout.strip().splitlines()[-1]) == {"rc": 0, "children": 0, "models": []}


def test_synthetic_cached_store_is_a_noop_for_the_engine(synth_root, tmp_path):
    from egomine.bench.scale import build_cached_store
    from egomine.manifest import load_manifest
    from egomine.shards.index import ShardIndex, run_index_path

    manifest, store = build_cached_store(synth_root, tmp_path / "big", 30)
    m = load_manifest(manifest)
    first = run_pipeline(m, "shard", progress=False)  # reads the records, writes index and shards
    assert first.items == 30 and first.executed == 0 and first.dispatched == 0
    again = run_pipeline(m, "shard", progress=False)
    assert again.executed == 0 and again.dispatched == 0 and again.stages["shard"].cached == 30
    assert len(ShardIndex.load(run_index_path(store, m.name))) == again.stages["shard"].ok


def test_steady_rate_is_measured_from_the_first_item_back_to_the_last(synth_root, tmp_path):
    from egomine.bench.scale import steady_rate

    s = run_pipeline(make_manifest(synth_root, tmp_path / "s"), "shard", progress=False)
    assert s.dispatched >= 2 and 0 < s.first_item_s < s.last_item_s <= s.seconds
    r = {"items": s.dispatched, "first_item_s": s.first_item_s, "last_item_s": s.last_item_s}
    assert steady_rate(r) == round(60 * (s.dispatched - 1) / (s.last_item_s - s.first_item_s), 1)
    again = run_pipeline(make_manifest(synth_root, tmp_path / "s"), "shard", progress=False)
    assert again.dispatched == 0 and again.first_item_s is None and steady_rate({**r, "first_item_s": None}) is None
