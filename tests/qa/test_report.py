"""The HTML report renders for a synthetic run and carries the numbers of ``egomine status``."""

from __future__ import annotations

import base64
import html
import re

import cv2
import numpy as np

from egomine.engine.status import format_status, pipeline_status
from egomine.qa.report import histogram, write_report
from egomine.shards.index import ShardIndex, run_index_path


def test_report_has_status_numbers_plots_and_sample_ids(mined, tmp_path):
    out = write_report(mined, tmp_path / "r.html", gallery_size=4)
    doc = out.read_text(encoding="utf-8")
    status, n = pipeline_status(mined)
    # The status text, verbatim, and each stage's row of the yield table.
    assert html.escape(format_status(status, n, mined)) in doc
    for name, st in status.items():
        row = (f"<tr><td>{name}</td><td>{st.ok}</td><td>{sum(st.skipped.values())}</td><td>{st.failed}</td>"
               f"<td>{st.upstream_blocked}</td><td>{st.stale}</td><td>{st.missing}</td>")
        assert row in doc
    for name, st in status.items():
        for reason, count in st.skipped.items():
            assert f"<td>{name}</td><td>{reason}</td><td>{count}</td>" in doc
    # Self-contained: every image is an embedded PNG that decodes, nothing is linked.
    srcs = re.findall(r'src="([^"]+)"', doc)
    assert srcs and all(s.startswith("data:image/png;base64,") for s in srcs)
    for s in srcs:
        img = cv2.imdecode(np.frombuffer(base64.b64decode(s.split(",", 1)[1]), np.uint8), cv2.IMREAD_COLOR)
        assert img is not None and img.size
    # Gallery tiles name their sample ids, and the lowest-quality one is in the report.
    index = ShardIndex.load(run_index_path(mined.store_path, mined.name))
    lowest = min(index, key=lambda e: e.quality)
    assert f"<b>{lowest.sample_id}</b>" in doc
    assert "Lowest-quality samples" in doc and "Random samples" in doc


def test_histogram_draws_bars_only_with_values():
    empty, full = histogram([], "x"), histogram([1.0, 2.0, 2.5, float("nan")], "x")
    bar = np.array([180, 120, 40], np.uint8)
    assert not (empty == bar).all(axis=2).any()
    assert (full == bar).all(axis=2).sum() > 100


def test_report_goes_on_past_broken_items_and_lists_them(mined, tmp_path, monkeypatch, capsys):
    from egomine.engine.results import manifest_items
    from egomine.qa import report

    _, items = manifest_items(mined)
    index = ShardIndex.load(run_index_path(mined.store_path, mined.name))
    bad_sample = min(index, key=lambda e: e.quality).sample_id
    bad_item = next(it.id for it in items if it.id != bad_sample)
    real_results, real_open = report.item_results, ShardIndex.open_sample

    def results(run, item, *a, **k):
        if item.id == bad_item:
            raise OSError(f"{mined.store_path}/records/x.json: corrupt")
        return real_results(run, item, *a, **k)

    def open_sample(self, sample_id):
        if sample_id == bad_sample:
            raise FileNotFoundError(f"shards/{sample_id}.mcap")
        return real_open(self, sample_id)

    monkeypatch.setattr(report, "item_results", results)
    monkeypatch.setattr(ShardIndex, "open_sample", open_sample)
    problems: list = []
    doc = write_report(mined, tmp_path / "r.html", gallery_size=4, problems=problems).read_text(encoding="utf-8")
    assert {p for p, _ in problems} == {bad_item, bad_sample}
    assert "<h2>Problems</h2>" in doc and "corrupt" in doc and f"shards/{bad_sample}.mcap" in doc
    assert "Lowest-quality samples" in doc  # the rest of the report is there
    err = capsys.readouterr().err
    assert bad_item in err and bad_sample in err
