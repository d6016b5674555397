"""The spatial resolver (openmoo.spatial) on synthetic boxes, every reference kind, and its
refusals; ground() with SpatialQuery through a fake detector (no weights); and the simulator scenes
that put a spatial word's object where the word means it (openmoo.spatial_scenes, the reset option object_xy)."""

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


# ------------------------------------------------------------------------------ scenes (openmoo.spatial_scenes)
def _seg_centre(seg, i):
    v, u = np.nonzero(seg == i)
    return np.array([u.mean(), v.mean()])


def _image_point(env, i):
    """Where object i's bounding-box centre projects in the head camera's frame."""
    from openmoo.camera import project

    return project(env.world.obj(i).corners().mean(axis=0)[None], env.image_size)[0]


# reset(seed) of each skill before the object_xy option existed: object ids and drawn xy
_DRAWN = {
    ("pick", 3): (["pink_cupcake", "yellow_sponge", "blue_soda_can"],
                  [[0.140761, -0.084238], [-0.002692, 0.092612], [-0.11591, 0.008826]]),
    ("knock_over", 5): (["pink_soap_bottle", "orange_soda_can", "orange_carrot", "yellow_jar", "yellow_cereal_box"],
                        [[0.0837, 0.038409], [-0.133299, 0.061945], [0.172975, -0.056786], [0.010221, -0.047338],
                         [-0.182985, -0.059501]]),
    ("move_near", 8): (["yellow_rubber_duck", "black_dumbbell", "green_toy_block", "yellow_toy_block"],
                       [[-0.135378, -0.068253], [0.087402, -0.032504], [0.113597, 0.134631], [-0.026493, 0.112547]]),
}


@pytest.mark.parametrize("skill, seed", list(_DRAWN))
def test_a_reset_without_object_xy_draws_the_scene_it_always_did(skill, seed):
    from openmoo.sim.env import TabletopEnv

    env = TabletopEnv(skill=skill)
    env.reset(seed=seed)
    ids, xy = _DRAWN[(skill, seed)]
    assert [o.spec.id for o in env.episode.objects] == ids
    assert np.allclose([o.pos[:2] for o in env.episode.objects], xy, atol=1e-6)
    env.close()


def test_object_xy_moves_only_the_objects_it_names_and_the_episode_starts_there():
    from openmoo.sim.env import TabletopEnv
    from openmoo.sim.layout import move_objects
    from openmoo.sim.skills import get_skill

    env = TabletopEnv(skill="pick")
    asked = {"objects": ["pink_cupcake"], "distractors": ["yellow_sponge", "blue_soda_can"]}
    obs0, _ = env.reset(seed=3, options=asked)
    drawn = list(env.episode.objects)
    spots = [np.array([x, y]) for y in (0.1, 0.0, -0.1) for x in (0.15, -0.15, 0.05, -0.05)]
    xy = next(p for p in spots if np.linalg.norm(p - drawn[0].pos[:2]) > 0.1 and _fits(get_skill("pick"), drawn, p, move_objects))
    obs, _ = env.reset(seed=3, options=asked | {"object_xy": [xy.tolist()]})
    objs = env.episode.objects
    assert [o.spec.id for o in objs] == [o.spec.id for o in drawn]
    assert np.allclose(objs[0].pos[:2], xy) and np.allclose(objs[0].quat, drawn[0].quat)
    for o, d in zip(objs[1:], drawn[1:]):
        assert np.allclose(o.pos, d.pos) and np.allclose(o.quat, d.quat)
    now = env.world.obj(0).pos
    assert np.linalg.norm(now[:2] - xy) < 0.01  # settled where it was put
    assert np.allclose(env.episode.start.positions[0], now)  # the pick predicate lifts from here
    assert np.linalg.norm(_seg_centre(obs["seg"], 0) - _image_point(env, 0)) < 4  # the first frame shows it there
    assert np.linalg.norm(_seg_centre(obs["seg"], 0) - _seg_centre(obs0["seg"], 0)) > 5
    env.close()


def _fits(skill, placed, xy, move_objects):
    try:
        move_objects(skill, placed, [xy])
        return True
    except RuntimeError:
        return False


@pytest.mark.parametrize("value, why", [
    ("0.1 0.1", "a list"), (5, "a list"), ({"0": (0.0, 0.0)}, "a list"), ([("a", "b")], "two numbers"),
    ([(0.1,)], "two finite"), ([(float("nan"), 0.0)], "two finite"), ([(0.6, 0.0)], "off the workspace"),
])
def test_object_xy_refuses_bad_values(value, why):
    from openmoo.sim.env import TabletopEnv

    env = TabletopEnv(skill="pick")
    with pytest.raises(ValueError, match=why):
        env.reset(seed=3, options={"objects": ["pink_cupcake"], "distractors": ["yellow_sponge"], "object_xy": value})
    with pytest.raises(ValueError, match="give the distractors option"):
        env.reset(seed=3, options={"object_xy": [None]})
    with pytest.raises(ValueError, match="3 places for the 2 objects asked for"):
        env.reset(seed=3, options={"objects": ["pink_cupcake"], "distractors": ["yellow_sponge"], "object_xy": [None] * 3})


def test_object_xy_that_does_not_fit_the_layout_is_a_runtime_error():
    from openmoo.sim.env import TabletopEnv

    env = TabletopEnv(skill="pick")
    asked = {"objects": ["pink_cupcake"], "distractors": ["yellow_sponge", "blue_soda_can"]}
    env.reset(seed=3, options=asked)
    on_another = env.episode.objects[1].pos[:2].tolist()
    with pytest.raises(RuntimeError, match="overlap"):
        env.reset(seed=3, options=asked | {"object_xy": [on_another]})
    env.close()


def test_object_xy_places_a_distractor_the_draw_found_no_room_for():
    """Three bowls and a bin crowd the workspace: the draw leaves some out, object_xy puts them in."""
    from openmoo.sim.env import TabletopEnv
    from openmoo.sim.layout import as_asked

    env = TabletopEnv(skill="pick")
    asked = {"objects": ["red_soda_can"], "distractors": ["red_bowl", "white_bowl", "green_bowl", "gray_bin"]}
    specs = [env.catalog.get(i) for i in asked["objects"] + asked["distractors"]]
    env.reset(seed=0, options=asked)
    left_out = [k for k, o in enumerate(as_asked(specs, env.episode.objects)) if o is None]
    assert left_out
    xys = [(0.0, 0.0), (-0.21, -0.13), (0.21, -0.13), (-0.21, 0.15), (0.21, 0.15)]
    env.reset(seed=0, options=asked | {"object_xy": xys})
    assert [o.spec.id for o in env.episode.objects] == [s.id for s in specs]
    assert np.allclose([env.world.obj(k).pos[:2] for k in range(len(specs))], xys, atol=0.01)
    env.close()


@pytest.mark.parametrize("skill, noun, anchors, seed", [
    ("pick", "soda can", ("mug", "cereal box"), 1),
    ("pick", "soda can", ("bowl", "bin"), 2),
    ("place_upright", "water bottle", ("tissue box", "mug"), 3),
])
def test_between_scenes_build_with_the_target_between_the_anchors(skill, noun, anchors, seed):
    from openmoo.sim.env import TabletopEnv
    from openmoo.spatial_scenes import _roles, build, truth

    ref = Reference("between", 1, anchors)
    env = TabletopEnv(skill=skill)
    s, options, obs = build(env, skill, (noun,), (ref,), seed, alike=1)
    alike, anchor_idx = _roles(env, noun, ref)
    assert len(alike) == 2 and -1 not in anchor_idx and truth(env, 0, ref, alike, anchor_idx)
    moved_to = options["object_xy"][0]  # these layouts did not have it there by chance
    assert np.linalg.norm(env.world.obj(0).pos[:2] - moved_to) < 0.01
    assert np.linalg.norm(_seg_centre(obs["seg"], 0) - _image_point(env, 0)) < 4  # the detector's frame shows it there
    assert np.allclose(env.episode.start.positions[0], env.world.obj(0).pos)
    first = [env.world.obj(i).pos for i in range(len(env.episode.objects))]
    again, _ = env.reset(seed=s, options=options)  # what run_episode does with the scene
    assert np.array_equal(again["seg"], obs["seg"])
    assert np.allclose([env.world.obj(i).pos for i in range(len(first))], first)
    env.close()


# build() of the other kinds before "between" scenes moved objects: (episode seed, options, settled positions)
_BUILT = [
    (("soda can",), Reference("left"), 11, 1, 191838,
     {"skill": "pick", "objects": ["green_soda_can"], "distractors": ["yellow_soda_can"]},
     [[-0.1694, 0.065], [0.1573, 0.0187]]),
    (("soda can",), Reference("near", 1, ("bowl",)), 12, 1, 409215,
     {"skill": "pick", "objects": ["blue_soda_can"], "distractors": ["yellow_soda_can", "red_bowl"]},
     [[-0.0348, 0.0215], [-0.1875, -0.0918], [0.1448, -0.0639]]),
    (("soda can",), Reference("left", 2), 13, 1, 417134,
     {"skill": "pick", "objects": ["green_soda_can"], "distractors": ["purple_soda_can", "silver_soda_can"]},
     [[-0.0374, -0.067], [0.1494, 0.0645], [-0.1465, -0.0405]]),
    (("apple",), Reference("right"), 21, None, 21, {"skill": "pick", "objects": ["green_apple"], "distractors": ["yellow_apple"]},
     [[0.0405, 0.0608], [-0.1481, 0.121]]),
]


@pytest.mark.parametrize("descriptions, ref, seed, alike, s, options, xy", _BUILT)
def test_the_other_kinds_build_what_they_built_before(descriptions, ref, seed, alike, s, options, xy):
    from openmoo.sim.env import TabletopEnv
    from openmoo.spatial_scenes import build

    env = TabletopEnv(skill="pick")
    got_s, got_options, _ = build(env, "pick", descriptions, (ref,), seed, alike=alike)
    assert (got_s, got_options) == (s, options)
    assert np.allclose([env.world.obj(i).pos[:2] for i in range(len(env.episode.objects))], xy, atol=2e-4)
    env.close()
