"""Catalog expansion of a spatial query (openmoo.episode.SpatialQuery.names / anchor_names): the
detector is asked the catalog names a bare description matches too, in the same call, and the
resolver chooses among the distinct union; without names everything is as before. Fake detectors,
no weights, no simulator."""

from types import SimpleNamespace

import numpy as np
import pytest

from openmoo.detect.base import Detection, QueryResult
from openmoo.episode import SpatialQuery, ground, ranked_detections
from openmoo.freeform import Reference
from openmoo.spatial import distinct, resolve

S = 128


def box(cx, bottom, w=12, h=20):
    return tuple(float(v) for v in (cx - w / 2, bottom - h, cx + w / 2, bottom))


LEFT, MID, RIGHT = box(30, 70), box(64, 70), box(98, 70)
BOWL, FAR_THING = box(30, 100, 16, 12), box(118, 110, 12, 14)
RGB = np.zeros((S, S, 3), np.uint8)


class Fake:
    """Answers each prompt ("An image of a <text>") with the (box, score) list ``table[text]``."""

    name, version = "fake", "0"

    def __init__(self, table: dict):
        self.table, self.calls = table, []

    def detect(self, image, queries, top_k=5, threshold=None):
        self.calls.append((list(queries), threshold))
        out = []
        for k, q in enumerate(queries):
            text = q.removeprefix("An image of a ")
            found = [d for d in self.table.get(text, []) if threshold is None or d[1] > 1 / (1 + np.exp(-threshold))]
            out.append(QueryResult(k, [Detection(b, s) for b, s in found[:top_k]]))
        return out


# the bare noun finds only the red can; each can's own name finds it
CANS = {"soda can": [(LEFT, 0.7)], "red soda can": [(LEFT, 0.95)], "blue soda can": [(RIGHT, 0.9)],
        "silver soda can": [(RIGHT, 0.4)]}  # the silver can is not on the table: its best box is the blue can's
NAMES = ("red soda can", "blue soda can", "silver soda can")


def test_names_find_the_instance_the_bare_noun_misses():
    q = SpatialQuery("soda can", Reference("right"))
    assert ground(Fake(CANS), RGB, [q]) == [LEFT]  # without names: one can found, so it is "the one on the right"
    assert ground(Fake(CANS), RGB, [SpatialQuery("soda can", Reference("right"), NAMES)]) == [RIGHT]
    assert ground(Fake(CANS), RGB, [SpatialQuery("soda can", Reference("left"), NAMES)]) == [LEFT]


def test_names_go_to_the_detector_in_the_same_single_call():
    det = Fake(CANS | {"white bowl": [(BOWL, 0.9)]})
    ground(det, RGB, [SpatialQuery("soda can", Reference("near", 1, ("bowl",)), NAMES, (("white bowl",),)), "bowl"])
    assert len(det.calls) == 1
    asked = [q.removeprefix("An image of a ") for q in det.calls[0][0]]
    assert asked == ["soda can", *NAMES, "bowl", "white bowl"]  # each text once


def test_without_names_it_is_exactly_the_old_grounding():
    table = {"soda can": [(MID, 0.9), ((MID[0] + 1, MID[1], MID[2] + 1, MID[3]), 0.8), (RIGHT, 0.3), (LEFT, 0.1)],
             "bowl": [(BOWL, 0.2)]}
    for ref in (Reference("left"), Reference("left", 2), Reference("right"), Reference("near", 1, ("bowl",))):
        old_cands = distinct([b for b, _ in ranked_detections(Fake(table), RGB, ["soda can"])[0]])
        anchors = [ranked_detections(Fake(table), RGB, [a])[0][0][0] for a in ref.anchors]
        want = old_cands[resolve(ref, old_cands, (S, S), anchors=anchors, name="soda can")]
        assert ground(Fake(table), RGB, [SpatialQuery("soda can", ref)]) == [want]
        assert ground(Fake(table), RGB, [SpatialQuery("soda can", ref, (), ())]) == [want]


def test_one_object_found_by_noun_and_name_is_one_candidate_with_the_better_box():
    shifted = (LEFT[0] + 1.5, LEFT[1], LEFT[2] + 1.5, LEFT[3])  # the bare noun's box of the red can, less tight
    table = CANS | {"soda can": [(shifted, 0.6)]}
    q = SpatialQuery("soda can", Reference("left", 2), NAMES)
    assert ground(Fake(table), RGB, [q]) == [RIGHT]  # two cans, not three: the two boxes of the red can are merged
    assert ground(Fake(table), RGB, [SpatialQuery("soda can", Reference("left"), NAMES)]) == [LEFT]  # its name's box kept


def test_with_names_miniowls_bare_boxes_below_its_found_threshold_are_dropped(monkeypatch):
    import openmoo.detect as detect

    weak = {"soda can": [(LEFT, 0.7), (FAR_THING, 0.2)], "red soda can": [(LEFT, 0.95)], "blue soda can": [(RIGHT, 0.9)]}
    det = Fake(weak)
    monkeypatch.setattr(detect, "get_detector", lambda name: det)
    # logit 0.2 -> -1.4: above the spatial threshold -3, below the found threshold 0; FAR_THING stands rightmost
    without = ground("miniowl", RGB, [SpatialQuery("soda can", Reference("right"))])
    assert without == [FAR_THING]
    assert det.calls[-1][1] == -3.0
    assert ground("miniowl", RGB, [SpatialQuery("soda can", Reference("right"), ("red soda can", "blue soda can"))]) == [RIGHT]
    # any other detector was asked at its own threshold: every box it returned counts
    assert ground(Fake(weak), RGB, [SpatialQuery("soda can", Reference("right"), ("red soda can", "blue soda can"))]) == [FAR_THING]


def test_an_anchor_is_the_best_scored_box_of_its_noun_and_its_names():
    # the bare "bowl" scores a thing on the right best; the white bowl's own name finds the bowl on the left
    table = {"soda can": [(LEFT, 0.8), (RIGHT, 0.8)], "bowl": [(FAR_THING, 0.3)], "white bowl": [(BOWL, 0.9)]}
    ref = Reference("near", 1, ("bowl",))
    assert ground(Fake(table), RGB, [SpatialQuery("soda can", ref)]) == [RIGHT]
    assert ground(Fake(table), RGB, [SpatialQuery("soda can", ref, (), (("white bowl",),))]) == [LEFT]
    with pytest.raises(ValueError, match="anchor_names"):
        SpatialQuery("soda can", ref, (), (("white bowl",), ("red bowl",)))


# ------------------------------------------------------------------------------ where the catalog is known
def test_catalog_names_and_spatial_query():
    from openmoo.catalog import load_catalog
    from openmoo.spatial_scenes import catalog_names, matching, spatial_query

    cat = load_catalog()
    names = catalog_names(cat, "soda can")
    assert set(names) == {o.name for o in matching(cat, "soda can")} and "red soda can" in names and "soda can" not in names
    assert catalog_names(cat, "red soda can") == () == catalog_names(cat, "red_soda_can")  # one object: copies, no other name
    assert catalog_names(cat, "flux capacitor") == ()  # not in the catalog: the bare words only
    q = spatial_query(cat, "soda can", Reference("between", 1, ("bowl", "mug")))
    assert q.names == names and q.anchor_names == (catalog_names(cat, "bowl"), catalog_names(cat, "mug"))
    assert "white bowl" in q.anchor_names[0]
    assert spatial_query(cat, "soda can", Reference("left")).anchor_names == ()
    assert spatial_query(None, "soda can", Reference("left")) == SpatialQuery("soda can", Reference("left"))


def test_moo_run_and_the_free_form_eval_ask_the_catalog_names(monkeypatch):
    import openmoo.run as run
    from openmoo.catalog import load_catalog
    from openmoo.eval_instructions import _free_form_queries
    from openmoo.spatial_scenes import catalog_names

    cat = load_catalog()

    class Seen(Exception):
        pass

    def make_agent(policy, detector, source):
        raise Seen(source(None, None))

    monkeypatch.setattr(run, "make_agent", make_agent)
    u = SimpleNamespace(objects=("soda can", "bowl"), references=(Reference("left"), None), skill="move_near")
    with pytest.raises(Seen) as e:
        run._run_spatial(u, cat, "moo", "miniowl", 0, None, None, 128, (), False, None)
    queries = e.value.args[0]
    assert queries[0] == SpatialQuery("soda can", Reference("left"), catalog_names(cat, "soda can")) and queries[1] == "bowl"
    got = SimpleNamespace(objects=("soda can",), references=(Reference("right"),))
    assert _free_form_queries(got, cat) == [SpatialQuery("soda can", Reference("right"), catalog_names(cat, "soda can"))]
    assert _free_form_queries(got) == [SpatialQuery("soda can", Reference("right"))]
