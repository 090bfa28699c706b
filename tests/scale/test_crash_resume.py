"""SIGKILL a real ``egomine run`` at seeded random moments; every re-run resumes, and the store
ends exactly as an uninterrupted run leaves it, with no finished record lost."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

from egomine.engine.store import Store
from tests.scale.helpers import snapshot, write_manifest

KILLS = int(os.environ.get("EGOMINE_CRASH_KILLS", "20"))
SEED = 20261213


def _start(manifest: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "egomine.cli", "run", "shard", "-m", str(manifest), "-q"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _records(store: Path) -> set[tuple[str, str]]:
    return {(p.parent.parent.name, p.stem) for p in (store / "records").rglob("*.json")
            if not p.name.startswith(".tmp-")}


def _check_nothing_half_done(store: Path) -> None:
    """Every record file reads as a whole record whose objects exist."""
    s = Store(store)
    for stage, key in _records(store):
        assert s.read_record(stage, key) is not None, f"record {stage}/{key} is unreadable after a kill"


def test_sigkill_at_random_moments_then_resume_equals_uninterrupted_run(synth_root, tmp_path):
    ref_m = write_manifest(tmp_path / "ref.yaml", synth_root, tmp_path / "ref")
    t0 = time.perf_counter()
    p = _start(ref_m)
    _, err = p.communicate(timeout=300)
    duration = time.perf_counter() - t0
    assert p.returncode == 0, err.decode()
    ref = snapshot(tmp_path / "ref")
    assert ref["shards"]

    rng = random.Random(SEED)
    kills = episodes = 0
    while kills < KILLS:
        episodes += 1
        store = tmp_path / f"run{episodes}"
        m = write_manifest(tmp_path / f"run{episodes}.yaml", synth_root, store)
        seen: set[tuple[str, str]] = set()
        while kills < KILLS:
            p = _start(m)
            delay = rng.uniform(0.0, duration)
            try:
                p.wait(timeout=delay)
            except subprocess.TimeoutExpired:
                p.send_signal(signal.SIGKILL)
                p.wait()
                kills += 1
                _check_nothing_half_done(store)
                now = _records(store)
                assert seen <= now, f"kill {kills} lost finished records {sorted(seen - now)}"
                seen = now
                continue
            assert p.returncode == 0, p.stderr.read().decode()
            break  # this run finished before its kill time: the episode is complete
        if kills >= KILLS:  # the last episode ends with an uninterrupted re-run
            p = _start(m)
            _, err = p.communicate(timeout=300)
            assert p.returncode == 0, err.decode()
        assert seen <= _records(store), "a finished record was lost"
        got = snapshot(store)
        for part in ("latest", "records", "objects", "shards"):
            assert got[part] == ref[part], f"episode {episodes}: {part} differ from the uninterrupted run"
        index = json.loads((store / "shards" / "index-test.json").read_bytes())
        assert index == json.loads((tmp_path / "ref" / "shards" / "index-test.json").read_bytes())
