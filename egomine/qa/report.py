"""A self-contained HTML report of a run: what a user opens after a long run.

Yield per stage and skip reasons (the numbers of ``egomine status``), distributions of the numbers
the stages recorded (inliers, reprojection error, mask areas, scores, quality), per-noun counts,
and two galleries of shard samples — random and lowest quality — as overlays, each tile titled with
its sample id so a reviewer can copy ids into ``egomine review``. Plots are PNGs drawn with OpenCV
and embedded as base64: the file needs nothing beside it.
"""

from __future__ import annotations

import base64
import html
import random
import sys
from collections import Counter, defaultdict
from pathlib import Path

import cv2
import numpy as np

from egomine.engine.results import item_results, manifest_items
from egomine.engine.status import format_status, pipeline_status
from egomine.fileio import atomic_write
from egomine.manifest import Manifest
from egomine.qa.review import decisions
from egomine.shards.index import ShardIndex, run_index_path

# (stage, number, title) of the distributions shown.
DISTRIBUTIONS = [
    ("precontact", "n_inliers", "homography inliers"),
    ("precontact", "reproj_error_px", "reprojection error (px)"),
    ("precontact", "chain_disagreement_px", "direct vs chained homography (px)"),
    ("segment", "graspable_area", "graspable mask area (px)"),
    ("segment", "functional_area", "functional mask area (px)"),
    ("segment", "graspable_score", "graspable mask score"),
    ("segment", "functional_score", "functional mask score"),
    ("quality", "quality", "quality"),
]
LABEL_BGR = {1: (60, 200, 40), 2: (200, 60, 230)}
CSS = """body{font-family:sans-serif;margin:2em;max-width:1200px}table{border-collapse:collapse}
td,th{border:1px solid #ccc;padding:2px 8px;text-align:right}th{background:#eee}td:first-child{text-align:left}
.plots img,.tile img{margin:4px;border:1px solid #ddd}.tile{display:inline-block;margin:4px;font-size:12px;
text-align:center;vertical-align:top}pre{background:#f6f6f6;padding:8px}"""


def _png(img: np.ndarray) -> str:
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise ValueError("cannot PNG-encode a report image")
    return "data:image/png;base64," + base64.b64encode(buf.tobytes()).decode()


def histogram(values: list[float], title: str, bins: int = 20, size: tuple[int, int] = (360, 200)) -> np.ndarray:
    """A histogram drawn with OpenCV (BGR image): bars, the value range and the count."""
    w, h = size
    img = np.full((h, w, 3), 255, np.uint8)
    cv2.putText(img, f"{title} (n={len(values)})", (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
    v = np.asarray([x for x in values if np.isfinite(x)], np.float64)
    if len(v) == 0:
        cv2.putText(img, "no values", (w // 3, h // 2), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (120, 120, 120), 1)
        return img
    lo, hi = float(v.min()), float(v.max())
    counts, _ = np.histogram(v, bins=bins, range=(lo, hi if hi > lo else lo + 1.0))
    top, bottom, left, right = 26, h - 22, 8, w - 8
    bw = (right - left) / bins
    for i, c in enumerate(counts):
        if c:
            y = int(bottom - (bottom - top) * c / counts.max())
            cv2.rectangle(img, (int(left + i * bw) + 1, y), (int(left + (i + 1) * bw) - 1, bottom), (180, 120, 40), -1)
    cv2.line(img, (left, bottom), (right, bottom), (0, 0, 0), 1)
    for text, x in ((f"{lo:.3g}", left), (f"{hi:.3g}", right - 50)):
        cv2.putText(img, text, (x, h - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, f"max {counts.max()}", (right - 60, top + 10), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 0, 0), 1)
    return img


def overlay(sample, size: int = 160) -> np.ndarray:
    """The crop with its label colours blended in and its grasp (green) and functional (magenta) points."""
    img, label = sample.image(), sample.label()
    out = img.copy()
    for cid, colour in LABEL_BGR.items():
        out[label == cid] = (0.45 * img[label == cid] + 0.55 * np.asarray(colour)).astype(np.uint8)
    s = size / max(img.shape[:2])
    out = cv2.resize(out, (max(1, round(img.shape[1] * s)), max(1, round(img.shape[0] * s))),
                     interpolation=cv2.INTER_NEAREST)
    pts = sample.meta.get("points", {})
    for name, colour in (("grasp", LABEL_BGR[1]), ("functional", LABEL_BGR[2])):
        for x, y in np.asarray(pts.get(name, []), np.float64).reshape(-1, 2):
            cv2.circle(out, (round(x * s), round(y * s)), 4, (255, 255, 255), -1)
            cv2.circle(out, (round(x * s), round(y * s)), 3, colour, -1)
    return out


def _table(head: list[str], rows: list[list]) -> str:
    th = "".join(f"<th>{html.escape(str(x))}</th>" for x in head)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(x))}</td>" for x in r) + "</tr>" for r in rows)
    return f"<table><tr>{th}</tr>{body}</table>"


def _gallery(index: ShardIndex, entries, dec: dict[str, str], problems: list[tuple[str, str]]) -> str:
    tiles = []
    for e in entries:
        try:
            s = index.open_sample(e.sample_id)
            img = _png(overlay(s))
        except Exception as err:  # a missing or corrupt shard: listed, the report goes on
            _problem(problems, e.sample_id, f"sample not shown: {type(err).__name__}: {err}")
            tiles.append(f'<div class="tile"><b>{html.escape(e.sample_id)}</b><br>not readable</div>')
            continue
        caption = f"<b>{html.escape(e.sample_id)}</b><br>{html.escape(e.noun)} · q {e.quality:.3f}"
        if e.sample_id in dec:
            caption += f" · {dec[e.sample_id]}"
        tiles.append(f'<div class="tile"><img src="{img}" title="{html.escape(e.sample_id)}">'
                     f"<br>{caption}</div>")
    return "".join(tiles) or "<p>no samples</p>"


def _problem(problems: list[tuple[str, str]], item_id: str, msg: str) -> None:
    if (item_id, msg) not in problems:
        problems.append((item_id, msg))
        print(f"report: {item_id}: {msg}", file=sys.stderr)


def write_report(manifest: Manifest, out: Path, *, gallery_size: int = 24, seed: int = 0,
                 problems: list[tuple[str, str]] | None = None) -> Path:
    """Write the run report of ``manifest`` to ``out`` (an .html file) and return its path.

    An item or sample that cannot be read (a corrupt record, a missing shard) is appended to
    ``problems`` as (id, message), printed on stderr and listed in the report; the rest is reported.
    """
    problems = [] if problems is None else problems
    status, n_items = pipeline_status(manifest)
    run, items = manifest_items(manifest)
    values: dict[tuple[str, str], list[float]] = defaultdict(list)
    nouns: dict[str, Counter] = defaultdict(Counter)
    wanted = {(s, n) for s, n, _ in DISTRIBUTIONS}
    for item in items:
        try:
            res = item_results(run, item)
        except Exception as err:
            _problem(problems, item.id, f"results not readable: {type(err).__name__}: {err}")
            continue
        tool = item.data.get("tool", "?")
        nouns[tool]["items"] += 1
        for name, r in res.items():
            nouns[tool][f"{name} ok"] += r.ok
            for k, v in r.record.numbers.items() if r.ok else ():
                if (name, k) in wanted and isinstance(v, int | float):
                    values[(name, k)].append(float(v))
    path = run_index_path(manifest.store_path, manifest.name)
    index = ShardIndex.load(path) if path.exists() else None
    dec = decisions(manifest.store_path)

    parts = [f"<h1>egomine run report: {html.escape(manifest.name)}</h1>",
             f"<p>{n_items} interaction items; store <code>{html.escape(str(manifest.store_path))}</code></p>",
             "<h2>Yield per stage</h2>",
             _table(["stage", "ok", "skipped", "failed", "blocked", "stale", "missing", "yield %"],
                    [[n, st.ok, sum(st.skipped.values()), st.failed, st.upstream_blocked, st.stale, st.missing,
                      f"{100.0 * st.ok / n_items:.1f}" if n_items and n != "clips" else "-"]
                     for n, st in status.items()]),
             "<h2>Skip reasons</h2>",
             _table(["stage", "reason", "items"],
                    [[n, r, c] for n, st in status.items() for r, c in sorted(st.skipped.items())]),
             "<details><summary>egomine status</summary><pre>"
             + html.escape(format_status(status, n_items, manifest)) + "</pre></details>",
             "<h2>Distributions</h2><div class='plots'>"
             + "".join(f'<img src="{_png(histogram(values[(s, n)], t))}" alt="{html.escape(t)}">'
                       for s, n, t in DISTRIBUTIONS) + "</div>"]
    stages = [n for n in status if n != "clips"]
    parts += ["<h2>Per noun</h2>",
              _table(["noun", "items"] + [f"{s} ok" for s in stages] + ["shards"],
                     [[t, c["items"]] + [c[f"{s} ok"] for s in stages]
                      + [sum(e.noun == t for e in index) if index else 0] for t, c in sorted(nouns.items())])]
    if index is None or len(index) == 0:
        parts.append(f"<h2>Samples</h2><p>no shard index at {html.escape(str(path))}</p>")
    else:
        entries = list(index)
        rnd = random.Random(seed).sample(entries, min(gallery_size, len(entries)))
        low = sorted(entries, key=lambda e: (e.quality, e.sample_id))[:gallery_size]
        parts += [f"<h2>Random samples</h2><p>{len(entries)} samples in shards; seed {seed}. "
                  "Green: graspable, magenta: functional.</p>", _gallery(index, rnd, dec, problems),
                  "<h2>Lowest-quality samples</h2>", _gallery(index, low, dec, problems)]
        index.close()
    if problems:
        parts.insert(2, f"<h2>Problems</h2><p>{len(problems)} items or samples could not be read; the rest of the "
                        "report leaves them out.</p>" + _table(["item / sample", "problem"], [list(p) for p in problems]))
    doc = (f"<!doctype html><html><head><meta charset='utf-8'><title>egomine report {html.escape(manifest.name)}"
           f"</title><style>{CSS}</style></head><body>{''.join(parts)}</body></html>")
    out = Path(out)
    atomic_write(out, doc.encode())
    out.chmod(0o644)  # a report is for reading, by anyone the store is shared with
    return out
