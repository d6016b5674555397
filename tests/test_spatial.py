"""The spatial resolver (openmoo.spatial) on synthetic boxes, every reference kind, and its
refusals; and ground() with SpatialQuery through a fake detector (no simulator, no weights)."""

import numpy as np
import pytest

from openmoo.freeform import Reference
from openmoo.spatial import SpatialError, distinct, resolve, table_point

S = 128


def box(cx, bottom, w=12, h=20):
    return (cx - w / 2, bottom - h, cx + w / 2, bottom)


# three cans on a row across the table (same depth), a fourth nearer the camera
LEFT, MID, RIGHT = box(30, 70), box(64, 70), box(98, 70)
NEAR = box(64, 110)


def test_table_point_is_the_camera_geometry():
    from openmoo.camera import project

    for x, y in [(0.0, 0.0), (-0.15, 0.1), (0.2, -0.1)]:
        u, v = project(np.array([[x, y, 0.0]]), S)[0]
        assert np.allclose(table_point((u, v, u, v), S), [x, y], atol=1e-6)


@pytest.mark.parametrize("kind, ordinal, want", [
    ("left", 1, 0), ("left", 2, 1), ("left", 3, 2), ("right", 1, 2), ("right", 2, 1),
])
def test_left_right_and_ordinals(kind, ordinal, want):
    boxes = [MID, LEFT, RIGHT]  # ranked order is not the spatial order
    assert resolve(Reference(kind, ordinal), boxes, (S, S)) == [1, 0, 2][want]


def test_front_is_nearest_the_camera_and_back_farthest():
    boxes = [LEFT, NEAR]
    assert resolve(Reference("front"), boxes, (S, S)) == 1
    assert resolve(Reference("back"), boxes, (S, S)) == 0


def test_sizes_compare_on_the_table_not_in_the_image():
    far_big, near_small = box(40, 60, 20, 30), box(90, 115, 16, 22)
    assert resolve(Reference("biggest"), [near_small, far_big], (S, S)) == 1
    assert resolve(Reference("smallest"), [near_small, far_big], (S, S)) == 0
    with pytest.raises(SpatialError, match="level"):  # the same size within SIZE_TIE
        resolve(Reference("biggest"), [box(30, 70), box(98, 70, 12.5, 20.5)], (S, S))


def test_near_far_and_between():
    bowl, plate = box(20, 70, 20, 14), box(108, 70, 20, 14)
    cans = [box(50, 70), box(90, 110)]
    assert resolve(Reference("near", 1, ("bowl",)), cans, (S, S), anchors=[bowl]) == 0
    assert resolve(Reference("far", 1, ("bowl",)), cans, (S, S), anchors=[bowl]) == 1
    assert resolve(Reference("between", 1, ("bowl", "plate")), cans, (S, S), anchors=[bowl, plate]) == 0
    with pytest.raises(SpatialError, match="no can lies between"):
        resolve(Reference("between", 1, ("bowl", "plate")), [box(10, 40)], (S, S), anchors=[bowl, plate], name="can")
    with pytest.raises(SpatialError, match="bowl it is placed by was not found"):
        resolve(Reference("near", 1, ("bowl",)), cans, (S, S), anchors=[None])


def test_the_anchor_itself_is_no_candidate():
    """'the can next to the can': the anchor's own box (found for the same noun) is skipped."""
    a = box(30, 70)
    assert resolve(Reference("near", 1, ("can",)), [a, box(60, 70), box(110, 70)], (S, S), anchors=[a]) == 1


def test_other_excludes_the_box_already_chosen():
    assert resolve(Reference("other"), [LEFT, RIGHT], (S, S), exclude=LEFT) == 1
    with pytest.raises(SpatialError, match="exactly one"):
        resolve(Reference("other"), [LEFT, MID, RIGHT], (S, S), exclude=LEFT)


@pytest.mark.parametrize("ref, boxes, why", [
    (Reference("left", 2), [LEFT], "1 soda can found, so there is no 2nd"),
    (Reference("left"), [], "no soda can found"),
    (Reference("left"), [box(60, 70), box(62, 90)], "level"),  # one behind the other: neither is 'the left one'
    (Reference("near", 1, ("bowl",)), [LEFT], "anchor"),
])
def test_refusals(ref, boxes, why):
    with pytest.raises(SpatialError, match=why):
        resolve(ref, boxes, (S, S), name="soda can")


def test_pixels_where_the_frame_is_not_the_cameras():
    assert resolve(Reference("right"), [box(30, 70), box(98, 70)], (200, 100)) == 1
    assert resolve(Reference("front"), [box(30, 90), box(98, 40)], (200, 100)) == 0


def test_distinct_suppresses_one_objects_patches():
    a, a2, b = (10, 10, 30, 40), (12, 11, 31, 41), (60, 10, 80, 40)
    part = (14, 20, 26, 38)  # a patch's box inside a's
    assert distinct([a, a2, part, b]) == [a, b]


def test_ground_resolves_a_spatial_query_through_ranked_detections(monkeypatch):
    from openmoo.detect.base import Detection, QueryResult
    from openmoo.episode import SpatialQuery, ground, query_label

    class Fake:
        name, version = "fake", "0"

        def detect(self, image, queries, top_k=5):
            out = []
            for k, q in enumerate(queries):
                found = [MID, (MID[0] + 1, MID[1], MID[2] + 1, MID[3]), RIGHT, LEFT] if q.endswith("soda can") else [NEAR]
                out.append(QueryResult(k, [Detection(tuple(map(float, b)), 0.9) for b in found[:top_k]]))
            return out

    rgb = np.zeros((S, S, 3), np.uint8)
    q = SpatialQuery("soda can", Reference("left", 2))
    assert ground(Fake(), rgb, [q]) == [tuple(map(float, MID))]
    assert ground(Fake(), rgb, [SpatialQuery("soda can", Reference("left")), "bowl"]) == [tuple(map(float, LEFT)), tuple(map(float, NEAR))]
    with pytest.raises(SpatialError, match="no 5th"):
        ground(Fake(), rgb, [SpatialQuery("soda can", Reference("left", 5))])
    assert query_label(q, "soda can") == "soda can (the second one from the left)"
    with pytest.raises(ValueError, match="learned"):
        ground("oracle", rgb, [q])
