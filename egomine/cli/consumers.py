"""``egomine export``, ``egomine train`` and ``egomine eval``: what the trainers eat."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from egomine.cli.common import load_manifest_arg, open_shard_index
from egomine.errors import EgomineError


def _selection(m, args):
    """Index entries after review decisions and filters, and the provenance that records them."""
    from egomine.qa.review import decisions
    from egomine.shards.dataset import select

    index = open_shard_index(m)
    dec = decisions(m.store_path)
    rejected = {s for s, d in dec.items() if d == "rejected"}
    entries = select(index, nouns=set(args.nouns) if args.nouns else None, min_quality=args.min_quality,
                     exclude=rejected)
    provenance = {"manifest": m.name, "filters": {"nouns": args.nouns, "min_quality": args.min_quality},
                  "review": {"rejected": sorted(rejected),
                             "accepted": sorted(s for s, d in dec.items() if d == "accepted")}}
    return index, entries, provenance


def _split(index, entries, args):
    """The video- or object-disjoint split of the selected samples (their metadata read once)."""
    from egomine.export.split import make_split

    metas = ({**index.open_sample(e.sample_id).meta, "sample_id": e.sample_id} for e in entries)
    return make_split(metas, args.split, args.test_fraction, args.split_seed)


def cmd_export(args) -> int:
    from egomine.export import export_gat, export_locate, export_ooal
    m = load_manifest_arg(args)
    index, entries, provenance = _selection(m, args)
    split = _split(index, entries, args)
    kw = {"provenance": provenance, "overwrite": args.overwrite, "split": split}
    if args.format != "gat":
        kw["vocab"] = args.vocab
    elif args.vocab != "egomine":
        raise EgomineError("--vocab applies to ooal and locate; GAT's affordance list is egomine's own")
    fn = {"gat": export_gat, "ooal": export_ooal, "locate": export_locate}[args.format]
    summary = fn((index.open_sample(e.sample_id) for e in entries), Path(args.out), **kw)
    state = "unchanged" if summary.unchanged else "written"
    print(f"{args.format} export {state}: {len(summary.sample_ids)} samples in {summary.out_dir} {summary.counts}")
    doc = json.loads((Path(args.out) / "export.json").read_text(encoding="utf-8"))
    print(f"split by {split.by}: {len(split.train_ids)} train, {len(split.test_ids)} test samples "
          f"(test {', '.join(split.test_groups) or 'none'})")
    if doc.get("unmapped_affordances"):
        print(f"not in the {args.vocab} vocabulary (masks left out): {doc['unmapped_affordances']}")
    if doc.get("skipped"):
        print(f"left out: {len(doc['skipped'])} samples (reasons in export.json 'skipped')")
    if doc.get("trainer_edit"):
        print(f"trainer edit: {doc['trainer_edit']}")
    print(f"run: {doc['command'].replace('EXPORT_DIR', str(Path(args.out).resolve()))}")
    return 0


def _held_out(index, entries, args) -> tuple[set[str], str]:
    """Test ids to keep out of training: an export's (``--export``) or this selection's own split."""
    from egomine.export.common import EXPORT_FILE
    from egomine.export.split import split_from_json

    if args.export:
        path = Path(args.export) / EXPORT_FILE
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise EgomineError(f"{path}: cannot read the export ({exc})") from exc
        split = split_from_json(doc.get("split") or {}, str(path))
        return set(split.test_ids), f"the test items of {path}"
    split = _split(index, entries, args)
    return set(split.test_ids), f"{split.by}-disjoint split, test fraction {args.test_fraction}"


def cmd_train(args) -> int:
    from egomine.shards.dataset import ShardDataset
    from egomine.train import GATConfig, train_gat
    from egomine.vocab import AFFORDANCES

    m = load_manifest_arg(args)
    index, entries, _ = _selection(m, args)
    if args.tiny:
        backbone = {"tiny_backbone": {"hidden_size": 32, "num_hidden_layers": 2, "num_attention_heads": 2,
                                      "intermediate_size": 64, "patch_size": 14, "image_size": 112}}
        size = 112
    elif args.backbone:
        backbone, size = {"backbone": args.backbone}, 448
    else:
        raise EgomineError("egomine train: give --backbone PATH (a local DINOv2 folder) or --tiny")
    test, what = _held_out(index, entries, args)
    keep = {e.sample_id for e in entries} - test
    if not keep:
        raise EgomineError(f"egomine train: no sample left after holding out {what}")
    print(f"training on {len(keep)} samples; {len(test & {e.sample_id for e in entries})} held out ({what})")
    ds = ShardDataset(index, include=keep, augment=not args.no_augment, seed=args.seed,
                      resize=size if args.no_augment else None, min_quality=args.min_quality)
    cfg = GATConfig(affordances=list(AFFORDANCES), image_size=size, flip=args.no_augment, **backbone)
    res = train_gat(ds, cfg, Path(args.out), steps=args.steps, batch_size=args.batch_size, seed=args.seed,
                    device=args.device)
    print(f"checkpoint {res.checkpoint}; loss {res.losses[0]:.3f} -> {res.losses[-1]:.3f}")
    return 0


def cmd_eval(args) -> int:
    from egomine.train import GatEvalSplit, evaluate_gat, load_gat

    model = load_gat(Path(args.checkpoint))
    split = GatEvalSplit(Path(args.split), model.config.affordances, size=args.size)
    metrics = evaluate_gat(model, split, args.tau)
    print(json.dumps(metrics, indent=1, default=float))
    return 0


def cmd_grasp_sim(args) -> int:
    from egomine.grasp.evaluate import evaluate

    res = evaluate(args.trials, modes=tuple(args.modes), seed=args.seed, tools=args.tools)
    print(json.dumps(res, indent=1, default=float) if args.json else _grasp_table(res))
    return 0


def _grasp_table(res: dict) -> str:
    lines = [f"{'mode':<10}{'correct affordance':>20}{'successful grasp':>18}{'successful interaction':>24}"]
    for mode, r in res["modes"].items():
        lines.append(f"{mode:<10}{r['correct_affordance']:>20.2f}{r['grasp_success']:>18.2f}"
                     f"{r['interaction_success']:>24.2f}")
    return "\n".join(lines)


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add ``export``, ``train``, ``eval`` and ``grasp-sim`` to the ``egomine`` parser's subparsers."""
    from egomine.export.split import DEFAULT_SPLIT_BY, DEFAULT_TEST_FRACTION, SPLIT_BY
    from egomine.quality import DEFAULT_MIN_QUALITY

    def filters(p):
        p.add_argument("-m", "--manifest", required=True)
        p.add_argument("--nouns", nargs="+")
        p.add_argument("--min-quality", type=float, default=DEFAULT_MIN_QUALITY,
                       help=f"drop samples whose quality is below Q (default {DEFAULT_MIN_QUALITY}, "
                            "egomine.quality.DEFAULT_MIN_QUALITY)")
        p.add_argument("--split", choices=SPLIT_BY, default=DEFAULT_SPLIT_BY,
                       help="test split keeps whole videos (video) or whole object nouns (object) on one side")
        p.add_argument("--test-fraction", type=float, default=DEFAULT_TEST_FRACTION)
        p.add_argument("--split-seed", type=int, default=0)

    e = sub.add_parser("export", help="write shards in the GAT / OOAL / LOCATE trainer layouts")
    filters(e)
    e.add_argument("--format", required=True, choices=["gat", "ooal", "locate"])
    e.add_argument("-o", "--out", required=True)
    e.add_argument("--overwrite", action="store_true", help="replace a different export in --out")
    e.add_argument("--vocab", choices=["egomine", "agd20k"], default="egomine",
                   help="ooal/locate affordance names: egomine's own, or AGD20K's where one is faithful")
    e.set_defaults(func=cmd_export)

    t = sub.add_parser("train", help="train the reference GAT on the manifest's shards")
    filters(t)
    t.add_argument("-o", "--out", required=True, help="checkpoint folder")
    t.add_argument("--backbone", help="local DINOv2 folder (transformers format)")
    t.add_argument("--tiny", action="store_true", help="a tiny random backbone (smoke runs, no weights)")
    t.add_argument("--steps", type=int, default=200)
    t.add_argument("--batch-size", type=int, default=8)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--device", default="cpu")
    t.add_argument("--no-augment", action="store_true", help="resize to the network size and flip only")
    t.add_argument("--export", help="an export folder: its test items are held out (else --split is used)")
    t.set_defaults(func=cmd_train)

    v = sub.add_parser("eval", help="evaluate a GAT checkpoint on an exported evaluation split")
    v.add_argument("--checkpoint", required=True)
    v.add_argument("--split", required=True, help="a GAT export folder (or its eval/ folder)")
    v.add_argument("--tau", type=float, default=None, help="background threshold (default: the model's)")
    v.add_argument("--size", type=int, default=None,
                   help="score at size x size (GAT's test.py: 448); default: each crop's own size")
    v.set_defaults(func=cmd_eval)

    g = sub.add_parser("grasp-sim", help="affordance-constrained vs baseline grasping on simulated tools (MuJoCo)")
    g.add_argument("--trials", type=int, default=20)
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--modes", nargs="+", default=["task", "baseline", "handover"])
    g.add_argument("--tools", nargs="+", default=None)
    g.add_argument("--json", action="store_true")
    g.set_defaults(func=cmd_grasp_sim)
