"""Procedural objects (openmoo.catalog.procedural), the held-out generator seed, the training
options that mix them in (procedural share, attribute hard negatives) and the benchmark rows
"generated unseen objects" and "user catalog objects"."""

import argparse

import numpy as np
import pytest

from openmoo.catalog import load_catalog
from openmoo.catalog.colours import text_families
from openmoo.catalog.describe import description_problems
from openmoo.catalog.procedural import KINDS, generate_objects
from openmoo.detect.heldout import COLOUR_SYNONYMS, HELDOUT_GENERATOR_SEEDS, NOUN_SYNONYMS
from openmoo.detect.training.scenes import (attribute_negatives, describes, heldout_generated_objects, render_scene,
                                            training_generated_objects, training_recoloured_objects)

USER_CATALOG = "tests/data/user_catalog.yaml"


def test_generator_is_deterministic_varied_and_describes_what_it_builds():
    a, b = generate_objects(11, 300), generate_objects(11, 300)
    assert [o.descriptions for o in a] == [o.descriptions for o in b] and [o.params for o in a] == [o.params for o in b]
    assert [o.name for o in generate_objects(12, 50)] != [o.name for o in a[:50]]
    assert len({o.name for o in a}) == 300 and len({o.id for o in a}) == 300
    assert {o.category for o in a} == {f"generated_{k}" for k in KINDS}
    assert len({o.color for o in a}) > 60 and {o.size for o in a} == {"small", "medium", "large"}
    assert sum("with" in o.descriptions[1] for o in a) > 100  # patterns with a second colour or a layout
    for o in a:
        assert len(o.descriptions) >= 3 and o.name == o.descriptions[0]
        assert not description_problems(o), (o.id, description_problems(o))
        shape = o.shape
        assert 2 * min(shape.half_extents[:2]) < 0.095 and shape.height > 0.005, o.id  # the jaw opens to 0.10 m
        assert 0.02 <= o.mass <= 0.3


def test_heldout_generator_seed_is_refused_for_training_and_its_words_are_held_out():
    from openmoo.detect.training.train import _training_generator_seed

    for seed in HELDOUT_GENERATOR_SEEDS:
        with pytest.raises(ValueError, match="held out for the benchmark"):
            training_generated_objects(seed, 5)
        with pytest.raises(argparse.ArgumentTypeError, match="held-out generator seed"):
            _training_generator_seed(str(seed))
    held = {w for syns in COLOUR_SYNONYMS.values() for s in syns for w in s.split()}
    for objs in (training_generated_objects(1, 300), heldout_generated_objects(300)):
        words = {w for o in objs for d in o.descriptions for w in d.split()}
        assert not held & words
    train = training_generated_objects(1, 2000)
    heldout = heldout_generated_objects(500)
    assert not {d for o in train for d in o.descriptions} & {d for o in heldout for d in o.descriptions}  # no string in common
    combos = lambda objs: {(o.category, o.color) for o in objs}  # noqa: E731
    assert not combos(train) & combos(heldout) and len(combos(heldout)) > 150


def test_training_strings_with_generated_objects_keep_the_heldout_vocabulary_out():
    from openmoo.detect.training.train import training_descriptions

    gen = training_generated_objects(1, 500)
    texts, index = training_descriptions(load_catalog(), gen)
    words = {w for d in texts for w in d.split()}
    for syns in COLOUR_SYNONYMS.values():
        assert not set(syns) & words
    for syn in NOUN_SYNONYMS.values():
        assert not set(syn.split()) <= words
    assert all(index[o.id] for o in gen) and {texts[i] for i in index[gen[0].id]} == set(gen[0].descriptions)


def test_attribute_negatives_share_one_attribute_and_describe_nothing_present():
    cat = load_catalog()
    gen = training_generated_objects(1, 400)
    pool = list(cat) + gen
    rng = np.random.default_rng(0)
    for present in ([cat.get("red soda can")], [gen[0], gen[1]], [cat.get("green cucumber"), gen[2]]):
        negs = attribute_negatives(present, pool, rng)
        assert negs
        for n in negs:
            assert not any(describes(n, p) or describes(p, n) for p in present)
            assert any((text_families(n.color) & text_families(p.color) and n.shape_word != p.shape_word)
                       or (n.category == p.category and not text_families(n.color) & text_families(p.color)) for p in present)
    assert describes(cat.get("light green cucumber"), cat.get("green cucumber"))
    assert not describes(cat.get("red candle"), cat.get("red soda can"))  # another category: a fair negative


def test_relations_answer_as_describes_and_attribute_negatives_do_draw_for_draw():
    from openmoo.detect.training.scenes import Relations

    cat = load_catalog()
    gen = training_generated_objects(1, 400)
    pool = list(cat) + gen
    index = Relations(pool)
    rng = np.random.default_rng(3)
    for _ in range(40):
        b = pool[rng.integers(len(pool))]
        idx = rng.permutation(len(pool))[:150]
        assert index.describes(b, idx).tolist() == [describes(pool[j], b) for j in idx]
        assert index.describes(b, idx).tolist() == [describes(b, pool[j]) for j in idx]  # symmetric
        present = [pool[j] for j in rng.permutation(len(pool))[: rng.integers(1, 4)]]
        cands = [pool[j] for j in idx]
        seed = int(rng.integers(1 << 30))
        assert (attribute_negatives(present, cands, np.random.default_rng(seed), index)
                == attribute_negatives(present, cands, np.random.default_rng(seed)))
    with pytest.raises(ValueError, match="not among"):
        index.indices([heldout_generated_objects(1)[0]])


def test_generated_objects_render_in_scenes():
    gen = heldout_generated_objects(20)
    rng = np.random.default_rng(0)
    rgb, seg, scene = render_scene(list(load_catalog()), rng, first=gen[3], extra=[gen[4]], n_range=(3, 4))
    assert scene[0] is gen[3] and gen[4] in scene and (seg == 0).sum() > 12
    rgb, seg, scene = render_scene(gen, rng, n_range=(3, 4), skill="place_upright")
    assert all(o.split == "generated" for o in scene)


def test_user_catalog_example_has_three_new_categories():
    cat = load_catalog([USER_CATALOG])
    user = [o for o in cat if o.source == USER_CATALOG]
    package = {o.category for o in load_catalog()}
    assert len(user) == 6 and len({o.category for o in user} - package) == 3


def test_train_detector_smoke_run_with_procedural_objects_and_hard_negatives(tmp_path):
    import json

    from openmoo.cli import main
    from openmoo.detect.miniowl import MiniOwlDetector

    out = tmp_path / "owl"
    assert main(["train-detector", "--steps", "2", "--batch", "3", "--render-workers", "0", "--procedural-share", "0.7",
                 "--procedural-objects", "20", "--hard-negatives", "--recoloured-share", "0.3", "--recoloured-objects", "20",
                 "--recoloured-balance", "--out", str(out)]) == 0
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["train"]["procedural_share"] == 0.7 and cfg["train"]["hard_negatives"] is True
    assert cfg["train"]["recoloured_share"] == 0.3 and cfg["train"]["recoloured_objects"] == 20
    assert cfg["train"]["recoloured_balance"] is True
    assert cfg["heldout_generator_seeds"] == list(HELDOUT_GENERATOR_SEEDS)
    assert len(MiniOwlDetector.load(out).detect(np.zeros((128, 128, 3), np.uint8), ["An image of a teal striped block"])) == 1


def test_procedural_scenes_query_generated_names_with_attribute_negatives():
    from openmoo.detect.training.train import SceneStream, training_descriptions

    cat = load_catalog()
    gen = training_generated_objects(1, 30)
    texts, index = training_descriptions(cat, gen)
    stream = SceneStream([o.id for o in cat if o.id in index], index, 0, procedural_share=1.0, procedural_objects=30,
                         hard_negatives=True)
    names = {d for o in gen for d in o.descriptions}
    it = iter(stream)
    asked = [texts[i] for _ in range(3) for i in next(it)["q"].tolist() if i >= 0]
    assert names & set(asked)


def test_bench_reports_generated_and_user_catalog_rows(tmp_path):
    from openmoo.detect import make_detector
    from openmoo.detect.training.bench import bench_detector, format_report, user_catalog_scenes

    rep = bench_detector({"miniowl": make_detector("miniowl")}, 2, progress=False, catalog_files=(USER_CATALOG,))
    for name in ("miniowl", "oracle"):
        for row in ("generated_object", "generated_paraphrase", "generated_absent_rejected", "user_object", "user_paraphrase"):
            assert rep[name][row]["total"] >= 1, (name, row)
    text = format_report(rep, {})
    assert "| generated unseen objects |" in text and "| user catalog objects |" in text
    assert "user catalog" not in format_report(bench_detector({}, 1, progress=False), {})  # no files, no row
    bowls = tmp_path / "bowls.yaml"
    bowls.write_text("format: 1\nobjects:\n  - {id: teal_mixing_bowl, name: teal mixing bowl, category: bowl, color: teal, "
                     "split: unseen_object, look: {color: teal}, descriptions: [teal mixing bowl, teal bowl, teal dish]}\n")
    with pytest.raises(ValueError, match="no object to query"):
        next(user_catalog_scenes((str(bowls),), 1, progress=False))


@pytest.mark.parametrize("balance", [False, True])
def test_recoloured_catalog_shapes_keep_heldout_combinations_and_strings_out(balance):
    """Catalog shapes in new colours: deterministic, every description names the object's new
    colour and its category, none repeats a held-out string or word, and no held-out object's
    (category, basic colour) is ever built, whichever way the colours are drawn; they render and a
    training stream queries them."""
    from openmoo.detect.heldout import HELDOUT_OBJECTS, HELDOUT_PARAPHRASE, heldout_colour_words
    from openmoo.detect.training.train import SceneStream, training_descriptions

    cat = load_catalog()
    rec = training_recoloured_objects(cat, 1, 600, balance)
    assert [o.params for o in rec] == [o.params for o in training_recoloured_objects(cat, 1, 600, balance)]
    assert len(rec) == 600 and len({o.name for o in rec}) == 600 and len({o.category for o in rec}) > 30
    held = [cat.get(i) for i in HELDOUT_OBJECTS]
    banned = {o.descriptions[HELDOUT_PARAPHRASE] for o in cat} | {d for h in held for d in h.descriptions}
    bad_words = heldout_colour_words()
    for o in rec:
        base = cat.get(o.source.split()[0])
        assert base.id not in HELDOUT_OBJECTS and o.category == base.category and o.params["color"].replace("_", " ") == o.color
        assert not text_families(o.color) & text_families(base.color)
        assert not description_problems(o), (o.name, description_problems(o))
        assert not any(h.category == o.category and text_families(h.color) & text_families(o.color) for h in held), o.name
        for d in o.descriptions:
            assert d not in banned and not set(d.split()) & bad_words and d.startswith(o.color + " "), d
            assert d[len(o.color) + 1:] in cat.category_names[o.category]
    assert any(o.category == "soda_can" for o in rec)  # the held-out black soda can's category, in other colours
    rgb, seg, scene = render_scene(list(cat), np.random.default_rng(0), first=rec[0], extra=[rec[1]], n_range=(3, 4))
    assert scene[0] is rec[0] and (seg == 0).sum() > 12
    texts, index = training_descriptions(cat, rec[:30])
    stream = SceneStream([o.id for o in cat if o.id in index], index, 0, recoloured_share=1.0, recoloured_objects=30,
                         recoloured_balance=balance)
    names = {d for o in rec[:30] for d in o.descriptions}
    it = iter(stream)
    assert names & {texts[i] for _ in range(3) for i in next(it)["q"].tolist() if i >= 0}


def test_balanced_recolouring_draws_the_palette_s_small_colour_families_more_often():
    """--recoloured-balance: a colour family first, then a colour of it, so the families with few
    palette colours (black, white, silver, gold) are not left to a few percent of the pool; the
    default keeps version 5's pool draw for draw."""
    from collections import Counter

    from openmoo.catalog.colours import families

    cat = load_catalog()

    def share(pool, family):
        return sum(family in families(o.params["color"]) for o in pool) / len(pool)

    default, balanced = training_recoloured_objects(cat, 1, 1000), training_recoloured_objects(cat, 1, 1000, balance=True)
    assert [o.name for o in default] != [o.name for o in balanced]
    for family in ("black", "white", "silver", "gold"):
        assert share(balanced, family) > 1.3 * share(default, family), family
    counts = Counter(f for o in balanced for f in families(o.params["color"]))
    assert max(counts.values()) < 3 * min(counts[f] for f in ("black", "white", "red", "blue", "green"))  # default: 6.3x


def test_recoloured_balance_without_recoloured_shapes_is_refused(tmp_path, capsys):
    from openmoo.cli import main

    assert main(["train-detector", "--steps", "1", "--recoloured-balance", "--out", str(tmp_path / "owl")]) == 2
    assert "--recoloured-share" in capsys.readouterr().err and not (tmp_path / "owl").exists()


def test_other_scene_exemplars_come_from_another_render_of_the_queried_object():
    """--exemplars other: an image query's crop is the same object rendered in another scene (as the
    benchmark gives one), not a cut-out of the training image; "same" keeps the shipped recipe's crop."""
    import torch

    from openmoo.detect.training.scenes import crop
    from openmoo.detect.training.train import SceneStream, training_descriptions

    cat = load_catalog()
    texts, index = training_descriptions(cat)
    ids = [o.id for o in cat if o.id in index]
    same = SceneStream(ids, index, 3, image_query_share=1.0)
    other = SceneStream(ids, index, 3, image_query_share=1.0, exemplars="other")
    a, b = next(iter(same)), next(iter(other))
    assert torch.equal(a["rgb"], b["rgb"]) and a["use_exemplar"] and b["use_exemplar"]  # the same training image ...
    assert not torch.equal(a["exemplar"], b["exemplar"])  # ... another exemplar
    rng = np.random.default_rng(0)
    rgb, seg, scene = render_scene([cat.get(i) for i in ids], rng, first=cat.get(ids[0]))
    own = crop(rgb, seg, 0)
    assert np.array_equal(same._exemplar(rgb, seg, scene, 0, [cat.get(i) for i in ids], rng), own)
    ex = other._exemplar(rgb, seg, scene, 0, [cat.get(i) for i in ids], rng)
    assert ex.ndim == 3 and ex.shape[2] == 3 and not (ex.shape == own.shape and np.array_equal(ex, own))
    with pytest.raises(ValueError, match="--exemplars 'elsewhere'"):
        SceneStream(ids, index, 3, exemplars="elsewhere")


def test_extra_image_query_slot_keeps_every_text_query():
    """--image-query-slot extra: the image query gets a last slot of its own with slot 0's targets,
    slot 0 keeps its text query, and the loss puts the exemplar's vector in that last slot;
    "replace" keeps the shipped recipe's shape."""
    import torch

    from openmoo.detect.miniowl import MiniOwl, image_query_vector
    from openmoo.detect.training.train import SceneStream, loss_fn, training_descriptions

    cat = load_catalog()
    texts, index = training_descriptions(cat)
    ids = [o.id for o in cat if o.id in index]
    old = next(iter(SceneStream(ids, index, 5, image_query_share=1.0)))
    new = next(iter(SceneStream(ids, index, 5, image_query_share=1.0, image_query_slot="extra")))
    assert len(new["q"]) == len(old["q"]) + 1 and int(old["exemplar_slot"]) == 0
    assert new["use_exemplar"] and int(new["exemplar_slot"]) == len(new["q"]) - 1
    for key in ("inside", "centre", "box"):
        assert torch.equal(new[key][-1], new[key][0])  # the image query is of slot 0's object ...
    assert torch.equal(new["q"][:-1], old["q"])  # ... and the text queries are the shipped recipe's, all of them
    assert new["centre"][0] >= 0
    batch = {k: torch.stack([new[k], new[k]]) for k in new}
    batch["use_exemplar"] = torch.tensor([True, False])
    model = MiniOwl().eval()
    seen = {}
    logits = model.logits

    def recording_logits(feats, q):  # the queries the loss hands the model
        seen["q"] = q
        return logits(feats, q)

    model.logits = recording_logits
    text_table = torch.nn.functional.normalize(torch.randn(len(texts), 384), dim=-1)
    with torch.no_grad():
        loss_fn(model, batch, text_table)
        q, text = seen["q"], model.embed_text(text_table[batch["q"].clamp(min=0)])
        ex = model.image_features(batch["exemplar"][:1].float())
        assert torch.allclose(q[0, -1], image_query_vector(ex["emb"], batch["exemplar_weight"][:1])[0], atol=1e-5)
        assert torch.allclose(q[0, :-1], text[0, :-1].float(), atol=1e-5) and torch.allclose(q[1], text[1].float(), atol=1e-5)
    with pytest.raises(ValueError, match="--image-query-slot 'first'"):
        SceneStream(ids, index, 3, image_query_slot="first")
