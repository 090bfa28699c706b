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
