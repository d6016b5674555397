import json

import pytest

from openmoo.catalog import EVAL_SPLITS, SKILLS, CatalogError, load_catalog


@pytest.fixture(scope="module")
def cat():
    return load_catalog()


def test_size_and_splits_mirror_the_paper(cat):
    assert len(cat) >= 120
    assert len(cat.categories) >= 30
    n = {s: len(cat.split(s)) for s in ("train", "core", "diverse", "seen", "unseen_object", "unseen_category")}
    assert 100 <= n["train"] <= 112 and 14 <= n["core"] <= 18
    assert 45 <= n["seen"] <= 53 and 20 <= n["unseen_object"] <= 24 and 23 <= n["unseen_category"] <= 27
    assert set(o.id for o in cat.split("seen")) <= set(o.id for o in cat.split("train"))
    train_cats = {o.category for o in cat.split("train")}
    assert all(o.category in train_cats for o in cat.split("unseen_object"))
    assert not any(o.category in train_cats for o in cat.split("unseen_category"))


def test_every_object_is_described_and_builds(cat):
    for o in cat:
        assert len(o.descriptions) >= 3, o.id  # prompt + 2 paraphrases
        assert o.prompt == o.descriptions[0]
        shape = o.shape
        assert shape.height > 0.005 and shape.geoms, o.id
        assert o.mass > 0 and o.friction > 0
        if "pick" in o.skills:  # the jaw opens to 0.10 m
            assert 2 * min(shape.half_extents[:2]) < 0.095, o.id


def test_every_skill_has_eligible_objects_in_every_eval_split(cat):
    for skill in SKILLS:
        for split in ("train",) + EVAL_SPLITS:
            assert cat.eligible(skill, "target", split), (skill, split)
    assert all(o.shape.container for o in cat.eligible("place_into", "container"))
    for o in cat.eligible("knock_over", "target"):
        assert o.shape.height > 1.5 * 2 * min(o.shape.half_extents[:2]), o.id


def test_json_has_the_documented_fields(cat):
    d = json.loads(json.dumps(cat.get("red soda can").to_json()))
    assert d["attributes"] == {"color": "red", "size": "medium", "shape": "cylinder"}
    assert set(d) >= {"id", "name", "category", "attributes", "descriptions", "splits", "skills", "physics"}
    assert "core" in d["splits"] and "train" in d["splits"] and d["skills"]["knock_over"] == ["target"]


def test_unknown_object_error_names_closest(cat):
    with pytest.raises(CatalogError, match="closest: red soda can"):
        cat.get("red sodacan")


def test_ineligible_role_is_an_error(cat):
    with pytest.raises(CatalogError, match="cannot be the target of knock_over"):
        cat.require_role(cat.get("yellow banana"), "knock_over", "target")


def test_bad_split_and_skill_names_list_choices(cat):
    with pytest.raises(CatalogError, match="valid splits"):
        cat.split("unseen")
    with pytest.raises(CatalogError, match="valid skills"):
        cat.eligible("throw", "target")


def test_user_catalog_file_adds_objects(tmp_path):
    f = tmp_path / "mine.yaml"
    f.write_text(
        "format: 1\n"
        "categories:\n"
        "  toy_rocket: {noun: toy rocket, builder: candle, params: {r: 0.02, h: 0.12}, mass: 0.05, shape: cylinder,\n"
        "               skills: {pick: [target], knock_over: [target]}}\n"
        "objects:\n"
        "  - {id: red_toy_rocket, name: red toy rocket, category: toy_rocket, color: red, split: unseen_category,\n"
        "     look: {color: red}, descriptions: [red toy rocket, red rocket toy, little red rocket]}\n"
        "  - {id: blue_soda_can_2, name: navy soda can, category: soda_can, color: blue, split: unseen_object,\n"
        "     look: {color: blue}, descriptions: [navy soda can, navy can of soda, navy soda]}\n"
    )
    cat = load_catalog([str(f)])
    assert cat.get("red toy rocket").roles("knock_over") == ("target",)
    assert cat.get("navy soda can").roles("place_upright") == ("target",)  # reuses a package category
    assert len(cat) == len(load_catalog()) + 2


def test_bad_user_catalog_is_a_clear_error(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("format: 1\nobjects:\n  - {id: x, name: x, category: nope, split: core, descriptions: [a, b, c]}\n")
    with pytest.raises(CatalogError, match="unknown category 'nope'"):
        load_catalog([str(f)])
    f.write_text("format: 7\n")
    with pytest.raises(CatalogError, match="format 7, expected 1"):
        load_catalog([str(f)])


# ------------------------------------------------------------------ descriptions say nothing their object contradicts
# The strings the catalog carried before the fix (issue 13): each must fail the check on its object.
NONSENSE = {
    "white_eggplant": "white purple vegetable", "black_eggplant": "black purple vegetable", "purple_eggplant": "purple purple vegetable",
    "yellow_tomato": "yellow red tomato fruit", "red_tomato": "red red tomato fruit", "small_green_tomato": "green red tomato fruit",
    "gray_baseball": "gray white ball with stitches", "white_baseball": "white white ball with stitches",
    "red_strawberry": "red red berry", "white_strawberry": "white red berry", "green_avocado": "green green avocado",
    "black_avocado": "black green avocado", "blue_plastic_bowl": "blue plastic plastic bowl", "orange_carrot": "orange orange vegetable",
    "yellow_carrot": "yellow orange vegetable", "purple_carrot": "purple orange vegetable", "green_cucumber": "green green vegetable",
    "light_green_cucumber": "light green green vegetable", "white_water_bottle": "blue white water bottle",
}


def test_every_description_fits_its_object(cat):
    from openmoo.catalog.describe import description_problems
    from openmoo.detect.heldout import HELDOUT_OBJECTS

    problems = [p for o in cat for p in description_problems(o)]
    assert not problems, "\n".join(problems)
    checked = {o.id for o in cat}
    assert set(HELDOUT_OBJECTS) <= checked  # the detector's held-out objects are catalog objects, checked too
    user = load_catalog(["tests/data/user_catalog.yaml"])
    assert not [p for o in user for p in description_problems(o)]


@pytest.mark.parametrize("obj_id", sorted(NONSENSE))
def test_the_check_catches_contradicting_and_doubled_words(cat, obj_id):
    import dataclasses

    from openmoo.catalog.describe import description_problems

    o = cat.get(obj_id)
    bad = dataclasses.replace(o, descriptions=(o.descriptions[0], NONSENSE[obj_id]))
    assert description_problems(bad), NONSENSE[obj_id]


def test_descriptions_are_distinct_and_colour_attributes_match_the_parts(cat):
    from openmoo.catalog.describe import object_colours

    owners = {}
    for o in cat:
        for d in o.descriptions:
            owners.setdefault(d, []).append(o.id)
        own, parts = object_colours(o)
        if own:  # "chocolate" is a flavour, not a colour word
            assert own & parts, (o.id, o.color, parts)  # a "red" object has a red part
    assert not {d: ids for d, ids in owners.items() if len(ids) > 1}


def test_training_phrasings_and_heldout_synonyms_fit_their_object_too(cat):
    """The detector trains on template phrasings ("the cobalt soda can") and is measured on synonyms
    ("crimson soda can"): the same check holds for them."""
    from openmoo.catalog.describe import object_colours, text_problems
    from openmoo.detect.heldout import synonym_queries, training_phrasings

    for o in cat:
        own, parts = object_colours(o)
        for d in training_phrasings(o) + synonym_queries(o):
            assert not text_problems(d, own, parts), (o.id, d, text_problems(d, own, parts))


def test_palette_is_measured_sane_and_keeps_the_catalog_colours():
    from openmoo.catalog.colours import BASIC, COLOUR_TERMS, PALETTE, colour_terms, families
    from openmoo.catalog.shapes import CATALOG_COLORS, COLORS

    assert len(PALETTE) >= 100 and set(CATALOG_COLORS) <= set(COLORS) and len(COLORS) == len(set(COLORS) | set(PALETTE))
    for name, (hexcode, fams) in PALETTE.items():
        assert len(hexcode) == 7 and fams and set(fams) <= set(BASIC), name
        assert all(0 <= v <= 1 for v in COLORS[name])
    assert COLORS["red"] == (0.85, 0.08, 0.08)  # the shipped detector was trained on these renders
    assert COLORS["teal"] == (0.0078, 0.5765, 0.5255)  # xkcd #029386
    assert families("navy") == {"blue"} and families("dark_green") == {"green"} and "grey" in COLOUR_TERMS
    assert colour_terms("light blue cup with a red lid") == ["light blue", "red"]
    assert colour_terms("orange") == ["orange"] and colour_terms("big pot in plum") == []  # a last word is the noun
