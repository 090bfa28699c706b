"""clips: pick take-a-tool narrations and pair each with the nearest following use of that tool.

Reads the dataset's narration files once and indexes them per video (sorted by start frame), so
pairing is a forward scan from each take, never a rescan of the whole table per video.
"""

from __future__ import annotations

from egomine import vocab
from egomine.engine.outcome import Outcome, ok
from egomine.types import Narration

NAME = "clips"
VERSION = 2
SCOPE = "dataset"
INPUTS = ()
PARAMS = {
    "max_use_gap_s": 120.0,  # seconds from a take's start to its paired use's start
    "tools": list(vocab.TOOLS),  # tool classes to mine
}


def _class_key(table, class_id: int, raw: str) -> str:
    if table is not None:
        cid = class_id if class_id is not None and class_id >= 0 and class_id in table.keys else table.id_of(raw)
        if cid is not None:
            return table.key(cid)
    return raw.strip().lower()


def _nouns(n: Narration, nouns) -> list[str]:
    out = [_class_key(nouns, n.noun_class, n.noun)]
    for i, raw in enumerate(n.all_nouns):
        cid = n.all_noun_classes[i] if i < len(n.all_noun_classes) else -1
        out.append(_class_key(nouns, cid, raw))
    return out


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
    verbs, nouns = ctx.dataset.verb_classes(), ctx.dataset.noun_classes()
    sel = ctx.params.select
    tools = set(ctx.params.tools) & set(sel.get("nouns") or ctx.params.tools)
    items, unpaired = [], 0
    for video_id, rows in sorted(table.by_video().items()):
        rows = [n for n in rows if _selected(n, sel)]
        for i, take in enumerate(rows):
            verb = _class_key(verbs, take.verb_class, take.verb)
            if not (vocab.is_take(verb) or vocab.is_take(take.verb)):
                continue
            if sel.get("verbs") and verb not in sel["verbs"] and take.verb not in sel["verbs"]:
                continue
            tool = next((t for t in map(vocab.tool_of, _nouns(take, nouns)[:1]) if t), None)
            if tool is None or tool not in tools:
                continue
            use, affordance = None, None
            for later in rows[i + 1:]:
                if later.start_sec - take.start_sec > ctx.params.max_use_gap_s:
                    break
                uverb = _class_key(verbs, later.verb_class, later.verb)
                if tool in {vocab.tool_of(x) for x in _nouns(later, nouns)}:
                    affordance = vocab.use_affordance(uverb, tool) or vocab.use_affordance(later.verb, tool)
                    if affordance:
                        use = later
                        break
            unpaired += use is None
            item = {
                "id": take.narration_id,
                "video_id": video_id,
                "participant_id": take.participant_id,
                "tool": tool,
                "affordance": affordance or vocab.TOOL_AFFORDANCE[tool],
                "take": _brief(take),
                "use": _brief(use) if use else None,
            }
            # Human-checked contact / pre-contact frames (Ego4D FHO), where the dataset has them.
            for which, n in (("take", take), ("use", use)):
                critical = ctx.dataset.critical_frames(video_id, n) if n else None
                if critical:
                    item[which]["critical_frames"] = critical
            items.append(item)
    if sel.get("max_items"):
        items = items[: sel["max_items"]]
    return ok({"items": items, "problems": [str(p) for p in table.problems]},
              items=len(items), without_use=unpaired, narration_problems=len(table.problems))
