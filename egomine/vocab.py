"""Which narrations are takes of tools, which are uses of them, and what affordance each names.

One place for the word lists the method relies on (seed ch. 5.2.1, C.2: 13 tool classes; the
affordance names of the evaluation set). Raw EPIC words go through the dataset's class files
first (``grab`` -> take, ``knife:bread`` -> knife); these lists then work on class keys.
"""

from __future__ import annotations

# The seed's 13 tool classes (Table C.1).
TOOLS = ("knife", "cup", "scissors", "hammer", "fork", "screwdriver", "spatula", "ladle", "pan",
         "shovel", "spoon", "drill", "trowel")

# Verbs (class keys or raw words) that start a hand-object interaction.
TAKE_VERBS = frozenset({"take", "pick-up", "grab", "get", "fetch", "pick", "hold", "lift", "collect"})

# Affordance label names in shards; index 0 of a label map is background.
AFFORDANCES = ("grasp", "cut", "scoop", "pound", "support", "screw", "contain", "stick")

# What the functional part of each tool does when no tool-use verb says otherwise.
TOOL_AFFORDANCE = {
    "knife": "cut", "scissors": "cut", "cup": "contain", "pan": "contain", "hammer": "pound",
    "fork": "stick", "screwdriver": "screw", "drill": "screw", "spatula": "support",
    "ladle": "scoop", "spoon": "scoop", "shovel": "scoop", "trowel": "scoop",
}

# Tool-use verbs -> the tools they fit; the affordance is the verb's own unless None (then the tool's).
USE_VERBS: dict[str, tuple[str | None, frozenset[str]]] = {
    "cut": ("cut", frozenset({"knife", "scissors"})),
    "slice": ("cut", frozenset({"knife"})),
    "chop": ("cut", frozenset({"knife"})),
    "peel": ("cut", frozenset({"knife"})),
    "scoop": ("scoop", frozenset({"spoon", "ladle", "spatula", "trowel", "shovel"})),
    "stir": (None, frozenset({"spoon", "spatula", "ladle"})),
    "mix": (None, frozenset({"spoon", "spatula", "ladle"})),
    "pour": ("contain", frozenset({"cup", "pan"})),
    "fill": ("contain", frozenset({"cup", "pan"})),
    "screw": ("screw", frozenset({"screwdriver", "drill"})),
    "drill": ("screw", frozenset({"drill"})),
    "pound": ("pound", frozenset({"hammer"})),
    "hammer": ("pound", frozenset({"hammer"})),
    "stick": ("stick", frozenset({"fork"})),
    "pierce": ("stick", frozenset({"fork"})),
    "flip": ("support", frozenset({"spatula"})),
}


def tool_of(noun: str) -> str | None:
    """The tool class of a noun class key or raw noun (compound heads count: ``knife:bread``)."""
    n = noun.strip().lower()
    head = n.split(":", 1)[0]
    return head if head in TOOL_AFFORDANCE else None


def is_take(verb: str) -> bool:
    return verb.strip().lower() in TAKE_VERBS


def use_affordance(verb: str, tool: str) -> str | None:
    """The affordance a use verb exercises with ``tool``, or None if the verb does not fit it."""
    entry = USE_VERBS.get(verb.strip().lower())
    if entry is None or tool not in entry[1]:
        return None
    return entry[0] or TOOL_AFFORDANCE[tool]
