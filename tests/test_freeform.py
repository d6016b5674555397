"""Free-form instructions (openmoo.freeform): the task's examples, refusals, idempotence on the
templates, a fuzz test (only InstructionError, ever), the held-out accuracy, and `moo run --strict`."""

import json
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from openmoo import freeform
from openmoo.catalog import load_catalog
from openmoo.cli import main
from openmoo.freeform import FUNCTION, benchmark, read_phrasings, understand
from openmoo.instruction import EXAMPLES, TEMPLATES, InstructionError, parse

DATA = Path(__file__).parent / "data"
# The held-out rounds, each written blind to the parser (their headers say how) and measured once before
# the parser was changed after it (README): rounds 1-5 were then used to develop the rules, so here they
# are regression checks; round 6 is the held-out estimate.
ROUNDS = [DATA / name for name in ("freeform_heldout.tsv", "freeform_heldout2.tsv", "freeform_heldout3.tsv",
                                   "freeform_heldout4.tsv", "freeform_heldout5.tsv")]
ROUNDS_MIN = 0.95  # each was at 96.3-99.3 % when the rules were finished
HELD_OUT = DATA / "freeform_heldout6.tsv"
# Measured once, with the rules finished: 268/270 = 99.3 % right, 1 refused, 1 wrong (README). 3 points of slack.
HELD_OUT_MIN = 0.963
HELD_OUT_MAX_WRONG = 5  # refusing is the designed way to fail; a wrong parse is the one to avoid


@pytest.mark.parametrize("text, canonical", [
    ("hand me the tennis ball please", "pick tennis ball"),
    ("set the cucumber beside the plate", "move cucumber near plate"),
    ("push the bottle so it falls", "knock bottle over"),
    ("make the can stand", "place can upright"),
    ("the orange goes in the bin", "place orange into bin"),
    ("could you put the red apple in the white bowl?", "place red apple into white bowl"),
    ("Pick up the red soda can.", "pick red soda can"),
    ("pick up the red apple thanks a lot", "pick red apple"),  # a filler phrase whose first word is a filler too  # fits "pick {0}" only with the object 'red soda can.'
    ("fill the white basket with the purple rubber ball", "place purple rubber ball into white basket"),  # objects swapped
    ("Pick up the green pineapple and drop it into the blue bin", "place green pineapple into blue bin"),
])
def test_the_examples(text, canonical):
    u = understand(text)
    assert u.instruction == parse(canonical) and u.text == canonical
    assert freeform.THRESHOLD <= u.confidence <= 1.0 + 1e-6 and u.verb_phrase and u.matched
    assert str(u).startswith(f"understood: {canonical} (")


@pytest.mark.parametrize("text, why", [
    ("sing a song", "none of the skills does"),
    ("", "names no object"),
    ("the the the", "names no object"),
    ("knock it over", "names no object"),
    ("move the red mug", "needs a second object"),
    ("pick up the apple and the banana", "between them nothing"),
    ("move the apple away from the bowl", "'away from', which no skill has"),
    ("wash the green mug in the white bowl", "none of the skills does"),
])
def test_refusals_say_what_was_understood(text, why):
    with pytest.raises(InstructionError) as e:
        understand(text)
    msg = str(e.value)
    assert why in msg and "Understood:" in msg
    assert "matches none of the templates" in msg and "place {0} into {1}" in msg  # the templates, to rephrase


def test_threshold_is_what_refuses():
    """The same sentence is accepted or refused by the threshold alone: the confidence is real."""
    u = understand("shove over the white candle")
    assert u.skill == "knock_over" and u.confidence < 1.0
    with pytest.raises(InstructionError, match="threshold"):
        understand("shove over the white candle", threshold=u.confidence + 0.01)


def _no_encoder(monkeypatch):
    def refuse():
        raise AssertionError("a template must not load the text encoder")

    monkeypatch.setattr("openmoo.text.TextEncoder.shared", refuse)


@pytest.mark.parametrize("skill", list(TEMPLATES))
def test_templates_parse_as_the_strict_parser_does(skill, monkeypatch):
    _no_encoder(monkeypatch)
    names = [o.name for o in load_catalog(())]
    texts = [EXAMPLES[skill], "  " + EXAMPLES[skill].upper() + " ", TEMPLATES[skill].format(*(f"the {n}" for n in names[:2]))]
    texts += [TEMPLATES[skill].format(a, b) for a, b in zip(names, names[1:] + names[:1])]
    for t in texts:
        u = understand(t)
        assert u.instruction == parse(t) and u.confidence == 1.0 and u.verb_phrase == "", t


def test_a_template_with_instruction_words_in_its_object_is_read_as_free_text():
    # "pick {0}" fits with object 'brown potato up'; the free-text reading is the one meant
    assert parse("pick the brown potato up").objects == ("brown potato up",)
    assert understand("pick the brown potato up").text == "pick brown potato"


def test_import_loads_no_model():
    import subprocess
    import sys

    code = ("import sys, openmoo.freeform as f; f.understand('pick red soda can'); "
            "print(sorted(m for m in ('torch', 'transformers', 'mujoco') if m in sys.modules))")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() == "[]"


_WORDS = sorted(FUNCTION | {"red", "apple", "bowl", "soda", "can", "tennis", "ball", "table", "side", "please", "could", "you"})
_SENTENCES = st.lists(st.sampled_from(_WORDS + ["?", ",", "'s", "!", "the"]), max_size=12).map(" ".join)


@settings(max_examples=100, deadline=None)
@given(st.one_of(st.text(max_size=60), _SENTENCES))
def test_any_string_is_understood_or_refused(text):
    """Only InstructionError, ever; what is understood has objects and reads back the same."""
    try:
        u = understand(text)
    except InstructionError:
        return
    assert u.skill in TEMPLATES and all(o.strip() for o in u.objects)
    assert understand(u.text).instruction == u.instruction == parse(u.text)


def test_the_tuning_phrasings_all_read_right():
    """The development set (its REFUSE lines included): a regression check, not an accuracy estimate."""
    b = benchmark(DATA / "freeform_tuning.tsv")
    assert not b.refused and not b.wrong, (b.refused, b.wrong)


@pytest.mark.parametrize("path", ROUNDS, ids=lambda p: p.stem)
def test_the_earlier_held_out_rounds_still_read_right(path):
    """Rounds 1-5 were measured once each and then tuned on: a regression check, not an accuracy estimate."""
    b = benchmark(path)
    assert b.accuracy >= ROUNDS_MIN and len(b.wrong) <= HELD_OUT_MAX_WRONG, (path.name, b.accuracy, b.refused, b.wrong)


def test_held_out_accuracy():
    """tests/data/freeform_heldout6.tsv was written blind to the parser and never tuned on (its header)."""
    rows = read_phrasings(HELD_OUT)
    assert len(rows) >= 200 and all(e == "REFUSE" or parse(e).text == e for _, e in rows)
    b = benchmark(HELD_OUT)
    assert b.accuracy >= HELD_OUT_MIN and len(b.wrong) <= HELD_OUT_MAX_WRONG, (b.accuracy, b.refused, b.wrong)
    # every right free-form reading reads back to itself (idempotence on the parser's own output)
    for text, canonical in b.right[:40]:
        assert understand(canonical).text == canonical


def test_held_out_test_can_fail():
    """A parser that refuses everything off-template scores below the bar: the bar is not vacuous."""
    assert benchmark(HELD_OUT, threshold=1.01).accuracy < HELD_OUT_MIN


def test_run_strict_refuses_free_text(capsys):
    assert main(["run", "--strict", "hand me the red soda can please", "--policy", "expert"]) == 2
    err = capsys.readouterr().err
    assert "matches none of the templates" in err and "understood" not in err


def test_run_api_strict_refuses_before_building_anything():
    from openmoo.run import run_instruction

    with pytest.raises(InstructionError, match="matches none of the templates"):
        run_instruction("hand me the red soda can please", policy="expert", strict=True)


def test_run_free_text_says_what_it_understood(capsys):
    code = main(["run", "could you please knock over the red soda can?", "--policy", "expert", "--seed", "1", "--json"])
    out = capsys.readouterr()
    res = json.loads(out.out)
    assert "understood: knock red soda can over" in out.err
    assert res["instruction"] == "knock red soda can over" and res["skill"] == "knock_over" and code == (0 if res["success"] else 1)


# --- spatial and comparative references (issue 15) ---------------------------------------------
from openmoo.freeform import Reference, ReferenceError  # noqa: E402


@pytest.mark.parametrize("text, canonical, refs", [
    ("pick the soda can on the left", "pick soda can", (Reference("left"),)),
    ("pick up the leftmost soda can", "pick soda can", (Reference("left"),)),
    ("grab the rightmost soda can", "pick soda can", (Reference("right"),)),
    ("pick the second soda can from the left", "pick soda can", (Reference("left", 2),)),
    ("pick the soda can that is at the back", "pick soda can", (Reference("back"),)),
    ("pick the front soda can", "pick soda can", (Reference("front"),)),
    ("pick the soda can closest to me", "pick soda can", (Reference("front"),)),
    ("pick the biggest apple", "pick apple", (Reference("biggest"),)),
    ("pick the second biggest apple", "pick apple", (Reference("biggest", 2),)),
    ("pick the soda can next to the bowl", "pick soda can", (Reference("near", 1, ("bowl",)),)),
    ("grab the can by the bowl", "pick can", (Reference("near", 1, ("bowl",)),)),
    ("pick the nearest can to the bowl", "pick can", (Reference("near", 1, ("bowl",)),)),
    ("pick the soda can farthest from the bowl", "pick soda can", (Reference("far", 1, ("bowl",)),)),
    ("hand me the soda can between the bowl and the plate", "pick soda can", (Reference("between", 1, ("bowl", "plate")),)),
    ("knock over the soda can on the right", "knock soda can over", (Reference("right"),)),
    ("put the apple on the left into the bowl", "place apple into bowl", (Reference("left"), None)),
    ("put the apple into the bowl on the right", "place apple into bowl", (None, Reference("right"))),
    ("the soda can on the left goes in the bin", "place soda can into bin", (Reference("left"), None)),
    # the relation decides between a reference and move_near: the verb does
    ("move the soda can next to the bowl", "move soda can near bowl", (None, None)),
    ("put the soda can next to the bowl", "move soda can near bowl", (None, None)),
    ("grab the blue toy car and put it beside the white bowl", "move blue toy car near white bowl", (None, None)),
])
def test_references(text, canonical, refs):
    u = understand(text)
    assert u.text == canonical and u.references == refs
    assert str(u).startswith(f"understood: {u.described} (")
    again = understand(u.spoken)  # the references said back in English read the same
    assert (again.instruction, again.references) == (u.instruction, u.references)


def test_understood_text_shows_the_reference():
    assert str(understand("pick the soda can on the left")).startswith("understood: pick soda can (the one on the left) (")
    u = understand("move the soda can on the left near the other soda can")
    assert u.objects == ("soda can", "soda can") and u.references == (Reference("left"), Reference("other"))
    assert u.described == "move soda can (the one on the left) near soda can (the other one)"


@pytest.mark.parametrize("text, why", [
    ("pick the second soda can", "counted from where"),
    ("pick the other soda can", "other than which"),
    ("pick the soda can to the left of the bowl", "not one of the forms known"),
    ("pick the one on the left", "stands for no object"),  # which object?
    ("put the one on the left in the bowl", "stands for no object"),  # the bowl is where it goes, not what 'one' is
    ("move the soda can near the soda can", "say which is which"),
    ("pick the middle soda can", "not one of the forms known"),
    ("pick the leftmost soda can on the right", "more than one reference"),
])
def test_references_that_cannot_be_read_are_refused(text, why):
    with pytest.raises(InstructionError, match=why):
        understand(text)


def test_a_template_with_a_reference_word_is_free_text(monkeypatch):
    # "pick {0}" fits "pick leftmost soda can" with object 'leftmost soda can'; the reference is meant
    u = understand("pick leftmost soda can")
    assert u.objects == ("soda can",) and u.references == (Reference("left"),)


_REF_WORDS = ["left", "right", "front", "back", "leftmost", "second", "biggest", "nearest", "between", "other", "next", "to",
              "on", "the", "from", "and", "of", "soda", "can", "bowl", "pick", "move", "near", "one"]


@settings(max_examples=150, deadline=None)
@given(st.lists(st.sampled_from(_REF_WORDS), max_size=10).map(" ".join))
def test_reference_sentences_are_read_or_refused(text):
    """Only InstructionError, ever; a reading with references reads back the same from its own words."""
    try:
        u = understand(text)
    except InstructionError:
        return
    assert len(u.references) == len(u.objects) and all(o.strip() for o in u.objects)
    again = understand(u.spoken)
    assert (again.instruction, again.references) == (u.instruction, u.references)


# --- spatial phrasings: more ways of saying a reference ------------------------------------------
from openmoo.freeform import read_described, same_reading  # noqa: E402

SPATIAL = DATA / "spatial_heldout.tsv"
# 211/240 = 87.9 % right when these rules were finished, 2 refused, 27 wrong: 24 of them read "can" where
# the expected column has the catalog's "soda can" (the parser knows no catalog: it keeps the noun said).
# 2 points of slack.
SPATIAL_MIN = 0.859
SPATIAL_MAX_WRONG = 5  # wrong beyond "can" for "soda can" (3 when measured)


def _only_the_noun(expected: str, got: str) -> bool:
    """A wrong reading that is right but for the user's "can" against the file's "soda can"."""
    return same_reading(read_described(expected.replace("soda can", "can")), read_described(got))


def test_spatial_phrasings_read_right():
    b = benchmark(SPATIAL)
    wrong = [w for w in b.wrong if not _only_the_noun(w[1], w[2])]
    assert b.accuracy >= SPATIAL_MIN and len(wrong) <= SPATIAL_MAX_WRONG, (b.accuracy, b.refused, wrong)


@pytest.mark.parametrize("text, canonical, refs", [
    ("right can", "pick can", (Reference("right"),)),
    ("right dumbbell", "pick dumbbell", (Reference("right"),)),
    ("back chip bag", "pick chip bag", (Reference("back"),)),
    ("the can over on the right side", "pick can", (Reference("right"),)),
    ("pick up right can", "pick can", (Reference("right"),)),  # after a particle, not a verb: a side
    ("stand the right can up", "place can upright", (Reference("right"),)),
])
def test_a_side_word_is_never_the_upright_verb(text, canonical, refs):
    u = understand(text)
    assert (u.text, u.references) == (canonical, refs)


@pytest.mark.parametrize("text", [
    "set right can",  # 'set right' (stand it up) or 'the right can'?
    "grab right can",
    "put back can",
    "the can right",
    "put the can back",  # where it was, not upright
])
def test_a_side_word_that_may_be_the_verb_is_refused(text):
    with pytest.raises(ReferenceError):
        understand(text)


@pytest.mark.parametrize("text", ["right the green soda can", "set the can right", "turn the silver soda can right side up",
                                  "put the blue soda can the right way up", "stand the can back up",
                                  "the can fell down, can you put it back up"])
def test_right_and_back_still_stand_things_up_as_verbs(text):
    assert understand(text).skill == "place_upright"


_SPATIAL_WORDS = ["left", "right", "front", "back", "the", "can", "soda", "bowl", "on", "at", "to", "in", "of", "side",
                  "table", "far", "most", "hand", "second", "from", "one", "pick", "grab", "knock", "over", "please"]


@settings(max_examples=150, deadline=None)
@given(st.lists(st.sampled_from(_SPATIAL_WORDS), max_size=8).filter(lambda ws: ws[:1] != ["right"]).map(" ".join))
def test_no_side_word_stands_anything_up(text):
    """With no word of standing up but side words ('right' as the verb opens the sentence: left out),
    nothing reads as place_upright."""
    try:
        u = understand(text)
    except InstructionError:
        return
    assert u.skill != "place_upright", (text, u)


@pytest.mark.parametrize("text, canonical, refs", [
    # an object alone asks for it, with or without a reference
    ("leftmost donut please", "pick donut", (Reference("left"),)),
    ("the red soda can please", "pick red soda can", (None,)),
    ("candle nearest the mug", "pick candle", (Reference("near", 1, ("mug",)),)),
    # more ways of saying a side
    ("take the right-hand candle", "pick candle", (Reference("right"),)),
    ("pick the candle furthest to the left", "pick candle", (Reference("left"),)),
    ("the rubber ball that's furthest forward, grab it", "pick rubber ball", (Reference("front"),)),
    ("pick up the carrot that is most left", "pick carrot", (Reference("left"),)),
    ("pick the right most pear", "pick pear", (Reference("right"),)),
    ("take the teddy bear on the left side of the table", "pick teddy bear", (Reference("left"),)),
    ("please pick up the water bottle at the front of the table", "pick water bottle", (Reference("front"),)),
    ("i want the jar on the left one", "pick jar", (Reference("left"),)),
    # 'the one ...': the object said elsewhere in the message
    ("so there are a few chip bags, grab the one on the left", "pick chip bag", (Reference("left"),)),
    ("there are three soap bars, pick up the one at the front", "pick soap bar", (Reference("front"),)),
    ("of the tomatoes, the one on the left please", "pick tomato", (Reference("left"),)),
    ("the front one of the pears", "pick pear", (Reference("front"),)),
    ("the one at the back, the water bottle, knock it over", "knock water bottle over", (Reference("back"),)),
    # ordinals after the object, and counting from a side said first
    ("take the jar second from left", "pick jar", (Reference("left", 2),)),
    ("2nd from left donut", "pick donut", (Reference("left", 2),)),
    ("counting from the left, grab the second rubber duck", "pick rubber duck", (Reference("left", 2),)),
    ("pick up the 2nd thermos counting from the left", "pick thermos", (Reference("left", 2),)),
    # typos of reference words
    ("pick the secnd water bottle from the left", "pick water bottle", (Reference("left", 2),)),
    ("pick up the banana on the rigth", "pick banana", (Reference("right"),)),
    ("grab the rubber duck closet to the basket", "pick rubber duck", (Reference("near", 1, ("basket",)),)),
    ("grab the rubber duck betwen the bin and the basket", "pick rubber duck", (Reference("between", 1, ("bin", "basket")),)),
    ("take the jar in between the bin and the mug", "pick jar", (Reference("between", 1, ("bin", "mug")),)),
    # references in the other skills' messages
    ("put the left tennis ball in the gray bin", "place tennis ball into gray bin", (Reference("left"), None)),
    ("drop the rubber duck next to the tissue box into the blue bin", "place rubber duck into blue bin",
     (Reference("near", 1, ("tissue box",)), None)),
    ("push the candle next to the tissue box over", "knock candle over", (Reference("near", 1, ("tissue box",)),)),
    ("the water bottle next to the bin is lying down, stand it up please", "place water bottle upright",
     (Reference("near", 1, ("bin",)),)),
    ("the can over on the right fell, stand it back up", "place can upright", (Reference("right"),)),
])
def test_more_reference_forms(text, canonical, refs):
    test_references(text, canonical, refs)


@pytest.mark.parametrize("text, canonical", [
    # a carrying verb with "beside / near Y" says where it goes, as "get the lemon near the basket" does
    ("get the lego brick beside the basket", "move lego brick near basket"),
    ("push the candle next to the tissue box", "move candle near tissue box"),
    # with no verb, "X by Y" says where X should be, as "red apple next to white bowl" does
    ("the can by the bin", "move can near bin"),
])
def test_near_without_a_one_object_verb_is_where_it_goes(text, canonical):
    u = understand(text)
    assert u.text == canonical and u.references == (None, None)


@pytest.mark.parametrize("text, why", [
    ("the can is on the left", "nothing to do"),  # says where it is: no bare request
    ("pick the apple to the left of the cans", "not one of the forms known"),  # relative to the cans, not one of them
    ("put it on the right", "follows no object"),
])
def test_spatial_statements_are_refused(text, why):
    with pytest.raises(InstructionError, match=why):
        understand(text)
