"""``egomine bench scale`` (and ``egomine bench --parts scale``): how the engine scales on this machine.

Measures, on synthetic data replicated to many items (the narrations of one generated dataset
copied under new ids, the frames hard-linked, so every copy is a real item with real work):

- the no-op re-run time per 1,000 cached items (every stage a cache hit);
- throughput with 1 worker (in-process), 2 worker processes, and Ray with 2 actors, on `wild`
  clips (real-like footage): end to end, and apart the start-up (until the first item is back:
  the pool or the Ray instance and its workers starting, and one item) and the steady rate from
  the first item back to the last;
- peak memory (RSS of the run's process) for 1x and 10x the items, to show it does not grow;
- crash-safe resume: ``kill_and_resume`` SIGKILLs a real ``egomine run`` at seeded random moments
  (the test suite does 20 kills, the benchmark more) and checks the resumed store.

Every run is a child process, so peak RSS is that run's alone and imports are counted in wall time.
"""

from __future__ import annotations

import csv
import io
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from egomine.bench.configs import bench_manifest
from egomine.engine.store import Store
from egomine.synth import generate

NARRATIONS = "EPIC_100_train.csv"


def replicate(base: Path, out: Path, copies: int, *, beyond_video: bool = False) -> Path:
    """A dataset at ``out`` whose narrations are ``copies`` copies of ``base``'s under new ids.

    Files are hard links (no symlinks: dataset paths must resolve inside the root). With
    ``beyond_video`` every copy points past the video's last frame, so an item fails fast in
    ``detect``: cheap items whose records still fill every stage, for the no-op measurement."""
    if out.exists():
        shutil.rmtree(out)
    shutil.copytree(base, out, copy_function=os.link)
    os.unlink(out / NARRATIONS)
    with open(base / NARRATIONS, newline="") as fh:
        rows = list(csv.DictReader(fh))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    for c in range(copies):
        for r in rows:
            video, _, n = r["narration_id"].rpartition("_")
            r2 = dict(r, narration_id=f"{video}_{int(n) + 1000 * c}")
            if beyond_video:
                r2["start_frame"], r2["stop_frame"] = str(10**7), str(10**7 + 50)
            w.writerow(r2)
    (out / NARRATIONS).write_text(buf.getvalue())
    return out


def steady_rate(r: dict) -> float | None:
    """Items per minute between the first item back and the last (None with fewer than 2 items)."""
    first, last = r.get("first_item_s"), r.get("last_item_s")
    if first is None or last is None or r["items"] < 2 or last <= first:
        return None
    return round(60 * (r["items"] - 1) / (last - first), 1)


def _child(root: Path, store: Path, executor: str, workers: int) -> dict:
    """Run the pipeline in a child process; its wall time, peak RSS and item count."""
    cmd = [sys.executable, "-m", "egomine.bench.scale", str(root), str(store), executor, str(workers)]
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    out, err = p.communicate()
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"scale bench child failed ({' '.join(cmd)}):\n{err.decode()[-2000:]}")
    res = json.loads(out.decode().strip().splitlines()[-1])
    return {**res, "wall_s": round(wall, 2)}


def _child_main(root: str, store: str, executor: str, workers: int) -> None:
    import resource

    from egomine.engine.runner import run_pipeline

    m = bench_manifest(Path(root), "scale", {}, Path(store))
    t0 = time.perf_counter()
    s = run_pipeline(m, "shard", executor=executor, workers=workers, progress=False)
    first, last = (None if v is None else round(v, 2) for v in (s.first_item_s, s.last_item_s))
    print(json.dumps({"items": s.items, "executed": s.executed, "run_s": round(time.perf_counter() - t0, 2),
                      "first_item_s": first, "last_item_s": last,
                      "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)}))


# -- crash-safe resume ------------------------------------------------------------------------
def store_state(store: Path) -> dict:
    """What two stores must agree on after any executor, worker count or kill: the latest key per
    (stage, item), every record's meaning (not its timings), object names and shard bytes.
    Temporary ``.tmp-*`` files of killed writers are not part of it."""
    store = Path(store)

    def files(sub: str) -> list[Path]:
        return sorted(p for p in (store / sub).rglob("*") if p.is_file() and not p.name.startswith(".tmp-"))

    records = {}
    for p in files("records"):
        r = json.loads(p.read_bytes())
        records[r["stage"], r["key"]] = (r["item"], r["status"], r["reason"], r["outputs"])
    return {
        "latest": {str(p.relative_to(store / "latest")): json.loads(p.read_bytes())["key"] for p in files("latest")},
        "records": records,
        "objects": [p.name for p in files("objects")],
        "shards": {p.name: p.read_bytes() for p in files("shards")},
    }


def write_manifest(path: Path, root: Path, store: Path, **extra) -> Path:
    """A manifest file for ``egomine run`` on an EPIC-100 layout dataset at ``root``."""
    data = {"name": "test", "store": str(store),
            "dataset": {"root": str(root), "narrations": ["EPIC_100_train.csv"],
                        "verb_classes": "EPIC_100_verb_classes.csv", "noun_classes": "EPIC_100_noun_classes.csv",
                        "video_info": "EPIC_100_video_info.csv", "frames": "rgb_frames"}}
    data.update(extra)
    Path(path).write_text(yaml.safe_dump(data))
    return Path(path)


def _start(manifest: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "egomine.cli", "run", "shard", "-m", str(manifest), "-q"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _finish(p: subprocess.Popen) -> None:
    _, err = p.communicate(timeout=600)
    if p.returncode != 0:
        raise RuntimeError(f"egomine run failed:\n{err.decode()[-3000:]}")


def _record_files(store: Path) -> set[tuple[str, str]]:
    return {(p.parent.parent.name, p.stem) for p in (store / "records").rglob("*.json")
            if not p.name.startswith(".tmp-")}


def kill_and_resume(root: Path, work: Path, kills: int = 20, seed: int = 0) -> dict:
    """Run ``shard`` on the dataset at ``root`` once uninterrupted, then again in fresh stores
    killed ``kills`` times at moments drawn uniformly over the uninterrupted run's duration, each
    kill followed by a re-run. Returns counts and every problem found (empty lists: all good)."""
    work = Path(work)
    if work.exists():
        shutil.rmtree(work)  # every episode starts from an empty store
    work.mkdir(parents=True)
    t0 = time.perf_counter()
    _finish(_start(write_manifest(work / "ref.yaml", root, work / "ref")))
    duration = time.perf_counter() - t0
    ref = store_state(work / "ref")
    rng = random.Random(seed)
    out = {"kills": 0, "episodes": 0, "run_s": round(duration, 2), "unreadable": [], "lost": [], "differ": []}
    while out["kills"] < kills:
        out["episodes"] += 1
        store = work / f"run{out['episodes']}"
        m = write_manifest(work / f"run{out['episodes']}.yaml", root, store)
        seen: set[tuple[str, str]] = set()
        while True:
            p = _start(m)
            if out["kills"] >= kills:
                _finish(p)  # the last episode ends with an uninterrupted re-run
                break
            try:
                p.wait(timeout=rng.uniform(0.0, duration))
            except subprocess.TimeoutExpired:
                p.send_signal(signal.SIGKILL)
                p.wait()
                out["kills"] += 1
                s = Store(store)
                now = _record_files(store)
                # Nothing half-written reads as done, and no finished record went away.
                out["unreadable"] += [f"{st}/{k}" for st, k in sorted(now) if s.read_record(st, k) is None]
                out["lost"] += [f"{st}/{k}" for st, k in sorted(seen - now)]
                seen = now
                continue
            _finish(p)  # finished before its kill time: the episode is complete
            break
        got = store_state(store)
        out["lost"] += [f"{st}/{k}" for st, k in sorted(seen - set(got["records"]))]
        out["differ"] += [f"episode {out['episodes']}: {part}" for part in ref if got[part] != ref[part]]
    return out


# -- no-op re-run of a large cached store (issue 18) ----------------------------------------------
def build_cached_store(base: Path, out: Path, n_items: int, seed: int = 0) -> tuple[Path, Path]:
    """A dataset of ``n_items`` items (``base``'s narrations copied) and a store holding every
    stage's result of every item, as a finished ``egomine run shard`` leaves it; returns the
    manifest and store paths. The base items are mined for real; the copies' records are the base
    records under the copies' own keys (the same objects), written without fsync: building 10,000
    items takes seconds, not the hours mining them would."""
    from egomine.engine.context import RunContext
    from egomine.engine.item_run import items_from
    from egomine.engine.itemkeys import item_key, key_material
    from egomine.engine.runner import plan_for, run_pipeline
    from egomine.engine.stage import discover
    from egomine.manifest import load_manifest

    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    m0 = load_manifest(write_manifest(out / "base.yaml", base, out / "base-store"))
    per_copy = run_pipeline(m0, "clips", progress=False).items
    root = replicate(base, out / "data", max(1, -(-n_items // max(per_copy, 1))))
    store = out / "store"
    manifest = write_manifest(out / "noop.yaml", root, store)
    m = load_manifest(manifest)
    run_pipeline(m, "clips", progress=False)
    run = RunContext(m, discover())
    items = items_from(run, run.store.read_record("clips", run.store.latest_key("clips", "__dataset__")))
    # The base items (copy 0, the original ids) are mined for real, the others copy their records.
    with open(base / NARRATIONS, newline="") as fh:
        base_ids = {r["narration_id"] for r in csv.DictReader(fh)} & {it.id for it in items}
    run_pipeline(m, "shard", items=sorted(base_ids), progress=False)
    _, plan = plan_for(run.specs, "shard")
    originals = {}
    for it in items:
        if it.id in base_ids:
            keys: dict[str, str] = {}
            for name in plan:
                keys[name] = item_key(run, run.specs[name], it, keys)[0]
            originals[it.id] = {name: run.store.read_record(name, keys[name]) for name in plan}
    for it in items:
        if it.id in base_ids:
            continue
        video, _, n = it.id.rpartition("_")
        src = originals[f"{video}_{int(n) % 1000}"]
        keys = {}
        for name in plan:
            spec = run.specs[name]
            keys[name], upstream = item_key(run, spec, it, keys)
            r = src[name]
            outputs = dict(r.outputs)
            if name == "shard" and "data" in outputs:  # a sample's metadata names its own item
                from egomine.fileio import canonical_json, sha256_hex

                data = canonical_json({**run.store.get_json(outputs["data"]), "sample_id": it.id})
                outputs["data"] = sha256_hex(data)
                obj = run.store.object_path(outputs["data"])
                obj.parent.mkdir(parents=True, exist_ok=True)
                obj.write_bytes(data)
            r2 = type(r)(key=keys[name], stage=name, item=it.id, status=r.status, reason=r.reason, numbers=r.numbers,
                         outputs=outputs, message=r.message, seconds=r.seconds,
                         material=key_material(run, spec, it.id, upstream))
            path = run.store.record_path(name, keys[name])
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(r2.to_json())
            latest = run.store.latest_path(name, it.id)
            latest.parent.mkdir(parents=True, exist_ok=True)
            latest.write_text(json.dumps({"key": keys[name]}))
    return manifest, store


def noop_bench(out: Path | None = None, n_items: int = 10000, seed: int = 0) -> dict:
    """Time ``egomine run shard`` on a store with ``n_items`` cached items: the first re-run (it
    reads every record file and writes the record index and the shards), then the no-op re-run
    in-process (``run_s``: the target is at most 1 s for 10,000 items) and as a CLI process (``cli_s``:
    interpreter start and imports included)."""
    from egomine.engine.runner import run_pipeline
    from egomine.manifest import load_manifest

    own = out is None
    out = Path(tempfile.mkdtemp(prefix="egomine-noop-")) if own else Path(out)
    try:
        base = out / "base"
        if not (base / NARRATIONS).exists():
            generate(base, preset="easy", seed=seed, n_videos=1, interactions_per_video=3)
        t0 = time.perf_counter()
        manifest, store = build_cached_store(base, out / "big", n_items, seed)
        build_s = time.perf_counter() - t0
        m = load_manifest(manifest)
        t0 = time.perf_counter()
        first = run_pipeline(m, "shard", progress=False)
        first_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        again = run_pipeline(m, "shard", progress=False)
        run_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        p = subprocess.run([sys.executable, "-m", "egomine.cli", "run", "shard", "-m", str(manifest), "-q"],
                           capture_output=True)
        cli_s = time.perf_counter() - t0
        if p.returncode != 0:
            raise RuntimeError(f"no-op CLI run failed:\n{p.stderr.decode()[-2000:]}")
        return {"items": again.items, "build_s": round(build_s, 1), "first_rerun_s": round(first_s, 2),
                "first_rerun_executed": first.executed, "run_s": round(run_s, 3), "executed": again.executed,
                "dispatched": again.dispatched, "cli_s": round(cli_s, 2),
                "samples": again.stages["shard"].ok}
    finally:
        if own:
            shutil.rmtree(out, ignore_errors=True)


def _has_ray() -> bool:
    try:
        import ray  # noqa: F401
    except ImportError:
        return False
    return True


def run_scale_bench(out: Path | None = None, *, copies: int = 10, throughput_items: int = 120,
                    noop_copies: int = 333, ray: bool = True, kills: int = 50, seed: int = 0,
                    noop_items: int = 10000) -> dict:
    """Measure no-op re-runs, throughput, memory vs items and kill/resume; returns the numbers.
    Throughput is timed on ``throughput_items`` `wild` items (24 distinct ones, copied): on the 36 of
    earlier sessions the executors' start-up was a third of Ray's end-to-end time and a tenth of the
    pool's, where a dataset of EPIC's size pays it once."""

    own = out is None
    out = Path(tempfile.mkdtemp(prefix="egomine-scale-")) if own else Path(out)
    out.mkdir(parents=True, exist_ok=True)
    try:
        base = out / "base"
        if not (base / NARRATIONS).exists():
            generate(base, preset="easy", seed=seed, n_videos=1, interactions_per_video=3)
        res: dict = {"cpus": os.cpu_count()}

        # Memory vs item count: one process, 1x and `copies`x the items.
        mem = {}
        for k in (1, copies):
            r = _child(replicate(base, out / f"x{k}", k), out / f"store-x{k}", "local", 1)
            mem[k] = r
        res["memory"] = {f"x{k}": {"items": r["items"], "peak_rss_mb": r["peak_rss_mb"], "run_s": r["run_s"]}
                         for k, r in mem.items()}
        res["memory"]["growth"] = round(mem[copies]["peak_rss_mb"] / mem[1]["peak_rss_mb"], 3)

        # Throughput on real-like clips, a fresh store for each executor.
        wild = out / "wild"
        if not (wild / NARRATIONS).exists():
            generate(wild, preset="wild", seed=seed, n_videos=4, interactions_per_video=6)
        root = replicate(wild, out / "tp", max(1, -(-throughput_items // 24)))
        runs = {"local-1": ("local", 1), "process-2": ("process", 2)}
        if ray and _has_ray():
            runs["ray-2"] = ("ray", 2)
        res["throughput"] = {}
        for name, (kind, w) in runs.items():
            r = _child(root, out / f"store-tp-{name}", kind, w)
            res["throughput"][name] = {**r, "items_per_min": round(60 * r["items"] / r["run_s"], 1),
                                       "steady_items_per_min": steady_rate(r)}

        # No-op re-run: cheap items are computed once, then re-run with every stage a cache hit; the
        # difference between a small and a large store removes the fixed cost (imports, dataset stage).
        reruns = {}
        for k in (1, noop_copies):
            root = replicate(base, out / f"noop{k}", k, beyond_video=True)
            _child(root, out / f"store-noop{k}", "local", 1)
            reruns[k] = _child(root, out / f"store-noop{k}", "local", 1)
        small, big = reruns[1], reruns[noop_copies]
        per_item = max(big["run_s"] - small["run_s"], 0.0) / max(big["items"] - small["items"], 1)
        res["noop"] = {"items": big["items"], "run_s": big["run_s"], "executed": big["executed"],
                       "fixed_s": small["run_s"], "s_per_1000_items": round(1000 * per_item, 2)}
        ok_rerun = _child(out / f"x{copies}", out / f"store-x{copies}", "local", 1)
        res["noop"]["real_items"] = {"items": ok_rerun["items"], "run_s": ok_rerun["run_s"],
                                     "executed": ok_rerun["executed"]}
        if noop_items:
            res["noop_big"] = noop_bench(out / "noop-big", n_items=noop_items, seed=seed)
        if kills:
            res["crash"] = kill_and_resume(base, out / "crash", kills=kills, seed=seed)
        return res
    finally:
        if own:
            shutil.rmtree(out, ignore_errors=True)


def format_scale(res: dict) -> str:
    m, n = res["memory"], res["noop"]
    lines = ["### scale and robustness", "", "| measurement | value |", "|---|---|"]
    for k, v in m.items():
        if k != "growth":
            lines.append(f"| peak RSS, {v['items']} items, 1 process | {v['peak_rss_mb']:.0f} MB ({v['run_s']} s) |")
    lines.append(f"| peak RSS growth for {list(m)[1]} items | x{m['growth']} |")
    for k, v in res["throughput"].items():
        steady = "" if v.get("steady_items_per_min") is None else (
            f"; start-up {v['first_item_s']} s to the first item, then {v['steady_items_per_min']} items/min")
        lines.append(f"| throughput {k}, `wild` | {v['items_per_min']} items/min end to end ({v['items']} items, "
                     f"{v['run_s']} s{steady}) |")
    lines.append(f"| no-op re-run per 1,000 cached items | {n['s_per_1000_items']} s "
                 f"({n['items']} items in {n['run_s']} s, fixed cost {n['fixed_s']} s) |")
    if "real_items" in n:
        r = n["real_items"]
        lines.append(f"| no-op re-run of {r['items']} mined items (all stages ok) | {r['run_s']} s |")
    if "noop_big" in res:
        b = res["noop_big"]
        lines.append(f"| no-op re-run of {b['items']:,} cached items (record index, no worker) | {b['run_s']} s "
                     f"in-process, {b['cli_s']} s as a CLI process; first re-run after building {b['first_rerun_s']} s |")
    if "crash" in res:
        c = res["crash"]
        bad = len(c["unreadable"]) + len(c["lost"]) + len(c["differ"])
        lines.append(f"| SIGKILL at random moments, then resume | {c['kills']} kills in {c['episodes']} runs: "
                     f"{'store identical to an uninterrupted run' if not bad else f'{bad} PROBLEMS'} |")
    return "\n".join(lines)


if __name__ == "__main__":  # the child run of ``_child`` (the command is ``egomine bench scale``)
    _child_main(sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]))
