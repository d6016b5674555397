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
