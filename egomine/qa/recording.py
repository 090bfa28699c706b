"""A rerun recording (.rrd) a reviewer can work in: one recording per item, worst quality first.

Every item is its own recording (application ``egomine-qa``, recording id ``<manifest>-<rank>-<item>``)
in one file, so items never share a timeline or an entity tree. rerun lists the items as the
segments of a dataset (``rerun FILE`` opens the first, the worst; the dataset's table lists them
all with their quality, to click through; in a streamed viewer Ctrl+Alt+Down steps to the next).
One blueprint (``egomine.qa.layout``) lays out every item. Entity layout of each recording::

    contact         the contact frame; .../hand_mask (class 5), .../hand_box, .../object_box, .../points
    precontact      the chosen pre-contact frame; .../masks (graspable 1, functional 2), .../object_box,
                    .../grasp_points (snapped), .../grasp_points_projected, .../functional_point
    crop            the shard's crop as the trainer reads it; .../label (its label map), .../points
    card            item id, quality, the ``egomine review --reject`` command, stage outcomes, skip reasons
    numbers         every stage's numbers and the quality factors, as tables
    evidence/...    per-frame series on the ``frame`` timeline: hand-object clearance, and every numeric
                    per-frame record a stage stored (egomine.qa.series)
    window          the window frames (every ``stride``-th, key frames always) on ``frame``, .../hands, .../objects
    matches, tooluse, correspond, grasps2d, grasp
                    homography inliers, the tool-use frame and masks, the functional point's
                    correspondence, grasp_eval's grasps in the image and in 3D (camera frame, RDF, metres)

Decisions are static (shown whatever the time cursor); ``frame`` (the source's own frame numbers) is
the only timeline. An item that cannot be recorded (a missing frame, a corrupt record) becomes a
recording whose card says why, is printed on stderr, and the others are recorded; the file is
written to a temporary name and renamed, so a failed run never leaves a partial .rrd.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import rerun as rr

from egomine.engine.context import Item
from egomine.engine.results import item_results, manifest_items
from egomine.engine.runner import select_items
from egomine.errors import EgomineError
from egomine.manifest import Manifest
from egomine.qa import layout as L
from egomine.qa.draw import CLASSES, Entry, ItemLogger
from egomine.qa.review import decisions

APP_ID = "egomine-qa"


def review_order(run, items: list[Item]) -> list[Entry]:
    """Samples by quality, worst first; then items that did not reach a quality; then unreadable ones."""
    out = []
    for item in items:
        try:
            res = item_results(run, item)
        except Exception as e:  # a corrupt record: listed, not fatal
            out.append(Entry(item, None, None, f"{type(e).__name__}: {e}"))
            continue
        q = res.get("quality")
        out.append(Entry(item, res, q.record.numbers.get("quality") if q is not None and q.ok else None))
    return sorted(out, key=lambda e: (e.error is not None, e.quality is None, e.quality or 0.0, e.item.id))


def _rerun_cli(*args: str, cwd: Path) -> None:
    done = subprocess.run([sys.executable, "-m", "rerun_cli", *args], cwd=cwd, capture_output=True, text=True)
    if done.returncode:
        raise EgomineError(f"rerun {' '.join(args[:2])} failed: {done.stderr.strip()[-2000:]}")


def write_recording(manifest: Manifest, out: Path, items: list[str] | None = None, spawn: bool = False,
                    serve: bool = False, *, stride: int = 1, jpeg_quality: int = 75,
                    problems: list[tuple[str, str]] | None = None) -> Path:
    """Write the recording of ``items`` (ids or glob patterns; all when None) to ``out`` (.rrd).

    Items that cannot be recorded are appended to ``problems`` as (item id, message) and printed
    on stderr; they get a recording that says why, and the others are recorded.
    """
    if stride < 1:
        raise EgomineError(f"qa: stride must be at least 1, got {stride}")
    run, all_items = manifest_items(manifest)
    chosen = select_items(all_items, items)
    if not chosen:
        raise EgomineError(f"qa: no items match {items}" if items else
                           f"qa: manifest {manifest.name} has no items; run `egomine run shard` first")
    problems = [] if problems is None else problems
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    entries = review_order(run, chosen)
    dec = decisions(manifest.store_path)
    grpc_url = None
    if spawn:
        from egomine.qa.screenshot import viewer_executable

        rr.spawn(connect=False, executable_path=str(viewer_executable()))
        grpc_url = "rerun+http://127.0.0.1:9876/proxy"
    if serve:
        hub = rr.RecordingStream(APP_ID, recording_id=f"{manifest.name}-server", send_properties=False)
        grpc_url = hub.serve_grpc()
        hub.send_recording_name("egomine qa server (no data; the items follow)")
        print(f"serving the recording at {grpc_url} (open it with: rerun --connect {grpc_url})")
        _SERVED.append(hub)  # the server lives as long as its stream
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        series: dict[str, bool] = {}
        parts = []
        for rank, e in enumerate(entries):
            part = f"{rank:06d}.rrd"
            try:
                if e.error:
                    raise EgomineError(e.error)
                for k, unit in _write_item(tmp / part, grpc_url, run, manifest, e, rank, len(entries), stride,
                                           jpeg_quality, dec.get(e.item.id, "unreviewed")).items():
                    series[k] = series.get(k, True) and unit
            except Exception as err:
                msg = f"{type(err).__name__}: {err}" if not isinstance(err, EgomineError) else str(err)
                problems.append((e.item.id, msg))
                print(f"qa: {e.item.id}: not recorded: {msg}", file=sys.stderr)
                (tmp / part).unlink(missing_ok=True)
                _write_item(tmp / part, grpc_url, run, manifest, e, rank, len(entries), stride, jpeg_quality,
                            dec.get(e.item.id, "unreviewed"), error=msg)
            parts.append(part)
        bp = L.blueprint(series)
        bp.save(APP_ID, str(tmp / "blueprint.rbl"))
        if grpc_url:
            bp.connect_grpc(APP_ID, url=grpc_url)
        _rerun_cli("rrd", "merge", "blueprint.rbl", *parts, "-o", "merged.rrd", cwd=tmp)
        os.replace(tmp / "merged.rrd", out)
        out.chmod(0o644)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out


_SERVED: list[rr.RecordingStream] = []


def _write_item(part: Path, grpc_url: str | None, run, manifest: Manifest, e: Entry, rank: int, n: int,
                stride: int, jpeg_quality: int, decision: str, error: str | None = None) -> dict[str, bool]:
    """One item's recording into ``part`` (and to the viewer at ``grpc_url``); its series (name -> in [0, 1])."""
    digest = hashlib.sha256(json.dumps([manifest.name, e.item.id]).encode()).hexdigest()[:6]
    rec = rr.RecordingStream(APP_ID, recording_id=f"{manifest.name}-{rank + 1:04d}-{e.item.id}-{digest}",
                             send_properties=True)
    rec.set_log_time_enabled(False)
    rec.set_sinks(rr.FileSink(str(part)), *([rr.GrpcSink(grpc_url)] if grpc_url else []))
    q = e.quality
    rec.send_recording_name(f"{rank + 1:03d} {e.item.id}" + ("" if q is None else f" q{q:.2f}"))
    rec.send_property("sample", rr.AnyValues(item=e.item.id, rank=rank + 1, quality=np.nan if q is None else q,
                                             noun=str(e.item.data.get("tool", "")), review=decision,
                                             problem=error or ""))
    rec.log("/", rr.AnnotationContext(CLASSES), static=True)
    logger = ItemLogger(rec, run, manifest, e, rank, n, stride, jpeg_quality, decision)
    try:
        if error:
            logger.log_card(error)
        else:
            logger.log_all()
    finally:
        rec.flush()
        rec.disconnect()
    return logger.series
