"""Which narrations are takes of tools, which release them, which use them, and what affordance each names.

The word lists are package data (``egomine/data/*.csv``, documented in their headers) so a user
extends them without code: ``tools.csv`` (tool -> the nouns that name it, its default affordance),
``tool_use_verbs.csv`` (EPIC-100 verb classes and instances -> the tools they use as instrument) and
``holding_verbs.csv`` (take / release / clean verbs). A manifest adds rows with the ``clips``
parameters ``extra_tools`` and ``extra_use_verbs`` (same columns, one mapping per row).

Raw EPIC words go through the dataset's class files first (``grab`` -> take, ``knife:bread`` ->
knife); Ego4D narrations have no class files, so the tables also list raw lemmas ("cut", "pick").
"""

from __future__ import annotations

import csv
import hashlib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

from egomine.errors import EgomineError, InputError

DATA = Path(__file__).parent / "data"

# Affordance label names in shards; index 0 of a label map is background.
AFFORDANCES = ("grasp", "cut", "scoop", "pound", "support", "screw", "contain", "stick")

# Match strength of a verb against a table row (the strongest match decides, see VerbTable.match).
EXACT, CLASS, HEAD = 3, 2, 1
PARTS = ("", "along", "round")  # tools.csv `parts`
HEADS = ("", "solid")  # tools.csv `head`


@dataclass(frozen=True)
class Tool:
    name: str
    epic_class: int | None
    nouns: tuple[str, ...]
    affordance: str
    # tools.csv `parts`: "along" (handle and head one after the other along the axis), "round" (a
    # round body with a handle standing off its side), "" (neither)
    parts: str = ""
    solid_head: bool = False  # the functional part has no holes of its own (tools.csv `head`)


@dataclass(frozen=True)
class VerbRow:
    """One row of a verb table: an EPIC verb class key with some (or all, "*") of its instances."""

    verb_class: int
    verb: str
    instances: frozenset[str]
    whole_class: bool
    role: str = "use"  # use | take | release | clean
    tools: frozenset[str] | None = None  # None: every tool
    affordance: str | None = None
    as_object: frozenset[str] | None = frozenset()  # None: every tool
    source: bool = False
    objects: frozenset[str] = frozenset()  # what the narration must name for the row to count (empty: anything)

    def fits(self, tool: str) -> bool:
        return self.tools is None or tool in self.tools

    def object_is_instrument(self, tool: str) -> bool:
        return self.as_object is None or tool in self.as_object


@dataclass
class VerbTable:
    rows: list[VerbRow] = field(default_factory=list)

    def match(self, raw: str, key: str | None = None) -> tuple[VerbRow | None, int]:
        """The row a verb matches and how strongly: its raw word listed (EXACT), its class key (the
        raw word where ``key`` is None: no class file) on a whole-class row (CLASS), or the raw
        word's head before '-' listed (HEAD)."""
        raw = raw.strip().lower()
        head = raw.split("-", 1)[0]
        key = key.strip().lower() if key else None
        best: tuple[VerbRow | None, int] = (None, 0)
        for row in self.rows:
            # A head counts where the class is unknown (key None) or is the row's own ("slice-into"
            # is a cut), not across classes ("turn-on" is no turn, "take-out" a remove).
            s = EXACT if raw in row.instances else CLASS if row.whole_class and (key or raw) == row.verb else (
                HEAD if head in row.instances and key in (None, row.verb) else 0)
            if s > best[1]:
                best = (row, s)
        return best


def _words(value: object) -> list[str]:
    if value is None:
        return []
    if isinstance(value, str):
        return value.lower().split()
    if isinstance(value, Iterable):
        return [str(v).lower() for v in value]
    raise ValueError(f"expected words, got {value!r}")


def _tool_set(value: object) -> frozenset[str] | None:
    words = _words(value)
    return None if words == ["*"] else frozenset(words)


def _int(value: object, default: int | None) -> int | None:
    text = str(value).strip() if value is not None else ""
    return int(text) if text else default


def _records(path: Path) -> Iterable[tuple[int, dict[str, str]]]:
    """(line number, row) of a CSV with '#' comment lines and a header."""
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as e:
        raise InputError(path, f"cannot read: {e}") from e
    numbered = [(i + 1, ln) for i, ln in enumerate(lines) if ln.strip() and not ln.lstrip().startswith("#")]
    if not numbered:
        raise InputError(path, "no header")
    header = next(csv.reader([numbered[0][1]]))
    for line, text in numbered[1:]:
        values = next(csv.reader([text]))
        if len(values) != len(header):
            raise InputError(path, f"expected {len(header)} fields ({','.join(header)}), got {len(values)}", line)
        yield line, dict(zip(header, values, strict=True))


def tool_from(row: Mapping[str, object]) -> Tool:
    name = str(row.get("tool") or "").strip().lower()
    if not name:
        raise ValueError("no tool name")
    affordance = str(row.get("affordance") or "").strip().lower()
    if affordance not in AFFORDANCES:
        raise ValueError(f"affordance {affordance!r} of {name!r} is not one of {', '.join(AFFORDANCES)}")
    nouns = tuple(dict.fromkeys([name, *_words(row.get("nouns"))]))
    parts = str(row.get("parts") or "").strip().lower()
    if parts not in PARTS:
        raise ValueError(f"parts {parts!r} of {name!r} is not one of 'along', 'round' or empty")
    head = str(row.get("head") or "").strip().lower()
    if head not in HEADS:
        raise ValueError(f"head {head!r} of {name!r} is neither 'solid' nor empty")
    return Tool(name, _int(row.get("epic_class"), None), nouns, affordance, parts, head == "solid")


def verb_from(row: Mapping[str, object], role: str | None = None) -> VerbRow:
    verb = str(row.get("verb") or "").strip().lower()
    if not verb:
        raise ValueError("no verb")
    words = _words(row.get("instances")) or [verb]
    role = role or str(row.get("role") or "use").strip().lower()
    if role not in ("use", "take", "release", "clean"):
        raise ValueError(f"role {role!r} is not one of use, take, release, clean")
    affordance = str(row.get("affordance") or "").strip().lower() or None
    if affordance is not None and affordance not in AFFORDANCES:
        raise ValueError(f"affordance {affordance!r} of {verb!r} is not one of {', '.join(AFFORDANCES)}")
    tools = _tool_set(row.get("tools")) if role == "use" else frozenset()
    if role == "use" and tools is not None and not tools:
        raise ValueError(f"use verb {verb!r} names no tools")
    return VerbRow(
        verb_class=_int(row.get("verb_class"), -1), verb=verb, instances=frozenset(({verb} if "*" in words else set()) | set(words) - {"*"}),
        whole_class="*" in words, role=role, tools=tools, affordance=affordance,
        as_object=_tool_set(row.get("as_object")),
        source=str(row.get("source") or "").strip().lower() in ("yes", "true", "1"),
        objects=frozenset(_words(row.get("objects"))))


def _load(path: Path, make) -> list:
    out = []
    for line, row in _records(path):
        try:
            out.append(make(row))
        except ValueError as e:
            raise InputError(path, str(e), line) from e
    return out


@dataclass
class Vocabulary:
    """The tools and verb tables pairing reads (the package's, plus any extra rows)."""

    tools: dict[str, Tool]
    use: VerbTable
    holding: VerbTable
    _alias: dict[str, str] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        for t in self.tools.values():
            for noun in t.nouns:
                self._alias.setdefault(noun, t.name)

    def tool_of(self, noun: str, exact: bool = False) -> str | None:
        """The tool a noun names: a class key or raw noun; unless ``exact``, compounds by their head
        (``knife:bread`` -> knife)."""
        n = noun.strip().lower()
        if n in self._alias:
            return self._alias[n]
        return None if exact else self._alias.get(n.split(":", 1)[0])

    def classify(self, raw: str, key: str | None = None) -> tuple[str | None, VerbRow | None]:
        """(holding role or None, use row or None) of a verb; the stronger match of the two tables
        wins ("tip-over" is listed as a pour, though EPIC files it under drop)."""
        hold, hs = self.holding.match(raw, key)
        use, us = self.use.match(raw, key)
        if us > hs:
            hold = None
        elif hs > us:
            use = None
        return (hold.role if hold else None), use

    def extended(self, tools: Iterable[Mapping] = (), use_verbs: Iterable[Mapping] = (),
                 where: str = "stages.clips") -> Vocabulary:
        """A copy with extra tools and use verbs (mappings with the CSV columns); rows are checked."""
        new_tools = dict(self.tools)
        for i, row in enumerate(tools):
            try:
                t = tool_from(row)
            except (ValueError, AttributeError) as e:
                raise EgomineError(f"{where}.extra_tools[{i}]: {e}") from e
            new_tools[t.name] = t
        rows = list(self.use.rows)
        for i, row in enumerate(use_verbs):
            try:
                v = verb_from(row, "use")
            except (ValueError, AttributeError) as e:
                raise EgomineError(f"{where}.extra_use_verbs[{i}]: {e}") from e
            unknown = sorted((v.tools or set()) - set(new_tools))
            if unknown:
                raise EgomineError(f"{where}.extra_use_verbs[{i}]: unknown tool(s) {', '.join(unknown)}")
            rows.insert(0, v)  # extra rows win ties against the package's
        return Vocabulary(new_tools, VerbTable(rows), self.holding)


def load_vocabulary(data: Path = DATA) -> Vocabulary:
    """The tables in ``data`` (default: the package's own)."""
    tools = {t.name: t for t in _load(data / "tools.csv", tool_from)}
    use = _load(data / "tool_use_verbs.csv", lambda r: verb_from(r, "use"))
    for v in use:
        unknown = sorted((v.tools or set()) - set(tools))
        if unknown:
            raise InputError(data / "tool_use_verbs.csv", f"verb {v.verb!r}: unknown tool(s) {', '.join(unknown)}")
    holding = _load(data / "holding_verbs.csv", verb_from)
    return Vocabulary(tools, VerbTable(use), VerbTable(holding))


@cache
def default() -> Vocabulary:
    return load_vocabulary()


def tables_sha256(data: Path = DATA) -> str:
    """A hash of the package's tables: stage keys that depend on them include it, so an edited
    table recomputes what it changes."""
    h = hashlib.sha256()
    for name in ("tools.csv", "tool_use_verbs.csv", "holding_verbs.csv"):
        h.update(name.encode() + b"\0" + (data / name).read_bytes() + b"\0")
    return h.hexdigest()[:16]


_V = default()

# The tool classes mined by default: the seed's 13 (Table C.1) first, then the EPIC-100 hand tools.
TOOLS = tuple(_V.tools)

# What the functional part of each tool does when no tool-use verb says otherwise.
TOOL_AFFORDANCE = {t.name: t.affordance for t in _V.tools.values()}

# Verbs (class keys or raw words) that start a hand-object interaction.
TAKE_VERBS = frozenset({"take", "pick-up", "grab", "get", "fetch", "pick", "hold", "lift", "collect"} | {
    w for r in _V.holding.rows if r.role == "take" for w in (r.verb, *r.instances)})

# Tool-use verbs (class keys and listed instances) -> (affordance or None for the tool's own, tools).
USE_VERBS: dict[str, tuple[str | None, frozenset[str]]] = {
    w: (r.affordance, r.tools if r.tools is not None else frozenset(TOOLS))
    for r in reversed(_V.use.rows) for w in (r.verb, *sorted(r.instances))}


def tool_of(noun: str) -> str | None:
    """The tool class of a noun class key or raw noun (compound heads count: ``knife:bread``)."""
    return _V.tool_of(noun)


def is_take(verb: str) -> bool:
    """Whether a verb (class key or raw word) starts holding; a raw word's head alone does not
    count (EPIC's ``take-out`` is a remove)."""
    v = verb.strip().lower()
    row, strength = _V.holding.match(v, v)
    return v in TAKE_VERBS or (row is not None and row.role == "take" and strength >= CLASS)


def use_affordance(verb: str, tool: str) -> str | None:
    """The affordance a use verb exercises with ``tool``, or None if the verb does not fit it."""
    v = verb.strip().lower()
    row = _V.classify(v, v)[1]
    if row is None or not row.fits(tool):
        return None
    return row.affordance or TOOL_AFFORDANCE.get(tool)
