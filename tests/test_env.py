import numpy as np
import pytest

from openmoo.catalog import SKILLS, load_catalog
from openmoo.sim import TabletopEnv
from openmoo.sim.env import ACTION_HIGH
from openmoo.sim.skills import get_skill


def _one_per_category(skill, role="target"):
    cat = load_catalog()
    seen, out = set(), []
    for o in cat.eligible(skill, role):
        if o.category not in seen:
            seen.add(o.category)
            out.append(o)
    return out


def _partner(skill, obj):
    cat = load_catalog()
    roles = get_skill(skill).roles
    if len(roles) == 1:
        return [obj.id]
    other = next(o for o in cat.eligible(skill, roles[1], "core") if o.id != obj.id)
    return [obj.id, other.id]


@pytest.mark.parametrize("skill", list(SKILLS))
def test_every_skill_resets_and_steps_on_every_category(skill):
    env = TabletopEnv(skill=skill, segmentation=True)
    for k, obj in enumerate(_one_per_category(skill)):
        obs, info = env.reset(seed=k, options={"objects": _partner(skill, obj)})
        assert info["targets"][0] == obj.id and 2 <= len(info["objects"]) - len(get_skill(skill).roles) <= 4
        assert obs["rgb"].shape == (128, 128, 3) and obs["rgb"].dtype == np.uint8
        assert obs["proprio"].shape == (8,) and obs["proprio"].dtype == np.float32
        assert obs["seg"].shape == (128, 128)
        assert 0 in np.unique(obs["seg"]), f"{obj.id} not visible in the first frame"
        for _ in range(2):
            obs, r, term, trunc, info = env.step(np.zeros(7, np.float32))
        assert not term and info["failure"] is None and np.isfinite(obs["proprio"]).all()
    env.close()


def test_same_seed_same_first_frame_and_different_seed_differs():
    a, b = TabletopEnv(skill="pick"), TabletopEnv(skill="pick")
    oa, ia = a.reset(seed=7)
    ob, ib = b.reset(seed=7)
    assert ia["instruction"] == ib["instruction"]
    np.testing.assert_array_equal(oa["rgb"], ob["rgb"])
    oc, _ = b.reset(seed=8)
    assert not np.array_equal(oa["rgb"], oc["rgb"])
    b.reset(seed=7)  # and the same actions from the same seed give the same frames
    for _ in range(3):
        oa, *_ = a.step(np.full(7, 0.01, np.float32))
        ob, *_ = b.step(np.full(7, 0.01, np.float32))
    np.testing.assert_array_equal(oa["rgb"], ob["rgb"])


def test_action_is_clipped_and_counted():
    env = TabletopEnv(skill="pick", segmentation=False)
    obs, _ = env.reset(seed=0)
    z0 = obs["proprio"][2]
    obs, _, _, _, info = env.step(np.array([0, 0, 1.0, 0, 0, 0, 5.0], np.float32))
    assert info["clipped"] == 2 and info["clipped_total"] == 2
    assert env.commanded_pos[2] - z0 == pytest.approx(ACTION_HIGH[2], abs=1e-6)
    assert obs["proprio"][2] - z0 == pytest.approx(ACTION_HIGH[2], abs=0.01)  # the hand follows with a short lag


def test_nan_action_raises():
    env = TabletopEnv(skill="pick", segmentation=False)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([np.nan, 0, 0, 0, 0, 0, 0], np.float32))
    with pytest.raises(ValueError, match="7 values"):
        env.step(np.zeros(3))


def test_physics_blowup_ends_episode_flagged_never_success():
    env = TabletopEnv(skill="pick", segmentation=False)
    env.reset(seed=0)
    env.world.set_obj_pose(1, [2.0, 0.0, 0.05])  # a distractor thrown off the table
    obs, r, term, trunc, info = env.step({"action": np.zeros(7), "terminate": 1})
    assert term and r == 0.0 and not info["success"] and "left the workspace" in info["failure"]
    env.reset(seed=1)
    env.data.qvel[0] = np.nan
    _, r, term, _, info = env.step(np.zeros(7))
    assert term and not info["success"] and "NaN" in info["failure"]


def test_time_limit_truncates_and_judges():
    env = TabletopEnv(skill="pick", segmentation=False)
    env.reset(seed=0)
    for _ in range(get_skill("pick").max_steps):
        _, _, term, trunc, info = env.step(np.zeros(7))
    assert trunc and not term and info["success"] is False and "lifted" in info["reason"]
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(7))


def test_bad_names_list_valid_choices():
    with pytest.raises(ValueError, match="valid skills"):
        TabletopEnv(skill="fly")
    with pytest.raises(ValueError, match="valid splits"):
        TabletopEnv(split="test")
    with pytest.raises(ValueError, match="valid variants"):
        TabletopEnv(variant="moon")
    env = TabletopEnv(skill="knock_over")
    with pytest.raises(ValueError, match="cannot be the target of knock_over"):
        env.reset(seed=0, options={"objects": ["yellow banana"]})
    with pytest.raises(ValueError, match="closest"):
        env.reset(seed=0, options={"objects": ["yelow bananna"]})
