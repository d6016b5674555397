"""The catalog-aware noun map (openmoo.catalog_nouns): a noun that names one category becomes it, an
ambiguous one stays as said, attributes are kept, categories and templates are untouched, and
`moo run`'s reading (openmoo.run), the web app's and `moo eval --instructions`' apply it."""

import pytest

from openmoo.catalog import load_catalog
from openmoo.catalog_nouns import VARIANTS, CatalogNouns, nouns_of
from openmoo.freeform import Reference, Understood
from openmoo.instruction import make, parse


@pytest.fixture(scope="module")
def nouns() -> CatalogNouns:
    return nouns_of(load_catalog())


def _reading(skill: str, *objects: str, refs=(), verb: str = "grab") -> Understood:
    """A free-text reading as freeform.understand gives it (without loading the encoder)."""
    return Understood(make(skill, *objects), 0.9, verb, verb, tuple(refs))


@pytest.mark.parametrize("said, mapped", [
    ("can", "soda can"),  # the last word of one category's noun ("soda can"; no other category ends in "can")
    ("duck", "rubber duck"),
    ("teddy", "teddy bear"),  # the first word of one multi-word category
    ("soda", "soda can"),  # a one-word synonym the catalog gives
    ("toy duck", "rubber duck"),  # a multi-word synonym, replaced whole
    ("aubergine", "eggplant"),  # British / US
    ("trash can", "bin"),  # a variant decides, so "trash can" is no soda can
])
def test_a_noun_naming_one_category_becomes_it(nouns, said, mapped):
    assert nouns.description(said) == mapped


@pytest.mark.parametrize("said", ["ball", "bottle", "box", "bar", "soap", "cup", "fruit", "toy"])
def test_a_noun_naming_several_categories_stays_as_said(nouns, said):
    assert nouns.description(said) == said


def test_the_ambiguous_words_really_name_several_categories():
    """The test above must be able to fail: each of its words ends (or starts) two catalog names."""
    names = load_catalog().category_names
    for word in ("ball", "bottle", "box", "bar"):
        assert sum(any(n.split()[-1] == word for n in ns) for ns in names.values()) >= 2, word
    assert sum(ns[0].startswith("soap") or "soap" in ns for ns in names.values()) >= 2


def test_attribute_words_are_kept_unless_the_category_holds_them(nouns):
    assert nouns.description("yellow duck") == "yellow rubber duck"
    assert nouns.description("small brown teddy") == "small brown teddy bear"
    assert nouns.description("red can") == "red soda can"
    assert nouns.description("orange can") == "orange soda can"  # a colour before the noun is no category
    assert nouns.description("chocolate candy bar") == "chocolate bar"  # "chocolate" is in the category already


@pytest.mark.parametrize("said", ["red soda can", "soda can", "orange", "white bowl", "gray bin ok", "red_soda_can",
                                  "purple unicorn", "courgette"])
def test_a_category_an_object_or_an_unknown_noun_is_untouched(nouns, said):
    assert nouns.description(said) == said


def test_every_variant_that_acts_targets_a_category(nouns):
    cats = set(nouns.nouns.values())
    for said in VARIANTS:
        got = nouns.description(said)
        assert got == said or got in cats, (said, got)


def test_a_reading_is_mapped_objects_and_anchors(nouns):
    u = _reading("place_into", "teddy", "white basket", refs=(Reference("between", 1, ("cereal", "bowl")), None), verb="put")
    r = nouns.apply(u)
    assert r.understood.objects == ("teddy bear", "white basket")
    assert r.understood.references[0] == Reference("between", 1, ("cereal box", "bowl"))
    assert r.understood.skill == "place_into" and r.understood.verb_phrase == "put" and r.said is u
    assert r.nouns == (("teddy", "teddy bear"), ("cereal", "cereal box"))
    assert str(r) == f"{r.understood}  [teddy -> teddy bear, cereal -> cereal box]"
    assert str(r).startswith("understood: place teddy bear (the one between the cereal box and the bowl) into white basket (")


def test_a_reading_with_nothing_to_map_prints_as_before(nouns):
    u = _reading("pick", "red soda can", refs=(Reference("left"),))
    r = nouns.apply(u)
    assert r.understood is u and r.nouns == () and str(r) == str(u)


def test_a_template_instruction_is_never_changed(nouns):
    ins = parse("pick duck")
    u = Understood(ins, 1.0, "", ins.verb)  # what freeform.understand returns for a template
    r = nouns.apply(u)
    assert r.understood is u and r.nouns == ()


def test_a_map_that_would_make_two_objects_one_keeps_the_reading(nouns):
    u = _reading("move_near", "can", "soda can", verb="move")  # "soda can" twice would be refused
    assert nouns.apply(u).understood is u


def test_a_user_catalog_category_takes_part(tmp_path):
    """A user file's category counts: a second category ending in "can" makes "can" ambiguous."""
    f = tmp_path / "paint.yaml"
    f.write_text("format: 1\ncategories:\n  paint_can:\n    noun: paint can\n    builder: can\n"
                 "    skills: {pick: [target]}\nobjects:\n"
                 "  - {id: blue_paint_can, name: blue paint can, category: paint_can, split: open_world, color: blue,\n"
                 "     descriptions: [blue paint can, blue tin of paint, blue can], look: {color: blue}}\n")
    mine = CatalogNouns(load_catalog((str(f),)))
    assert mine.description("can") == "can"
    assert mine.description("duck") == "rubber duck"


# ---------------------------------------------------------------- where the catalog is known
def test_moo_run_reads_free_text_in_the_catalogs_nouns(monkeypatch):
    """run_instruction runs the mapped reading (its spatial path captured: no scene is built) and
    reports the map; read_instruction is the 'understood:' line `moo run` prints."""
    from openmoo import run

    seen = {}

    def spatial(u, *args):
        seen["u"] = u
        return {"understood": u.described}

    monkeypatch.setattr(run, "_run_spatial", spatial)
    res = run.run_instruction("take the duck on the left", policy="expert")
    assert seen["u"].objects == ("rubber duck",) and seen["u"].references == (Reference("left"),)
    assert res == {"understood": "pick rubber duck (the one on the left)", "nouns": {"duck": "rubber duck"}}
    line = str(run.read_instruction("take the duck on the left"))
    assert line.startswith("understood: pick rubber duck (the one on the left) (") and line.endswith("[duck -> rubber duck]")


def test_moo_run_plain_free_text_is_mapped_and_templates_are_not(monkeypatch):
    from openmoo import run

    told = []

    def options(ins, catalog, distractors=None):
        told.append(ins.objects)
        raise RuntimeError("stop before the scene")

    monkeypatch.setattr(run, "scene_options", options)
    for text in ("please grab the aubergine", "pick aubergine"):
        with pytest.raises(RuntimeError, match="stop before the scene"):
            run.run_instruction(text, policy="expert")
    assert told == [("eggplant",), ("aubergine",)]


def test_eval_instructions_reads_lines_in_the_catalogs_nouns(tmp_path):
    from openmoo import eval_instructions as ei

    f = tmp_path / "nouns.tsv"
    f.write_text("take the duck on the left\tpick rubber duck (the one on the left)\n"
                 "grab the ball on the left\tpick tennis ball (the one on the left)\n")
    duck, ball = ei.read_free_text(ei.read_lines("nouns.tsv", f), progress=False)
    assert duck.parse == "right" and duck.nouns == (("duck", "rubber duck"),)
    assert ball.parse == "wrong" and ball.got.objects == ("ball",) and ball.nouns == ()  # ambiguous: as said
