"""Two runs on one store at once: neither fails, the store is not corrupted, and it ends as one run
leaves it; a later run sees everything done and computes nothing."""

from __future__ import annotations

import subprocess
import sys

from egomine.engine.store import Store
from tests.scale.helpers import snapshot, write_manifest


def _run(manifest, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "egomine.cli", "run", "shard", "-m", str(manifest), "-q", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def test_two_processes_on_one_store(synth_root, tmp_path, reference):
    m = write_manifest(tmp_path / "m.yaml", synth_root, tmp_path / "store")
    procs = [_run(m), _run(m, "--workers", "2", "--executor", "process")]
    outs = [p.communicate(timeout=300) for p in procs]
    for p, (_, err) in zip(procs, outs, strict=True):
        assert p.returncode == 0, err.decode()
    store = Store(tmp_path / "store")
    snap = snapshot(store.root)
    for stage, key in snap["records"]:
        assert store.read_record(stage, key) is not None
    assert snap == reference
    third = _run(m)
    out, err = third.communicate(timeout=300)
    assert third.returncode == 0, err.decode()
    assert " 0 stage results computed" in out.decode()


def test_a_second_run_starts_on_other_items_and_a_killed_runs_entry_is_ignored(tmp_path):
    import socket

    from egomine.engine.context import Item
    from egomine.engine.executors import registered_run, spread

    items = [Item(f"i{k}", {}) for k in range(6)]
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (tmp_path / "runs").mkdir()
    stale = tmp_path / "runs" / f"{socket.gethostname()}-{dead.pid}"
    stale.write_text("1.0")  # registered first, then SIGKILLed: it must not hold rank 0
    with registered_run(tmp_path) as (rank, runs):
        assert (rank, runs) == (0, 1) and not stale.exists()
        assert spread(items, rank, runs) == items
        code = ("import sys; from egomine.engine.executors import registered_run\n"
                "with registered_run(sys.argv[1]) as r: print(*r)")
        out = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, check=True)
        rank2, runs2 = map(int, out.stdout.split())
    assert (rank2, runs2) == (1, 2)
    second = spread(items, rank2, runs2)
    assert sorted(i.id for i in second) == sorted(i.id for i in items) and second[0] != items[0]
    assert not any((tmp_path / "runs").iterdir())  # both runs removed their entries
