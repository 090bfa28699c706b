"""clips: pick take-a-tool narrations and pair each with the use that happens while the tool is held.

Reads the dataset's narration files once and indexes them per video (sorted by start frame), so
pairing is a forward scan from each take (``egomine.mining.pairing``): the holding ends at a put
down, put away, wash or dry of the tool, or a new take of its class; the first later narration in
that interval whose verb fits the tool as instrument (``egomine/data/tool_use_verbs.csv``) is the use,
named or not ("take knife" ... "cut onion"). Each item carries the decision and why in
``item["pairing"]``; ``egomine clips --explain`` and ``egomine run clips -v`` print them.
"""

from __future__ import annotations

import logging

from egomine import vocab
from egomine.engine.outcome import Outcome, ok
from egomine.mining.pairing import Pairer, pair_video
from egomine.types import Narration

NAME = "clips"
VERSION = 11
SCOPE = "dataset"
INPUTS = ()
PARAMS = {
    "max_use_gap_s": 120.0,  # seconds from a take's start to its paired use's start
    "tools": list(vocab.TOOLS),  # tool classes to mine (extra_tools are mined as well)
    "extra_tools": [],  # rows like egomine/data/tools.csv: {tool, nouns, affordance, parts, head}
    "extra_use_verbs": [],  # rows like egomine/data/tool_use_verbs.csv: {verb, instances, tools, ...}
    "tables": vocab.tables_sha256(),  # the package tables' hash (a key input; not meant to be set)
}
CODES = ("paired", "ended_by_release", "ended_by_clean", "ended_by_retake", "no_use_within_gap",
         "no_use_before_end")

log = logging.getLogger(__name__)


def _brief(n: Narration) -> dict:
    return {"narration_id": n.narration_id, "narration": n.narration, "verb": n.verb, "noun": n.noun,
            "all_nouns": list(n.all_nouns), "start_frame": n.start_frame, "stop_frame": n.stop_frame,
            "start_sec": n.start_sec, "stop_sec": n.stop_sec, "source": n.source}


def _selected(n: Narration, sel: dict) -> bool:
    if sel.get("videos") and n.video_id not in sel["videos"]:
        return False
    return not (sel.get("participants") and n.participant_id not in sel["participants"])


def run(ctx) -> Outcome:
    table = ctx.dataset.narrations()
    p, sel = ctx.params, ctx.params.select
    voc = vocab.default().extended(p.extra_tools, p.extra_use_verbs)
    pairer = Pairer(voc, ctx.dataset.verb_classes(), ctx.dataset.noun_classes(), p.max_use_gap_s)
    tools = (set(p.tools) | {str(t.get("tool", "")).lower() for t in p.extra_tools}) & set(sel.get("nouns") or voc.tools)
    items = []
    for video_id, rows in sorted(table.by_video().items()):
        rows = [n for n in rows if _selected(n, sel)]
        for d in pair_video(pairer, rows, tools, sel.get("verbs")):
            take, use = d.take, d.use
            log.info("%s take of %s: %s", take.narration_id, d.tool, d.why)
            item = {
                "id": take.narration_id,
                "video_id": video_id,
                "participant_id": take.participant_id,
                "tool": d.tool,
                "affordance": d.affordance(voc),
                # How its parts meet: along it ("along": axis_split) or at a round body ("round": body_split)
                "parts": voc.tools[d.tool].parts,
                "head": "solid" if voc.tools[d.tool].solid_head else "",  # no holes of its own
                "take": _brief(take),
                "use": _brief(use) if use else None,
                "pairing": d.record(),
            }
            # Human-checked contact / pre-contact frames (Ego4D FHO), where the dataset has them.
            for which, n in (("take", take), ("use", use)):
                critical = ctx.dataset.critical_frames(video_id, n) if n else None
                if critical:
                    item[which]["critical_frames"] = critical
            items.append(item)
    if sel.get("max_items"):
        items = items[: sel["max_items"]]
    counts = {c: sum(it["pairing"]["code"] == c for it in items) for c in CODES}
    return ok({"items": items, "problems": [str(p) for p in table.problems]},
              items=len(items), without_use=sum(it["use"] is None for it in items),
              narration_problems=len(table.problems), **counts)
