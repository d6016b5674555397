"""The env as gymnasium users reach it: each test runs a fresh interpreter that imports only what a
user imports, so nothing registered by the test session can hide a missing registration."""

import json
import os
import subprocess
import sys

import gymnasium as gym
import numpy as np

from openmoo.sim import TabletopEnv  # registers openmoo/Tabletop-v0 in this process too


def _run(code: str) -> dict:
    """Run ``code`` in a fresh interpreter; it prints one JSON line last."""
    env = os.environ | {"HF_HUB_OFFLINE": "1"}
    p = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True, text=True, env=env, timeout=180)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_make_after_importing_openmoo_sim_passes_gymnasiums_checker():
    out = _run("""
import json, warnings
import gymnasium as gym
from gymnasium.utils.env_checker import check_env
import openmoo.sim

gym.register_envs(openmoo.sim)
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    env = gym.make("openmoo/Tabletop-v0", skill="place_into")
    check_env(env.unwrapped)
    openmoo.sim.register_gym()  # already registered on import: a no-op, not an "Overriding" warning
    obs, info = env.reset(seed=0)
    obs, *_ = env.step(env.action_space.sample())
print(json.dumps({"instruction": info["instruction"], "in_space": bool(env.observation_space.contains(obs)),
                  "warnings": [str(w.message) for w in caught if "WARN:" in str(w.message) or "ERROR:" in str(w.message)]}))
""")
    assert out["warnings"] == []
    assert "into" in out["instruction"] and out["in_space"]


def test_make_vec_async_steps_with_sampled_actions():
    out = _run("""
import json
import gymnasium as gym
import openmoo.sim

envs = gym.make_vec("openmoo/Tabletop-v0", num_envs=2, vectorization_mode="async")
obs, info = envs.reset(seed=0)
envs.action_space.seed(0)
shapes, in_space = [], []
for _ in range(3):
    obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
    shapes.append({k: list(v.shape) for k, v in obs.items()})
    in_space.append(bool(envs.observation_space.contains(obs)))
envs.close()
print(json.dumps({"shapes": shapes, "in_space": in_space, "seeds": info["seed"].tolist()}))
""")
    assert out["shapes"] == [{"rgb": [2, 128, 128, 3], "seg": [2, 128, 128], "proprio": [2, 8]}] * 3
    assert all(out["in_space"])
    assert out["seeds"][0] != out["seeds"][1]  # each subprocess runs its own scene


def test_make_vec_async_spawn_after_the_parent_has_rendered():
    """A forked child cannot use the parent's EGL context; with context="spawn" each child makes its own."""
    out = _run("""
import json
import gymnasium as gym
import openmoo.sim

env = gym.make("openmoo/Tabletop-v0", segmentation=False)
env.reset(seed=0)  # this process now holds a GL context
envs = gym.make_vec("openmoo/Tabletop-v0", num_envs=2, vectorization_mode="async",
                    vector_kwargs={"context": "spawn"}, segmentation=False)
obs, info = envs.reset(seed=0)
obs, *_ = envs.step(envs.action_space.sample())
envs.close()
print(json.dumps({"rgb": list(obs["rgb"].shape), "spread": float(obs["rgb"].std())}))
""")
    assert out["rgb"] == [2, 128, 128, 3] and out["spread"] > 1  # rendered frames, not blank ones


def test_make_vec_sync_matches_single_envs_with_the_same_seeds():
    envs = gym.make_vec("openmoo/Tabletop-v0", num_envs=2, vectorization_mode="sync", segmentation=False)
    obs, info = envs.reset(seed=[3, 4])
    single = TabletopEnv(segmentation=False)
    for i, seed in enumerate((3, 4)):
        o, inf = single.reset(seed=seed)
        assert info["instruction"][i] == inf["instruction"]
        np.testing.assert_array_equal(obs["rgb"][i], o["rgb"])
    envs.close()
    single.close()
