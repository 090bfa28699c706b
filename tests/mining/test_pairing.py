"""Pairing a take with the use that happens while the tool is held (egomine.mining.pairing)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from egomine import vocab
from egomine.errors import EgomineError, InputError
from egomine.io.ego4d import read_ego4d_narrations
from egomine.io.epic import ClassTable, read_classes, read_narrations
from egomine.mining.pairing import Pairer, format_decisions, pair_video, summarize
from egomine.types import Narration

REPO = Path(__file__).resolve().parents[2]
EPIC = REPO / ".." / "shared" / "formats" / "epic100"
LABELS = Path(__file__).parent / "data" / "epic_val_pairing_labels.csv"
RELEASE_CLASSES = {1, 5, 13, 59}  # EPIC-100 put, insert, throw, drop

# A few EPIC-100 classes (real ids and keys), enough to resolve the rows below as a class file does.
VERBS = ClassTable({0: "take", 1: "put", 2: "wash", 7: "cut", 9: "pour", 10: "mix", 3: "open"},
                   {0: ["pick-up", "grab"], 1: ["put-down", "place"], 2: ["rinse"], 7: ["slice", "chop"],
                    9: ["pour-into"], 10: ["stir"], 3: []}, dict.fromkeys((0, 1, 2, 3, 7, 9, 10), ""))
NOUNS = ClassTable({1: "spoon", 4: "knife", 5: "pan", 13: "cup", 20: "spatula", 27: "water", 44: "kettle"},
                   {1: ["teaspoon", "spoon:wooden"], 4: [], 5: ["saucepan", "pan:frying"], 13: ["mug"],
                    20: [], 27: [], 44: []}, dict.fromkeys((1, 4, 5, 13, 20, 27, 44), ""))


def rows(*specs) -> list[Narration]:
    """Narrations of one video from (seconds, text, verb, nouns...) tuples; ids V_0, V_1, ..."""
    out = []
    for i, (t, text, verb, *nouns) in enumerate(specs):
        out.append(Narration(narration_id=f"V_{i}", video_id="V", participant_id="P", start_frame=int(t * 50) + 1,
                             stop_frame=int(t * 50) + 40, start_sec=float(t), stop_sec=t + 0.8, narration=text,
                             verb=verb, verb_class=-1, noun=nouns[0] if nouns else "", noun_class=-1,
                             all_nouns=tuple(nouns)))
    return out


def decide(rs, *, classes: bool = False, gap: float = 120.0, voc=None):
    pairer = Pairer(voc or vocab.default(), VERBS if classes else None, NOUNS if classes else None, gap)
    return {d.take.narration_id: d for d in pair_video(pairer, rs, set(vocab.TOOLS))}


def test_a_use_that_does_not_name_the_tool_pairs():
    d = decide(rows((0, "take knife", "take", "knife"), (2, "open fridge", "open", "fridge"),
                    (5, "cut onion", "cut", "onion"), (9, "put down knife", "put-down", "knife")))["V_0"]
    assert (d.code, d.use.narration_id, d.affordance(vocab.default())) == ("paired", "V_2", "cut")
    assert d.record()["gap_s"] == 5.0 and "V_2" in d.why


@pytest.mark.parametrize("tool,use,target", [("knife", "cut", "onion"), ("knife", "slice", "bread"),
                                              ("spoon", "scoop", "food"), ("spoon", "stir", "food"),
                                              ("spatula", "mix", "onion"), ("fork", "mix", "meat"),
                                              ("mug", "pour", "water"), ("cup", "pour", "water"),
                                              ("fork", "break-up", "fish"), ("fork", "serve", "rice")])
@pytest.mark.parametrize("between", [None, ("open", "fridge"), ("wash", "hand")])
def test_epic_style_scripts_pair_take_and_use(tool, use, target, between):
    # The synthetic `wild` preset's script: the use names its target only, the put-down follows.
    specs = [(0, f"take {tool}", "take", tool)]
    if between:
        specs.append((1.5, " ".join(between), *between))
    specs += [(3, f"{use} {target}", use, target), (6, f"put down {tool}", "put-down", tool)]
    d = decide(rows(*specs))["V_0"]
    assert (d.code, d.use.narration) == ("paired", f"{use} {target}")


def test_a_use_that_names_the_tool_as_instrument_still_pairs():
    d = decide(rows((0, "pick up spoon", "pick-up", "spoon"), (3, "scoop food with spoon", "scoop", "food", "spoon")))
    assert d["V_0"].use.narration_id == "V_1" and d["V_0"].affordance(vocab.default()) == "scoop"


def test_no_pair_crosses_a_put_down_wash_or_new_take_of_the_tool():
    for end, code in [((4, "put down spatula", "put-down", "spatula"), "ended_by_release"),
                      ((4, "put spatula in drawer", "put-in", "spatula", "drawer"), "ended_by_release"),
                      ((4, "rinse spatula", "rinse", "spatula"), "ended_by_clean"),
                      ((4, "take spatula", "take", "spatula"), "ended_by_retake")]:
        d = decide(rows((0, "take spatula", "take", "spatula"), end, (9, "stir food", "stir", "food")))["V_0"]
        assert (d.code, d.use, d.ended_by.narration_id) == (code, None, "V_1"), end


def test_a_put_with_no_object_releases_the_last_thing_taken():
    # "put them on the plate" after the take ends it; after another take it releases that instead.
    d = decide(rows((0, "take knife and fork", "take", "knife", "fork"), (3, "put them on the plate", "put-on", "plate"),
                    (6, "cut bread", "cut", "bread")))
    assert d["V_0"].code == "ended_by_release"
    d = decide(rows((0, "take knife", "take", "knife"), (2, "take onion", "take", "onion"),
                    (3, "put it on board", "put-on", "board"), (6, "cut onion", "cut", "onion")))
    assert d["V_0"].use.narration_id == "V_3"


def test_the_head_of_a_compound_is_what_is_put_down():
    # "pan lid" is a lid; "bits" is an object of its own, not a put-down with none.
    d = decide(rows((0, "pick up pan", "pick-up", "pan"), (2, "put down pan lid", "put-down", "lid"),
                    (4, "throw away bits", "throw", "bit"), (6, "drain pasta", "drain", "pasta")))["V_0"]
    assert d.use.narration_id == "V_3"
    d = decide(rows((0, "take rolling pin", "take", "pin:rolling"), (2, "roll dough", "roll", "dough")))["V_0"]
    assert (d.tool, d.use.narration_id) == ("rolling_pin", "V_1")


def test_the_tool_as_target_or_receptacle_is_not_a_use():
    d = decide(rows((0, "take cup", "take", "cup"), (3, "pour washing up liquid into cup", "pour-into", "liquid", "cup"),
                    (8, "pour water from cup", "pour", "water", "cup")))["V_0"]
    assert d.use.narration_id == "V_2" and d.rejected == [("V_1", "tool is the receptacle")]
    d = decide(rows((0, "take mug", "take", "mug"), (2, "empty mug into sink", "empty", "mug", "sink")))["V_0"]
    assert d.use.narration_id == "V_1"  # a container's own emptying is its use


def test_another_object_of_the_same_class_is_not_the_held_one():
    # The kettle, taken after the frying pan, is where the water comes from.
    d = decide(rows((0, "take frying pan", "take", "pan:frying"), (2, "take kettle", "take", "kettle"),
                    (4, "pour water into saucepan", "pour-into", "water", "saucepan")), classes=True)["V_0"]
    assert d.use is None and "likelier source" in d.rejected[0][1]
    d = decide(rows((0, "take wooden spoon", "take", "spoon:wooden"),
                    (2, "stir soup with teaspoon", "stir", "soup", "teaspoon"),
                    (4, "stir soup", "stir", "soup")), classes=True)["V_0"]
    assert d.use.narration_id == "V_2" and d.rejected == [("V_1", "another instrument (teaspoon)")]


def test_a_tool_taken_later_that_fits_the_verb_takes_the_use():
    d = decide(rows((0, "take spoon", "take", "spoon"), (2, "take spatula", "take", "spatula"),
                    (4, "stir food", "stir", "food")))
    assert d["V_0"].use is None and d["V_1"].use.narration_id == "V_2"
    d = decide(rows((0, "take cup", "take", "cup"), (2, "pour water into bowl", "pour-into", "water", "bowl")))
    assert d["V_0"].use.narration_id == "V_1"  # nothing else in hand: the cup is the source


def test_only_uses_within_the_gap_pair():
    rs = rows((0, "take knife", "take", "knife"), (130, "cut bread", "cut", "bread"))
    assert decide(rs)["V_0"].code == "no_use_within_gap"
    assert decide(rs, gap=200.0)["V_0"].use.narration_id == "V_1"
    assert decide(rows((0, "take knife", "take", "knife")))["V_0"].code == "no_use_before_end"


def test_class_files_resolve_raw_verbs_and_nouns():
    rs = rows((0, "grab mug", "grab", "mug"), (2, "place mug on counter", "place", "mug", "counter"),
              (4, "pick up teaspoon", "pick-up", "teaspoon"), (6, "chop onion", "chop", "onion"),
              (8, "stir coffee", "stir", "coffee"))
    d = decide(rs, classes=True)
    assert (d["V_0"].tool, d["V_0"].code) == ("cup", "ended_by_release")
    assert (d["V_2"].tool, d["V_2"].use.narration_id) == ("spoon", "V_4")  # chop does not fit a spoon


def test_ego4d_narrations_pair_through_the_same_rule(tmp_path):
    texts = ["#C C picks a knife from the table", "#C C opens the fridge", "#C C cuts the onion",
             "#C C puts the knife on the table", "#C C picks a spoon", "#C C keeps the spoon in the sink",
             "#C C stirs the soup", "#C C picks the spatula", "#C C stirs the soup with the spatula"]
    entries = [{"narration_text": t, "timestamp_sec": 2.0 * k, "timestamp_frame": 60 * k} for k, t in enumerate(texts)]
    (tmp_path / "n.json").write_text(json.dumps({"vid1": {"narration_pass_1": {"narrations": entries}}}))
    rs = read_ego4d_narrations(tmp_path / "n.json").by_video()["vid1"]
    d = {x.take.narration: x for x in pair_video(Pairer(vocab.default()), rs, set(vocab.TOOLS))}
    assert d["picks a knife from the table"].use.narration == "cuts the onion"
    assert d["picks a spoon"].code == "ended_by_release"
    assert d["picks the spatula"].use.narration == "stirs the soup with the spatula"


def test_explain_names_each_take_and_its_decision():
    d = decide(rows((0, "take knife", "take", "knife"), (3, "cut onion", "cut", "onion")))["V_0"]
    text = format_decisions([{"id": "V_0", "tool": "knife", "take": {"narration": "take knife"}, "pairing": d.record()}])
    assert text.startswith("V_0") and "paired" in text and "cut onion" in text


def test_a_pour_while_a_spoon_is_held_is_not_its_use():
    # EPIC's "pour salt" pours from the salt's own container; the spoon then stirs.
    d = decide(rows((0, "take spoon", "take", "spoon"), (2, "pour salt", "pour", "salt"),
                    (4, "stir salt", "stir", "salt"), (6, "put down spoon", "put-down", "spoon")))["V_0"]
    assert (d.code, d.use.narration_id) == ("paired", "V_2")


@pytest.mark.parametrize("classes", [False, True])
def test_a_take_that_gives_the_tool_another_role_is_no_new_take(classes):
    # EPIC classes "remove-on" as a take; here the spoon is where the cloth wipes, not what is taken.
    d = decide(rows((0, "take the spoon", "take", "spoon"),
                    (1, "remove it on the spoon with the cloth", "remove-on", "spoon", "cloth"),
                    (4, "stir the garlic", "stir", "garlic")), classes=classes)["V_0"]
    assert (d.code, d.use.narration_id) == ("paired", "V_2")
    d = decide(rows((0, "take spoon", "take", "spoon"), (1, "take spoon", "take", "spoon"),
                    (4, "stir the garlic", "stir", "garlic")), classes=classes)["V_0"]
    assert d.code == "ended_by_retake"


@pytest.mark.parametrize("classes", [False, True])
def test_the_narrations_first_word_is_its_verb_where_the_verb_column_names_none_known(classes):
    # Real EPIC rows: "use spoon to squeeze out" filed as squeeze-out, "scoop potatoes ..." as bake.
    d = decide(rows((0, "get spoon", "get", "spoon"), (2, "squeeze plastic bag", "squeeze", "bag"),
                    (5, "use spoon to squeeze out", "squeeze-out", "spoon")), classes=classes)["V_0"]
    assert (d.code, d.use.narration_id) == ("paired", "V_2")
    d = decide(rows((0, "pick up spatula", "pick-up", "spatula"),
                    (3, "scoop potatoes onto baking tray", "bake", "potato:scoop", "tray")), classes=classes)["V_0"]
    assert (d.code, d.use.narration_id) == ("paired", "V_1")
    # Only a use is read so: a first word that is a release or a take ends nothing.
    d = decide(rows((0, "pick up spatula", "pick-up", "spatula"), (1, "put spatula aside", "look", "spatula"),
                    (3, "stir onion", "stir", "onion")), classes=classes)["V_0"]
    assert (d.code, d.use.narration_id) == ("paired", "V_2")
    # Where the verb column's verb is known, it decides: "open tap" filed as turn-on is no packaging.
    d = decide(rows((0, "pick up knife", "pick-up", "knife"), (1, "open tap", "turn-on", "tap"),
                    (3, "put down knife", "put-down", "knife")), classes=classes)["V_0"]
    assert d.use is None


def test_a_put_of_food_or_a_glove_does_not_release_the_held_tool():
    # Real rows: "grab spoon / put on oven mitt / spoon salmon", "pick up teaspoon / put in sugar / stir".
    # EPIC files sugar and gloves as food and material: what is put, not where the tool goes.
    nouns = ClassTable({1: "spoon", 30: "sugar", 31: "glove", 32: "drawer", 33: "salmon"},
                       {1: ["teaspoon"], 30: [], 31: ["mitt:oven", "mitt"], 32: [], 33: []},
                       {1: "cutlery", 30: "spices and herbs and sauces", 31: "materials", 32: "furniture",
                        33: "meat and substitute"})
    pairer = Pairer(vocab.default(), VERBS, nouns)

    def use_of(*specs):
        (d,) = pair_video(pairer, rows(*specs), set(vocab.TOOLS))
        return d.use.narration_id if d.use else d.code

    assert use_of((0, "pick up teaspoon", "pick-up", "teaspoon"), (2, "put in sugar", "put-in", "sugar"),
                  (4, "stir coffee", "stir", "coffee")) == "V_2"
    assert use_of((0, "grab spoon", "grab", "spoon"), (1, "put on oven mitt", "put-on", "mitt:oven"),
                  (3, "spoon salmon", "spoon", "salmon")) == "V_2"
    # Where the noun is where things go, the release with no object is still the tool's.
    assert use_of((0, "pick up teaspoon", "pick-up", "teaspoon"), (2, "put in drawer", "put-in", "drawer"),
                  (4, "stir coffee", "stir", "coffee")) == "ended_by_release"


@pytest.mark.parametrize("classes", [False, True])
def test_the_held_tool_named_as_what_does_it_is_its_use_whatever_the_verb(classes):
    # Real rows: "pick up knife / pick up cream with knife / spread cream": the second pick-up is the
    # knife scooping, not a take of the cream by hand.
    d = decide(rows((0, "pick up knife", "pick-up", "knife"), (2, "pick up cream with knife", "pick-up", "cream", "knife"),
                    (4, "spread cream", "spread", "cream")), classes=classes)["V_0"]
    assert (d.code, d.use.narration_id) == ("paired", "V_1") and "instrument" in d.why
    # "pick up spoon / put spoon of sugar in cup / stir tea": a spoonful carried, not the spoon put away.
    d = decide(rows((0, "pick up spoon", "pick-up", "spoon"), (2, "put spoon of sugar in cup", "put-in", "spoon:sugar", "cup"),
                    (4, "stir tea", "stir", "tea")), classes=classes)["V_0"]
    assert (d.code, d.use.narration_id) == ("paired", "V_1")
    # The spoon put in the cup is still a release, and another instrument is not the held one.
    d = decide(rows((0, "pick up spoon", "pick-up", "spoon"), (2, "put spoon in cup", "put-in", "spoon", "cup"),
                    (4, "stir tea", "stir", "tea")), classes=classes)["V_0"]
    assert d.code == "ended_by_release"
    d = decide(rows((0, "pick up spoon", "pick-up", "spoon"), (2, "pick up cream with knife", "pick-up", "cream", "knife"),
                    (4, "put down spoon", "put-down", "spoon")), classes=classes)["V_0"]
    assert d.use is None


@pytest.mark.parametrize("classes", [False, True])
def test_scissors_open_a_bag_by_cutting_it_not_a_drawer(classes):
    # The row's `objects`: an "open" is the scissors' use only where it names packaging.
    d = decide(rows((0, "pick up scissors", "pick-up", "scissors"), (1, "open drawer", "open", "drawer"),
                    (2, "open pasta bag", "open", "bag:pasta"), (4, "put down scissors", "put-down", "scissors")),
               classes=classes)["V_0"]
    assert (d.code, d.use.narration_id, d.affordance(vocab.default())) == ("paired", "V_2", "cut")
    d = decide(rows((0, "pick up knife", "pick-up", "knife"), (1, "open leek packaging", "open", "packaging:leek")),
               classes=classes)["V_0"]
    assert (d.code, d.use.narration_id, d.affordance(vocab.default())) == ("paired", "V_1", "cut")
    d = decide(rows((0, "pick up scissors", "pick-up", "scissors"), (1, "open drawer", "open", "drawer"),
                    (3, "put down scissors", "put-down", "scissors")), classes=classes)["V_0"]
    assert d.use is None and d.code == "ended_by_release"


def test_extra_use_verbs_extend_the_table_without_code():
    voc = vocab.default().extended(use_verbs=[{"verb": "whittle", "tools": "knife", "affordance": "cut"}])
    rs = rows((0, "take knife", "take", "knife"), (3, "whittle stick", "whittle", "stick"))
    assert decide(rs)["V_0"].use is None and decide(rs, voc=voc)["V_0"].use.narration_id == "V_1"
    # An extra row may name what the verb must act on, as the package's rows do.
    voc = vocab.default().extended(use_verbs=[{"verb": "whittle", "tools": "knife", "affordance": "cut",
                                               "objects": "stick branch"}])
    assert decide(rs, voc=voc)["V_0"].use.narration_id == "V_1"
    rs = rows((0, "take knife", "take", "knife"), (3, "whittle soap", "whittle", "soap"))
    assert decide(rs, voc=voc)["V_0"].use is None
    with pytest.raises(EgomineError, match=r"extra_use_verbs\[0\]: .*affordance 'slash'"):
        vocab.default().extended(use_verbs=[{"verb": "whittle", "tools": "knife", "affordance": "slash"}])
    with pytest.raises(EgomineError, match=r"extra_use_verbs\[0\]: unknown tool"):
        vocab.default().extended(use_verbs=[{"verb": "whittle", "tools": "sabre"}])


def test_a_bad_table_row_names_its_file_and_line(tmp_path):
    for name in ("tools.csv", "tool_use_verbs.csv", "holding_verbs.csv"):
        (tmp_path / name).write_bytes((vocab.DATA / name).read_bytes())
    with open(tmp_path / "tools.csv", "a") as f:
        f.write("sabre,,sabre,slash,,\n")
    n = len((tmp_path / "tools.csv").read_text().splitlines())
    with pytest.raises(InputError, match=rf"tools.csv:{n}: .*slash"):
        vocab.load_vocabulary(tmp_path)


def test_an_edited_table_changes_the_hash_the_clips_key_includes(tmp_path):
    for name in ("tools.csv", "tool_use_verbs.csv", "holding_verbs.csv"):
        (tmp_path / name).write_bytes((vocab.DATA / name).read_bytes())
    assert vocab.tables_sha256(tmp_path) == vocab.tables_sha256()
    with open(tmp_path / "tool_use_verbs.csv", "a") as f:
        f.write("-1,whittle,whittle,knife,cut,,,\n")
    assert vocab.tables_sha256(tmp_path) != vocab.tables_sha256()
    assert vocab.load_vocabulary(tmp_path).classify("whittle")[1].fits("knife")


def test_the_package_tables_keep_the_names_other_modules_use():
    assert vocab.TOOLS[:13] == ("knife", "cup", "scissors", "hammer", "fork", "screwdriver", "spatula", "ladle",
                                "pan", "shovel", "spoon", "drill", "trowel")
    assert {"peeler", "grater", "whisk", "tongs", "masher", "rolling_pin", "brush"} <= set(vocab.TOOLS)
    assert set(vocab.TOOL_AFFORDANCE.values()) <= set(vocab.AFFORDANCES)
    assert vocab.use_affordance("cut", "knife") == "cut" and vocab.use_affordance("cut", "spoon") is None
    assert vocab.is_take("pick-up") and not vocab.is_take("take-out") and vocab.tool_of("knife:bread") == "knife"


# -- the real EPIC-100 validation narrations ----------------------------------------------------
def _epic():
    if not (EPIC / "EPIC_100_validation.csv").is_file():
        pytest.skip(f"the real EPIC-100 validation narrations are not at {EPIC.resolve()} (../shared/formats/epic100)")
    table = read_narrations(EPIC / "EPIC_100_validation.csv")
    verbs, nouns = read_classes(EPIC / "EPIC_100_verb_classes.csv"), read_classes(EPIC / "EPIC_100_noun_classes.csv")
    pairer = Pairer(vocab.default(), verbs, nouns)
    by_video = table.by_video()
    return pairer, by_video, {d.take.narration_id: d for rs in by_video.values()
                              for d in pair_video(pairer, rs, set(vocab.TOOLS))}


def test_pairing_on_hand_labelled_real_takes():
    _, _, decisions = _epic()
    with open(LABELS) as f:
        labels = list(csv.DictReader(line for line in f if not line.startswith("#")))
    assert len(labels) >= 80 and {lab["set"] for lab in labels} == {"dev", "heldout", "heldout2", "heldout3", "heldout4", "heldout5", "heldout6", "heldout7", "heldout8"}
    assert len({lab["take_id"] for lab in labels}) == len(labels)  # each take labelled once
    made = correct = wanted = 0
    for lab in labels:  # dev and held-out together
        d = decisions[lab["take_id"]]  # every labelled take is a take of a tool
        got = d.use.narration_id if d.use else ""
        made, wanted = made + bool(got), wanted + bool(lab["use_id"])
        correct += bool(got) and got == lab["use_id"]
    precision, recall = correct / made, correct / wanted
    assert precision >= 0.9 and recall >= 0.8, (precision, recall)


def test_no_real_pair_crosses_a_put_down_of_its_tool():
    pairer, by_video, decisions = _epic()
    paired = [d for d in decisions.values() if d.use]
    assert len(paired) > 100
    for d in paired:
        rs = by_video[d.take.video_id]
        between = rs[rs.index(d.take) + 1: rs.index(d.use)]
        crossed = [n.narration_id for n in between
                   if n.verb_class in RELEASE_CLASSES and pairer.noun_tool(n.noun, n.noun_class) == d.tool]
        assert not crossed, (d.take.narration_id, d.use.narration_id, crossed)


def test_tool_classes_match_the_real_epic_noun_classes():
    if not (EPIC / "EPIC_100_noun_classes.csv").is_file():
        pytest.skip(f"the real EPIC-100 class files are not at {EPIC.resolve()}")
    nouns = read_classes(EPIC / "EPIC_100_noun_classes.csv")
    for t in vocab.default().tools.values():
        if t.epic_class is not None:
            assert vocab.default().tool_of(nouns.key(t.epic_class), exact=True) == t.name


# -- any sequence ---------------------------------------------------------------------------------
WORDS = [("take", "take"), ("put down", "put-down"), ("wash", "wash"), ("cut", "cut"), ("stir", "stir"),
         ("pour", "pour"), ("open", "open"), ("put", "put-in")]
NOUNS_ANY = ["knife", "spoon", "cup", "onion", "water", "drawer", "it", ""]


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(WORDS), st.sampled_from(NOUNS_ANY), st.sampled_from(["", "into", "with"]),
                          st.sampled_from(NOUNS_ANY)), min_size=1, max_size=12))
def test_any_sequence_pairs_without_crossing_a_put_down(seq):
    specs = []
    for k, ((text, verb), noun, prep, noun2) in enumerate(seq):
        words = " ".join(w for w in (text, noun, prep, noun2 if prep else "") if w)
        specs.append((2.0 * k, words, verb, *[x for x in (noun, noun2 if prep else "") if x and x != "it"]))
    rs = rows(*specs)
    for d in decide(rs).values():
        if d.use is None:
            continue
        between = rs[rs.index(d.take) + 1: rs.index(d.use)]
        # A put-down or wash whose object is the tool ("put down knife ...", "wash knife ...").
        assert not [n for n in between if (n.narration.split() + ["", "", ""])[2 if n.verb == "put-down" else 1]
                    == d.tool and n.verb in ("put-down", "wash")]
        assert d.use.start_sec > d.take.start_sec


def test_parse_gives_each_noun_its_role_by_the_preposition_before_it():
    pairer = Pairer(vocab.default())
    (n,) = rows((0, "stir soup in pan with spoon", "stir", "soup", "pan", "spoon"))
    parsed = pairer.parse(n, "spoon")
    roles = {m.word: (m.role, m.tool, m.mine) for m in parsed.mentions}
    assert roles == {"soup": ("object", None, False), "pan": ("receptacle", "pan", False),
                     "spoon": ("instrument", "spoon", True)}
    assert not parsed.pronoun and parsed.has_object and [m.word for m in parsed.of("spoon")] == ["spoon"]
    # Of two nouns in a row the last is the head: "pan lid" is a lid, no pan.
    (n,) = rows((0, "put pan lid down", "put", "lid"))
    assert [(m.word, m.tool) for m in pairer.parse(n, "pan").mentions] == [("pan", None), ("lid", None)]
    # A pronoun object, and nothing taken as the held tool when ``mine`` is off.
    (n,) = rows((0, "put it on the plate", "put", "plate"))
    parsed = pairer.parse(n)
    assert parsed.pronoun and parsed.has_object and [m.role for m in parsed.mentions] == ["receptacle"]
    (n,) = rows((0, "wash spoon", "wash", "spoon"))
    assert pairer.parse(n, "spoon", mine=False).of("spoon") == []


def test_summarize_counts_the_takes_by_how_they_ended():
    items = [{"pairing": {"code": c}} for c in ("paired", "ended_by_release", "paired")] + [{}]
    assert summarize(items) == "4 takes of tools: ? 1, ended_by_release 1, paired 2"
