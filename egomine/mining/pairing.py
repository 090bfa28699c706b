"""Pair a take of a tool with the use that happens while the tool is held.

A take starts holding the tool; a release of it (put down, put away, throw, drop, hang), a clean of it
(wash, rinse, wipe, dry) or a new take of the same tool class ends the holding. A use is a later
narration inside that interval whose verb fits the tool as instrument (``egomine/data``), whether or
not it names the tool: "take knife" ... "cut onion". It is not a use when the narration names the tool
as its target or receptacle ("pour water into cup", "cut knife"), names another instrument ("stir
with spatula", another spoon), or when another object taken since is the likelier instrument (a
spatula taken later for a stir; for a pour, anything taken since that the narration does not
name as the receptacle: the kettle, the milk). The first use within ``max_gap_s`` of the take wins.

Roles come from the narration's words: a noun after "with/using/by" is the instrument, after
"into/in/onto/on/to/over" the receptacle, after "from/off/out of" the source, otherwise the object;
of two nouns in a row the last is the head ("frying pan" is a pan, "pan lid" a lid). A release with
no object ("put in drawer") releases the last thing taken, unless its noun is one the class file
files as food or material ("put in sugar", "put on oven mitt": what is put, not where). Where the
verb column names a verb neither table knows, the narration's first word is its verb, for a use. A
narration that names the held tool as its instrument ("pick up cream with knife") or as the measure
of what it carries ("put spoon of sugar in cup") is its use, whatever the verb.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field

from egomine import vocab as _vocab
from egomine.io.ego4d import lemma
from egomine.types import Narration
from egomine.vocab import VerbRow, Vocabulary

PREPOSITIONS = {
    "with": "instrument", "using": "instrument", "by": "instrument",
    "into": "receptacle", "in": "receptacle", "inside": "receptacle", "onto": "receptacle",
    "on": "receptacle", "to": "receptacle", "over": "receptacle", "under": "receptacle", "at": "receptacle",
    "from": "source", "off": "source", "out": "source",
}
PARTICLES = frozenset("down up back away around together again aside apart".split())
SOFT_PARTICLES = frozenset("off out over".split())  # particles right after the verb, else prepositions
SKIP = frozenset(
    "a an the some his her its their this that these those another other of and or one two three four five "
    "both all each few more remaining still continue continuing keep then also just".split())
PRONOUNS = frozenset("it them they".split())
# EPIC-100 noun categories of things put in or on something, never what they are put into.
PUT_CATEGORIES = frozenset({"vegetables", "fruits and nuts", "meat and substitute", "prepared food",
                            "baked goods and grains", "dairy and eggs", "spices and herbs and sauces", "drinks",
                            "materials", "cleaning equipment and material"})
MAX_REJECTED = 5


@dataclass(frozen=True)
class Mention:
    word: str
    role: str  # object | instrument | receptacle | source | measure ("spoon of sugar": what it carries)
    tool: str | None  # the tool class the word names, if any
    mine: bool = False  # names the held tool itself (not another object of its class)


@dataclass(frozen=True)
class Parsed:
    mentions: tuple[Mention, ...]
    pronoun: bool  # "put it on the plate"

    def of(self, tool: str) -> list[Mention]:
        return [m for m in self.mentions if m.mine and m.tool == tool]

    @property
    def has_object(self) -> bool:
        return self.pronoun or any(m.role == "object" for m in self.mentions)


@dataclass
class Decision:
    """What pairing decided for one take, and why (``record()`` is what the clips item carries)."""

    take: Narration
    tool: str
    use: Narration | None = None
    row: VerbRow | None = None
    code: str = "no_use_before_end"  # paired | ended_by_release | ended_by_clean | ended_by_retake | no_use_*
    why: str = ""
    ended_by: Narration | None = None
    rejected: list[tuple[str, str]] = field(default_factory=list)

    def affordance(self, vocab: Vocabulary) -> str:
        return (self.row.affordance if self.row else None) or vocab.tools[self.tool].affordance

    def record(self) -> dict:
        gap = round(self.use.start_sec - self.take.start_sec, 3) if self.use else None
        return {"code": self.code, "why": self.why, "use": self.use.narration_id if self.use else None,
                "use_verb": self.row.verb if self.row else None, "gap_s": gap,
                "ended_by": self.ended_by.narration_id if self.ended_by else None,
                "rejected": [{"id": i, "why": w} for i, w in self.rejected]}


def _key(table, class_id: int, raw: str) -> str:
    """The class key of a raw word (the dataset's class file), or the lowercased word without one."""
    if table is not None:
        cid = class_id if class_id is not None and class_id >= 0 and class_id in table.keys else table.id_of(raw)
        if cid is not None:
            return table.key(cid)
    return raw.strip().lower()


class Pairer:
    """Pairing over one dataset's narrations: the vocabulary and the dataset's class files."""

    def __init__(self, vocab: Vocabulary, verbs=None, nouns=None, max_gap_s: float = 120.0):
        self.vocab, self.verbs, self.nouns, self.max_gap_s = vocab, verbs, nouns, max_gap_s

    # -- words --------------------------------------------------------------------------------
    def verb(self, n: Narration) -> tuple[str | None, VerbRow | None]:
        """(holding role, use row) of the narration's verb. Where the verb column names a verb neither
        table knows, the narration's own first word is read as its verb, for a use only: EPIC files
        "use spoon to squeeze out" under squeeze-out and "scoop potatoes onto tray" under bake."""
        found = self.vocab.classify(n.verb, _key(self.verbs, n.verb_class, n.verb) if self.verbs is not None else None)
        if found != (None, None):
            return found
        first = re.match(r"[a-z]+", n.narration.strip().lower())
        word = lemma(first.group(0)) if first else ""
        if not word or word == n.verb.strip().lower().split("-", 1)[0]:
            return found
        return None, self.vocab.classify(word, _key(self.verbs, -1, word) if self.verbs is not None else None)[1]

    def noun_tool(self, raw: str, class_id: int = -1) -> str | None:
        """The tool a noun names: through its class key where the class file knows it (exactly:
        EPIC's ``pan:dust`` is no pan), else by the word or its head."""
        if self.nouns is not None:
            cid = class_id if class_id is not None and class_id >= 0 and class_id in self.nouns.keys \
                else self.nouns.id_of(raw)
            if cid is not None:
                return self.vocab.tool_of(self.nouns.key(cid), exact=True)
        return self.vocab.tool_of(raw)

    def nouns_of(self, n: Narration) -> list[tuple[str, str | None]]:
        """(class key, tool) of the narration's nouns, first noun first."""
        raws = [(n.noun, n.noun_class)] + [
            (raw, n.all_noun_classes[i] if i < len(n.all_noun_classes) else -1) for i, raw in enumerate(n.all_nouns)]
        return [(_key(self.nouns, c, r), self.noun_tool(r, c)) for r, c in raws if r]

    def take_tool(self, n: Narration) -> str | None:
        nouns = self.nouns_of(n)
        return nouns[0][1] if nouns else None

    def _specific(self, raw: str, tool: str) -> bool:
        """A raw noun that names one kind of the tool class ('saucepan', 'pan:frying'), not the class."""
        r = raw.strip().lower()
        return self.nouns is not None and r not in (tool, _key(self.nouns, -1, r))

    def _same_object(self, take: Narration, later: Narration, tool: str) -> bool:
        """False when every noun of ``later`` naming the tool class names another kind of it
        ("take frying pan" ... "saucepan")."""
        if not self._specific(take.noun, tool):
            return True
        named = [r for r in (later.noun, *later.all_nouns) if r and self.noun_tool(r) == tool]
        return not named or any(r.strip().lower() == take.noun.strip().lower() or not self._specific(r, tool)
                                for r in named)

    def parse(self, n: Narration, mine_tool: str | None = None, mine: bool = True) -> Parsed:
        """Roles of the nouns after the narration's verb; a word naming ``mine_tool`` is the held
        tool when ``mine``."""
        words = re.findall(r"[a-z][a-z'-]*|,", n.narration.lower())
        head = n.verb.strip().lower().split("-", 1)[0]
        start = next((i + 1 for i, w in enumerate(words) if w == head or lemma(w) == head
                      or (len(head) >= 4 and w.startswith(head[:-1]))), 0)
        role, just_after, pronoun, out, last = "object", True, False, [], -2
        rest = words[start:]
        for k, w in enumerate(rest):
            if w in PARTICLES or (just_after and w in SOFT_PARTICLES):
                continue
            just_after = False
            if w in PREPOSITIONS:
                role = PREPOSITIONS[w]
                continue
            if w in SKIP or w in ("c", ","):
                continue
            if w in PRONOUNS:
                pronoun = pronoun or role == "object"
                continue
            tool = self.vocab.tool_of(w, exact=True) or self.vocab.tool_of(lemma(w), exact=True)
            if tool is None and self.nouns is not None:
                cid = self.nouns.id_of(w)
                tool = self.vocab.tool_of(self.nouns.key(cid), exact=True) if cid is not None else None
            if last == k - 1:  # "pan lid": the noun before the head is a modifier, not the pan
                out[-1] = Mention(out[-1].word, out[-1].role, None)
            # "a spoon of sugar": the tool as a measure of what it carries, not the thing put.
            measure = tool is not None and k + 1 < len(rest) and rest[k + 1] == "of"
            out.append(Mention(w, "measure" if measure else role, tool, mine and tool is not None and tool == mine_tool))
            last = k
        return Parsed(tuple(out), pronoun)

    # -- pairing ------------------------------------------------------------------------------
    def decide(self, rows: Sequence[Narration], i: int, tool: str) -> Decision:
        """The decision for the take ``rows[i]`` of ``tool`` (rows: one video, sorted by start)."""
        take = rows[i]
        d = Decision(take, tool)
        later: list[tuple[Narration, list[tuple[str, str | None]]]] = []  # taken since, still held
        for n in rows[i + 1:]:
            dt = n.start_sec - take.start_sec
            if dt > self.max_gap_s:
                d.code, d.why = "no_use_within_gap", f"no fitting verb within {self.max_gap_s:g} s"
                return d
            role, row = self.verb(n)
            nouns = self.nouns_of(n)
            parsed = self.parse(n, tool, self._same_object(take, n, tool))
            acting = [m for m in parsed.of(tool) if m.role in ("instrument", "measure")]
            if acting:
                # The held tool named as what does it, whatever the verb: "pick up cream with knife",
                # "put spoon of sugar in cup" (neither a take of the cream nor a release of the spoon).
                d.use, d.row, d.code = n, row, "paired"
                d.why = (f"paired with {n.narration_id} '{n.narration}' (names the tool as "
                         f"{'its instrument' if acting[0].role == 'instrument' else 'what carries it'}) "
                         f"{dt:.1f} s after the take")
                return d
            if role == "take":
                # The first noun stands in for the taken object unless the words give the tool another
                # role: "remove it on the spoon with the cloth" takes no spoon.
                elsewhere = any(m.tool == tool and m.role != "object" for m in parsed.mentions)
                taken = ({m.tool for m in parsed.mentions if m.role == "object" and m.tool}
                         or (set() if elsewhere else {t for _, t in nouns[:1]}))
                if tool in taken:
                    return self._end(d, n, "ended_by_retake", f"a new take of a {tool}")
                later.append((n, nouns))
                continue
            if role in ("release", "clean"):
                mine = parsed.of(tool)
                if any(m.role == "object" for m in mine) or (not mine and not _other_object(parsed)
                                                             and not self._a_thing_put(parsed) and not later):
                    what = "a release" if role == "release" else "a clean"
                    return self._end(d, n, f"ended_by_{role}", f"{what} of the tool ({n.verb})")
                _release(later, parsed, nouns)
            if row is None or not row.fits(tool) or not _names_objects(row, n, nouns):
                continue
            why = self._not_a_use(row, tool, parsed, later)
            if why:
                if len(d.rejected) < MAX_REJECTED:
                    d.rejected.append((n.narration_id, why))
                continue
            d.use, d.row, d.code = n, row, "paired"
            d.why = f"paired with {n.narration_id} '{n.narration}' ({row.verb}) {dt:.1f} s after the take"
            return d
        d.why = "no fitting verb before the video's end"
        return d

    def _a_thing_put(self, parsed: Parsed) -> bool:
        """Whether a release without an object names what it puts after its preposition: a noun the
        dataset's class file files as food or material ("put in sugar", "put on oven glove") is
        what is put, not where, and the release is not of the held tool."""
        if self.nouns is None:
            return False
        for m in parsed.mentions:
            cid = self.nouns.id_of(m.word)
            if m.tool is None and cid is not None and self.nouns.categories.get(cid, "") in PUT_CATEGORIES:
                return True
        return False

    def _end(self, d: Decision, n: Narration, code: str, what: str) -> Decision:
        d.code, d.ended_by = code, n
        d.why = (f"ended by {what} at {n.narration_id} '{n.narration}' "
                 f"({n.start_sec - d.take.start_sec:.1f} s after the take) before any fitting use")
        return d

    def _not_a_use(self, row: VerbRow, tool: str, parsed: Parsed, later: list) -> str | None:
        """Why a narration whose verb fits ``tool`` is not its use, or None when it is."""
        mine = parsed.of(tool)
        if mine:
            m = mine[0]
            if m.role == "object" and not row.object_is_instrument(tool):
                return "tool is the target"
            if m.role == "receptacle":
                return "tool is the receptacle"
            if m.role == "source" and not row.object_is_instrument(tool):
                return "tool is where the object comes from"
            return None
        other = [m for m in parsed.mentions if m.role == "instrument" and m.tool is not None]
        if other:
            return f"another instrument ({other[0].word})"
        named_receptacles = {m.word for m in parsed.mentions if m.role == "receptacle"}
        for n, taken in reversed(later):
            if row.source and not any(lemma(w) in named_receptacles or w in named_receptacles
                                      for w in _words(n)):
                return f"{n.narration_id} took a likelier source"
            if any(t is not None and t != tool and row.fits(t) for _, t in taken):
                return f"{n.narration_id} took a likelier instrument"
        return None


def _names_objects(row: VerbRow, n: Narration, nouns: list[tuple[str, str | None]]) -> bool:
    """Whether the narration names one of what ``row`` must act on (its class keys or raw words,
    or their lemmas: Ego4D's "packets"); any narration where the row names nothing."""
    if not row.objects:
        return True
    words = {k for k, _ in nouns} | _words(n)
    return any(w in row.objects or lemma(w) in row.objects for w in words)


def _words(n: Narration) -> set[str]:
    return set(re.findall(r"[a-z][a-z'-]*", n.narration.lower()))


def _other_object(parsed: Parsed) -> bool:
    return any(m.role == "object" for m in parsed.mentions)


def _release(later: list, parsed: Parsed, nouns) -> None:
    """Drop the object a release or clean names (its first noun) from those taken since; with a
    pronoun or no object, the last taken."""
    if not later:
        return
    first = nouns[0][0] if nouns and parsed.has_object and not parsed.pronoun else None
    for j in range(len(later) - 1, -1, -1):
        if first is not None and first in {k for k, _ in later[j][1]}:
            del later[j]
            return
    if parsed.pronoun or not parsed.has_object:
        later.pop()


def pair_video(pairer: Pairer, rows: Sequence[Narration], tools: set[str], verbs_allowed=None) -> list[Decision]:
    """Decisions for every take of a tool in ``tools`` among one video's rows (sorted by start)."""
    out = []
    for i, n in enumerate(rows):
        key = _key(pairer.verbs, n.verb_class, n.verb)
        if not (_vocab.is_take(key) or _vocab.is_take(n.verb)):
            continue
        if verbs_allowed and key not in verbs_allowed and n.verb not in verbs_allowed:
            continue
        tool = pairer.take_tool(n)
        if tool is None or tool not in tools:
            continue
        out.append(pairer.decide(rows, i, tool))
    return out


def format_decisions(items: Sequence[dict]) -> str:
    """One line per take of the clips items: id, tool, decision and why (``egomine clips --explain``)."""
    lines = []
    for it in items:
        p = it.get("pairing") or {}
        take = it.get("take") or {}
        rej = "; ".join(f"{r['id']}: {r['why']}" for r in p.get("rejected", []))
        lines.append(f"{it['id']:<16} {it['tool']:<11} {p.get('code', '?'):<18} '{take.get('narration', '')}': "
                     f"{p.get('why', '')}" + (f" [not a use: {rej}]" if rej else ""))
    return "\n".join(lines)


def summarize(items: Sequence[dict]) -> str:
    """How many takes ended each way: 'N takes of tools: paired 12, ended_by_release 30, ...'."""
    counts: dict[str, int] = {}
    for it in items:
        code = (it.get("pairing") or {}).get("code", "?")
        counts[code] = counts.get(code, 0) + 1
    return f"{len(items)} takes of tools: " + ", ".join(f"{c} {k}" for c, k in sorted(counts.items()))
