"""Success predicates on constructed states: each skill's true and false cases."""

import numpy as np
import pytest

from openmoo.sim import TabletopEnv
from openmoo.sim.geometry import quat_mul, yaw_quat

LYING = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0])


def _env(skill, objects):
    env = TabletopEnv(skill=skill, segmentation=False)
    env.reset(seed=0, options={"objects": objects, "n_distractors": 2})
    return env


def _grasp_at(env, i, lift):
    """Put object i `lift` metres up, between closed fingers."""
    w = env.world
    o = w.obj(i)
    pos = o.pos + [0, 0, lift]
    w.set_obj_pose(i, pos, [1, 0, 0, 0])
    width = 2 * o.shape.half_extents[0]
    w.set_hand(w.obj(i).to_world(o.shape.grasp_point), gap=width - 0.002)


def test_pick():
    env = _env("pick", ["red soda can"])
    ok, why = env.success()
    assert not ok and "lifted 0.00" in why
    _grasp_at(env, 0, 0.17)
    ok, why = env.success()
    assert ok, why
    assert "held" in why
    env.world.set_hand([0.2, -0.1, 0.3])  # lifted but not held (e.g. thrown): not a pick
    assert not env.success()[0]


def test_move_near():
    env = _env("move_near", ["red apple", "blue plastic bowl"])
    w = env.world
    assert not env.success()[0]  # starts >= 0.22 m apart
    y = w.obj(1).pos
    w.set_obj_pose(0, [y[0] + 0.12, y[1], w.obj(0).pos[2]])
    w.set_hand([0.3, -0.2, 0.3])
    ok, why = env.success()
    assert ok, why
    w.set_obj_pose(0, [y[0] + 0.16, y[1], w.obj(0).pos[2]])
    assert not env.success()[0]


def test_move_near_requires_x_to_have_moved():
    env = _env("move_near", ["red apple", "blue plastic bowl"])
    w = env.world
    start = w.obj(0).pos.copy()
    w.set_obj_pose(1, [start[0] + 0.1, start[1], w.obj(1).pos[2]])  # Y brought next to X instead
    w.set_hand([0.3, -0.2, 0.3])
    ok, why = env.success()
    assert not ok and "moved 0.00" in why


def test_knock_over():
    env = _env("knock_over", ["red soda can"])
    w = env.world
    assert not env.success()[0]
    w.set_obj_pose(0, w.obj(0).pos + [0, 0, 0.002], quat_mul(yaw_quat(0.3), LYING))
    ok, why = env.success()
    assert ok, why


def test_place_upright():
    env = _env("place_upright", ["green water bottle"])
    w = env.world
    ok, why = env.success()
    assert not ok and "tilt 90" in why
    p = w.obj(0).pos
    w.set_obj_pose(0, [p[0], p[1], 0.001], [1, 0, 0, 0])
    ok, why = env.success()
    assert ok, why
    w.set_obj_pose(0, [p[0], p[1], 0.05], [1, 0, 0, 0])  # upright but floating above the table
    assert not env.success()[0]


@pytest.mark.parametrize("container", ["white bowl", "gray bin"])
def test_place_into(container):
    env = _env("place_into", ["red toy block", container])
    w = env.world
    assert not env.success()[0]
    c = w.obj(1)
    w.set_obj_pose(0, c.to_world([0.01, 0.01, c.shape.container.floor + 0.025]))
    w.set_hand([0.3, -0.2, 0.3])
    ok, why = env.success()
    assert ok, why
    w.set_obj_pose(0, c.to_world([0.2, 0.0, 0.025]))  # beside it
    assert not env.success()[0]


# ------------------------------------------------------------------------------ how failures end
def _ending(env, held):
    env.episode.held = held
    return env.ending()


def test_pick_endings_tell_never_grasped_dropped_and_held_too_low():
    env = _env("pick", ["red soda can"])
    assert _ending(env, False) == "never grasped"
    assert _ending(env, True) == "dropped"  # held at some step, not now
    _grasp_at(env, 0, 0.05)
    assert not env.success()[0] and _ending(env, True) == "held, not lifted"


def test_move_near_endings_tell_in_hand_too_far_and_not_moved():
    env = _env("move_near", ["red apple", "blue plastic bowl"])
    w = env.world
    assert _ending(env, False) == "never grasped"
    w.set_hand([0.3, -0.2, 0.3])
    assert _ending(env, True) == "released, not moved"
    w.set_obj_pose(0, w.obj(0).pos + [0.08, 0, 0])
    assert not env.success()[0] and _ending(env, True) == "released too far"
    _grasp_at(env, 0, 0.05)
    assert _ending(env, True) == "in hand at the end"


def test_knock_over_endings():
    env = _env("knock_over", ["red soda can"])
    assert _ending(env, False) == "not toppled"
    env.world.set_obj_pose(0, env.world.obj(0).pos + [0, 0, 0.002], quat_mul(yaw_quat(0.3), LYING))
    assert env.success()[0]  # the ending is asked of failures only; toppled and free is a success


def test_place_upright_endings_tell_upside_down_from_still_lying():
    env = _env("place_upright", ["green water bottle"])
    w = env.world
    w.set_hand([0.3, -0.2, 0.3])
    assert _ending(env, False) == "never grasped"
    assert _ending(env, True) == "still lying"
    p = w.obj(0).pos
    w.set_obj_pose(0, [p[0], p[1], 0.02], [0, 1, 0, 0])  # turned 180 degrees: standing on its head
    assert not env.success()[0] and _ending(env, True) == "upside down"
    w.set_obj_pose(0, [p[0], p[1], 0.05], [1, 0, 0, 0])
    assert not env.success()[0] and _ending(env, True) == "upright, not on the table"


def test_place_into_endings():
    env = _env("place_into", ["red toy block", "white bowl"])
    env.world.set_hand([0.3, -0.2, 0.3])
    assert _ending(env, False) == "never grasped"
    assert _ending(env, True) == "released outside"


def test_every_skill_ending_is_a_listed_word_and_episodes_report_theirs():
    from openmoo.sim.skills import ENDINGS, SKILLS

    for name in SKILLS:
        env = TabletopEnv(skill=name, segmentation=False)
        env.reset(seed=1)
        assert env.ending() in ENDINGS
    # a real episode: the hand never moves, so a pick runs to its time limit without a grasp
    env = TabletopEnv(skill="pick", segmentation=False)
    env.reset(seed=2)
    info = {}
    for _ in range(60):
        _, _, term, trunc, info = env.step(np.zeros(7, np.float32))
        if term or trunc:
            break
    assert trunc and not info["success"] and info["ending"] == "never grasped"
