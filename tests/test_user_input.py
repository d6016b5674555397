"""A user's bad file or bad argument gets an error naming the file or argument, the field and the
fix: never a traceback, never a silently wrong result. Fuzz tests check that the catalog loader and
the instruction parser raise only the project's own errors."""

import copy
import functools
import itertools
import operator

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from openmoo.catalog import CatalogError, load_catalog
from openmoo.catalog.schema import CATEGORY_FIELDS, FILE_FIELDS, OBJECT_FIELDS
from openmoo.catalog.shapes import BUILDERS, COLORS
from openmoo.cli import build_parser, main
from openmoo.instruction import TEMPLATES, InstructionError, make, parse

# The README's example of a user catalog file: valid, and the base every bad variant below starts from.
VALID = {
    "format": 1,
    "categories": {
        "toy_rocket": {"noun": "toy rocket", "builder": "candle", "params": {"r": 0.02, "h": 0.12}, "mass": 0.05,
                       "shape": "cylinder", "skills": {"pick": ["target"], "knock_over": ["target"]}},
    },
    "objects": [
        {"id": "red_toy_rocket", "name": "red toy rocket", "category": "toy_rocket", "color": "red", "split": "unseen_category",
         "look": {"color": "red"}, "descriptions": ["red toy rocket", "red rocket toy", "little red rocket"]},
    ],
}


def _write(path, doc) -> str:
    path.write_text(doc if isinstance(doc, str) else yaml.safe_dump(doc, allow_unicode=True), encoding="utf-8")
    return str(path)


def _variant(change) -> dict:
    doc = copy.deepcopy(VALID)
    change(doc, doc["categories"]["toy_rocket"], doc["objects"][0])
    return doc


def test_the_valid_base_loads(tmp_path):
    cat = load_catalog([_write(tmp_path / "mine.yaml", VALID)])
    assert cat.get("red toy rocket").descriptions == ("red toy rocket", "red rocket toy", "little red rocket")


# ------------------------------------------------------------------ A. catalog files: one schema, checked first
BAD_FILES = {
    "descriptions is a string": (lambda d, c, o: o.update(descriptions="red toy rocket"),
                                 ["object #0 (red_toy_rocket)", "field 'descriptions'", "expected a list of at least 3 non-empty strings",
                                  "got the string 'red toy rocket'"]),
    "two descriptions": (lambda d, c, o: o.update(descriptions=["a", "b"]), ["field 'descriptions'", "2 or more paraphrases"]),
    "category without builder": (lambda d, c, o: c.pop("builder"), ["category 'toy_rocket'", "missing field(s) 'builder'"]),
    "unknown builder": (lambda d, c, o: c.update(builder="rocket"),
                        ["category 'toy_rocket'", "field 'builder'", "expected a registered builder: ball,", "'rocket'"]),
    "object names an unknown builder": (lambda d, c, o: o.update(builder="rocket"), ["object #0", "field 'builder'", "'rocket'"]),
    "length 0": (lambda d, c, o: c["params"].update(r=0),
                 ["category 'toy_rocket'", "field 'params'", "parameter 'r' of builder 'candle'", "expected a positive number",
                  "got the number 0"]),
    "negative length": (lambda d, c, o: c["params"].update(h=-0.12), ["parameter 'h'", "expected a positive number (a length in metres)", "-0.12"]),
    "length as text": (lambda d, c, o: c["params"].update(h="tall"), ["parameter 'h'", "expected a positive number", "'tall'"]),
    "a part count too large": (lambda d, c, o: c.update(builder="bowl", params={"segments": 10**9}),
                               ["parameter 'segments' of builder 'bowl'", "expected an integer from 1 to 100"]),
    "unknown parameter": (lambda d, c, o: c["params"].update(radius=0.02),
                          ["field 'params'", "builder 'candle' takes no parameter 'radius'", "its parameters are r, h"]),
    "unknown colour": (lambda d, c, o: o["look"].update(color="reddish"),
                       ["object #0", "field 'look'", "parameter 'color'", "expected a colour name", "'reddish'"]),
    "size 0": (lambda d, c, o: o.update(size=0), ["field 'size'", "expected one of small, medium, large", "got the number 0"]),
    "size scale 0": (lambda d, c, o: d.update(size_scale={"small": 0}), ["field 'size_scale'", "positive number", "'small'"]),
    "mass as text": (lambda d, c, o: c.update(mass="heavy"), ["field 'mass'", "expected a positive number", "'heavy'"]),
    "mass 0": (lambda d, c, o: o.update(mass=0), ["object #0", "field 'mass'", "expected a positive number"]),
    "id a number": (lambda d, c, o: o.update(id=5), ["object #0 (?)", "field 'id'", "expected a non-empty string", "the number 5"]),
    "eval_seen as text": (lambda d, c, o: o.update(eval_seen="no"), ["field 'eval_seen'", "expected true or false"]),
    "skills a list": (lambda d, c, o: c.update(skills=["pick"]), ["field 'skills'", "expected a mapping of skill"]),
    "unknown skill": (lambda d, c, o: c.update(skills={"throw": ["target"]}), ["field 'skills'", "'throw' is not a skill"]),
    "unknown role": (lambda d, c, o: c.update(skills={"pick": ["thrower"]}), ["field 'skills'", "roles of pick"]),
    "misspelt field": (lambda d, c, o: o.update(descriptons=o.pop("descriptions")),
                       ["object #0", "unknown field 'descriptons'", "did you mean 'descriptions'?"]),
    "objects a mapping": (lambda d, c, o: d.update(objects={"red": 1}), ["field 'objects'", "expected a list of objects"]),
    "object a string": (lambda d, c, o: d["objects"].append("blue rocket"), ["object #1", "expected an object", "the string"]),
    "unknown category": (lambda d, c, o: o.update(category="toy_rockte"), ["field 'category'", "unknown category 'toy_rockte'",
                                                                           "closest: toy_rocket"]),
    "name of a package object": (lambda d, c, o: o.update(name="red soda can"),
                                 ["field 'name'", "'red soda can' is already the id or name of object 'red_soda_can' in openmoo/catalog/objects.yaml",
                                  "choose another name"]),
    "name that is a package id": (lambda d, c, o: o.update(name="red_soda_can"), ["field 'name'", "object 'red_soda_can'"]),
    "id of a package object": (lambda d, c, o: o.update(id="red_soda_can"), ["field 'id'", "object 'red_soda_can'", "choose another id"]),
    "two objects with one name": (lambda d, c, o: d["objects"].append(o | {"id": "red_toy_rocket_2"}),
                                  ["object #1 (red_toy_rocket_2)", "field 'name'", "'red toy rocket' is already", "of object 'red_toy_rocket'"]),
    "package category redefined": (lambda d, c, o: d["categories"].update(soda_can=c),
                                   ["category 'soda_can'", "the package catalog already defines this category"]),
    "parameters that give a part of negative size": (
        lambda d, c, o: c.update(builder="bowl", params={"r": 0.01, "t": 0.05}),
        ["object #0 (red_toy_rocket)", "builder 'bowl'", "sizes must be positive"]),
    "format 2": (lambda d, c, o: d.update(format=2), ["catalog format 2, expected 1"]),
    "no format": (lambda d, c, o: d.pop("format"), ["missing field(s) 'format'"]),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_bad_catalog_file_names_file_entry_field_and_fix(tmp_path, case):
    change, fragments = BAD_FILES[case]
    path = _write(tmp_path / "mine.yaml", _variant(change))
    with pytest.raises(CatalogError) as e:
        load_catalog([path])
    msg = str(e.value)
    assert msg.startswith(path), msg
    for fragment in fragments:
        assert fragment in msg, (fragment, msg)


BAD_TEXTS = {
    "bad YAML": ("format: 1\nobjects: [ {id: x\n", ["line 3, column 1: not valid YAML", "flow mapping that starts at line 2, column 12"]),
    "a list at the top": ("- format: 1\n", ["expected a catalog file (a mapping with the fields format,", "got a list"]),
    "a key given twice": ("format: 1\nformat: 1\n", ["line 2, column 1: not valid YAML", "key 'format' given twice"]),
    "an empty file": ("", ["expected a catalog file", "got null"]),
    "a bad YAML tag": ("format: !!int one\n", ["not valid YAML"]),
}


@pytest.mark.parametrize("case", list(BAD_TEXTS))
def test_unreadable_catalog_file_names_file(tmp_path, case):
    text, fragments = BAD_TEXTS[case]
    path = _write(tmp_path / "mine.yaml", text)
    with pytest.raises(CatalogError) as e:
        load_catalog([path])
    assert str(e.value).startswith(path) and all(f in str(e.value) for f in fragments), str(e.value)


def test_catalog_path_that_is_not_a_yaml_file(tmp_path):
    with pytest.raises(CatalogError, match="catalog file not found: .*nope.yaml"):
        load_catalog([str(tmp_path / "nope.yaml")])
    with pytest.raises(CatalogError, match="not a file"):
        load_catalog([str(tmp_path)])
    (tmp_path / "bin.yaml").write_bytes(b"\xff\xfe\x00format")
    with pytest.raises(CatalogError, match="bin.yaml: not a UTF-8 text file"):
        load_catalog([str(tmp_path / "bin.yaml")])


def test_edited_catalog_file_is_read_again(tmp_path):
    path = _write(tmp_path / "mine.yaml", VALID)
    assert load_catalog([path]).get("red_toy_rocket").mass == 0.05
    _write(tmp_path / "mine.yaml", _variant(lambda d, c, o: o.update(mass=0.2)))
    assert load_catalog([path]).get("red_toy_rocket").mass == 0.2


def test_cli_catalog_with_a_bad_file(tmp_path, capsys):
    path = _write(tmp_path / "mine.yaml", _variant(lambda d, c, o: o.update(descriptions="red toy rocket")))
    assert main(["catalog", "--catalog", path]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"moo catalog: error: {path}: object #0 (red_toy_rocket): field 'descriptions'"), err


# ------------------------------------------------------------------ B. instructions: two objects must differ
def test_same_object_twice_is_refused():
    with pytest.raises(InstructionError, match="names 'red soda can' twice: the two objects of move_near must differ"):
        parse("move the red soda can near red soda can")
    with pytest.raises(InstructionError, match="the two objects of place_into must differ"):
        make("place_into", "white bowl", "white bowl")
    with pytest.raises(InstructionError, match="non-empty"):
        make("pick", " ")


def test_same_object_by_id_and_name_is_refused():
    from openmoo.run import run_instruction

    # Refused while resolving the names, before a scene is built or a policy loaded.
    with pytest.raises(InstructionError, match="'red soda can' and 'red_soda_can' are the same object"):
        run_instruction("move red soda can near red_soda_can", policy="expert")
    with pytest.raises(ValueError, match=r"distractor \(--scene-objects\) 'red_soda_can' is red_soda_can, already in the scene"):
        run_instruction("pick red soda can", policy="expert", distractors=["orange", "red_soda_can"])
    with pytest.raises(ValueError, match="seed must be a non-negative integer, got -1"):
        run_instruction("pick red soda can", policy="expert", seed=-1)


def test_empty_instruction_is_refused():
    with pytest.raises(InstructionError, match=r"(?s)empty instruction '  '.*pick \{0\}"):
        parse("  ")


# ------------------------------------------------------------------ C. command-line arguments
SEEDED = {
    "run": ["run", "pick red soda can", "--policy", "expert"],
    "collect": ["collect", "--out", "{out}", "--episodes", "1"],
    "dagger": ["dagger", "--policy", "moo", "--out", "{out}", "--episodes", "1"],
    "eval": ["eval", "--policy", "expert", "--out", "{out}"],
    "train": ["train", "--data", "{out}", "--out", "{out}"],
}


@pytest.mark.parametrize("command", list(SEEDED))
@pytest.mark.parametrize("seed", [["--seed", "-1"], ["--seed=-7"], ["--seed", "two"]])
def test_negative_seed_is_refused_naming_the_flag(tmp_path, command, seed, moo):
    out = tmp_path / "out"
    code, err = moo([a.format(out=out) for a in SEEDED[command]] + seed)
    assert code == 2
    assert f"moo {command}: error: argument --seed: expected a non-negative integer (0, 1, 2, ...), got '" in err, err
    assert not out.exists()  # refused before anything ran


def test_a_good_seed_still_parses():
    assert build_parser().parse_args(["run", "pick red soda can", "--seed", "3"]).seed == 3
    assert build_parser().parse_args(["eval", "--policy", "expert"]).seed == 2_000_000


def test_empty_query_is_refused_naming_the_argument(tmp_path, moo):
    code, err = moo(["run", ""])
    assert code == 2 and "moo run: error: argument instruction: empty; give one such as 'pick red soda can'" in err, err
    code, err = moo(["detect", str(tmp_path / "f.png"), "red soda can", "  "])
    assert code == 2 and "moo detect: error: argument descriptions: empty; give one such as 'red soda can'" in err, err


def test_detect_on_a_file_that_is_not_an_image(tmp_path, moo):
    notes = tmp_path / "notes.txt"
    notes.write_text("not a picture")
    code, err = moo(["detect", str(notes), "red soda can"])
    assert code == 2 and f"moo detect: error: image '{notes}' is not an image PIL can read (PNG, JPEG, ...)" in err, err
    code, err = moo(["detect", str(tmp_path / "missing.png"), "red soda can"])
    assert code == 2 and f"image '{tmp_path / 'missing.png'}': no such file" in err, err


# ------------------------------------------------------------------ D. fuzz: only the project's own errors
WORDS = sorted({*FILE_FIELDS, *CATEGORY_FIELDS, *OBJECT_FIELDS, *BUILDERS, *COLORS, *TEMPLATES, "target", "reference", "core",
                "small", "r", "h", "t", "sx", "segments", "studs", "end", "toy_rocket", "soda_can", "red soda can", "red_soda_can"})
SCALARS = (st.none() | st.booleans() | st.integers(-3, 10**20) | st.floats() | st.text(max_size=10) | st.sampled_from(WORDS)
           | st.lists(st.sampled_from(WORDS), max_size=4))
VALUES = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.sampled_from(WORDS) | st.text(max_size=5),
                                                                                          inner, max_size=5), max_leaves=16)


def _paths(node, prefix=()):
    yield prefix
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for k, v in items:
        yield from _paths(v, prefix + (k,))


@st.composite
def mutated_catalogs(draw):
    """The valid base with 1-3 values replaced by arbitrary ones, keys removed or keys added."""
    doc = copy.deepcopy(VALID)
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(doc))[1:]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = functools.reduce(operator.getitem, path[:-1], doc)
        action = draw(st.sampled_from(["replace", "remove", "add"]))
        if action == "remove":
            parent.pop(path[-1])
        elif action == "add" and isinstance(parent, dict):
            parent[draw(st.sampled_from(WORDS))] = draw(VALUES)
        else:
            parent[path[-1]] = draw(VALUES)
    return doc


_files = itertools.count()


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


def _load_or_catalog_error(path, doc) -> None:
    try:
        cat = load_catalog([_write(path, doc)])
    except CatalogError:
        return
    for o in (o for o in cat if o.source == str(path)):  # what loaded is well formed
        assert isinstance(o.name, str) and len(o.descriptions) >= 3 and all(isinstance(s, str) for s in o.descriptions)
        assert o.mass > 0 and o.shape.height > 0


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(doc=mutated_catalogs())
def test_catalog_loader_on_mutated_files_raises_only_catalog_errors(fuzz_dir, doc):
    _load_or_catalog_error(fuzz_dir / f"c{next(_files)}.yaml", doc)  # a new file each time: the loader caches by file


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(doc=VALUES | st.text(max_size=200))
def test_catalog_loader_on_any_document_raises_only_catalog_errors(fuzz_dir, doc):
    _load_or_catalog_error(fuzz_dir / f"c{next(_files)}.yaml", doc)


INSTRUCTION_WORDS = ["pick", "pick up", "move", "near", "knock", "over", "place", "upright", "into", "the", "a", "an",
                     "red soda can", "bowl", " ", "  ", "\t", "\n"]


@settings(max_examples=200, deadline=None)
@given(text=st.text(max_size=60) | st.lists(st.sampled_from(INSTRUCTION_WORDS) | st.text(max_size=6), max_size=8).map(" ".join))
def test_instruction_parser_raises_only_instruction_errors(text):
    try:
        ins = parse(text)
    except InstructionError:
        return
    assert ins.verb == TEMPLATES[ins.skill] and all(o.strip() for o in ins.objects)
    assert len(set(ins.objects)) == len(ins.objects) and make(ins.skill, *ins.objects) == ins
