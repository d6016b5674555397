"""Simulated tabletop: scene builder, gymnasium env, skills (success predicates) and the scripted expert.

Importing this package registers the env with gymnasium as ``openmoo/Tabletop-v0``. gymnasium 1.x
loads no plugins; env packages register when imported (as ale_py and gymnasium_robotics do), and
``gym.register_envs`` is a no-op that keeps linters from calling the import unused:

    import gymnasium as gym
    import openmoo.sim

    gym.register_envs(openmoo.sim)
    env = gym.make("openmoo/Tabletop-v0", skill="pick")
    envs = gym.make_vec("openmoo/Tabletop-v0", num_envs=2, vectorization_mode="async")

``import openmoo`` alone does not register: the top-level package loads neither gymnasium nor MuJoCo,
so that ``openmoo.policy`` imports without the simulator.
"""

import gymnasium as gym

from openmoo.sim.env import ACTION_HIGH, ACTION_LOW, CONTROL_HZ, TabletopEnv
from openmoo.sim.skills import SKILLS, get_skill, register_skill
from openmoo.sim.variants import VARIANTS, get_variant, register_variant

GYM_ID = "openmoo/Tabletop-v0"


def register_gym() -> None:
    """Register ``openmoo/Tabletop-v0`` with gymnasium; idempotent. Importing ``openmoo.sim`` calls it,
    so call it yourself only after clearing ``gym.registry``."""
    if GYM_ID not in gym.registry:
        gym.register(id=GYM_ID, entry_point="openmoo.sim.env:TabletopEnv")


register_gym()

__all__ = [
    "ACTION_HIGH", "ACTION_LOW", "CONTROL_HZ", "GYM_ID", "SKILLS", "VARIANTS", "TabletopEnv",
    "get_skill", "get_variant", "register_gym", "register_skill", "register_variant",
]
