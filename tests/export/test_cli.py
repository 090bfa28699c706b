"""`egomine export` and `egomine train` on the mined demo: the split is recorded and held out."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from egomine.cli import main
from egomine.quality import DEFAULT_MIN_QUALITY


def test_export_then_train_holds_out_the_export_test_items(tmp_path: Path, demo_manifest: Path, monkeypatch,
                                                           capsys) -> None:
    out = tmp_path / "gat"
    assert main(["export", "--format", "gat", "-m", str(demo_manifest), "-o", str(out), "--split", "object",
                 "--test-fraction", "0.3"]) == 0
    doc = json.loads((out / "export.json").read_text())
    test_ids = set(doc["split"]["test_ids"])
    assert doc["split"]["by"] == "object" and test_ids and doc["provenance"]["filters"]["min_quality"] == DEFAULT_MIN_QUALITY
    assert "python train.py --data_root" in capsys.readouterr().out

    import egomine.train as train_pkg

    seen: dict = {}
    real = train_pkg.train_gat

    def spy(dataset, config, out_dir, **kw):
        seen["ids"] = set(dataset.sample_ids)
        seen["sizes"] = {tuple(dataset[i]["image"].shape) for i in range(len(dataset))}
        return real(dataset, config, out_dir, **kw)

    monkeypatch.setattr(train_pkg, "train_gat", spy)
    ckpt = tmp_path / "ckpt"
    assert main(["train", "-m", str(demo_manifest), "--tiny", "-o", str(ckpt), "--steps", "2", "--batch-size", "3",
                 "--no-augment", "--export", str(out)]) == 0
    assert seen["ids"] and not seen["ids"] & test_ids  # the export's test items are not trained on
    assert seen["sizes"] == {(3, 112, 112)}  # --no-augment resizes, so crops of any size batch
    assert (ckpt / "model.safetensors").is_file()
    assert main(["eval", "--checkpoint", str(ckpt), "--split", str(out)]) == 0
    metrics = json.loads(_json_tail(capsys))
    assert metrics["images"] == doc["counts"]["eval"] and {"miou", "f1", "macc", "egomine"} <= set(metrics)
    assert main(["eval", "--checkpoint", str(ckpt), "--split", str(out), "--size", "64"]) == 0
    assert json.loads(_json_tail(capsys))["pixels"] == 64 * 64 * doc["counts"]["eval"]


def _json_tail(capsys) -> str:
    text = capsys.readouterr().out
    return text[text.index("{"):]


def test_export_vocab_is_refused_for_gat(tmp_path: Path, demo_manifest: Path, capsys) -> None:
    assert main(["export", "--format", "gat", "--vocab", "agd20k", "-m", str(demo_manifest),
                 "-o", str(tmp_path / "g")]) != 0
    assert "--vocab" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["export", "--format", "ooal", "--split", "kitchen", "-m", str(demo_manifest), "-o", str(tmp_path / "o")])
