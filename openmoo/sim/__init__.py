"""Simulated tabletop: scene builder, gymnasium env, skills (success predicates) and the scripted expert."""

from openmoo.sim.env import ACTION_HIGH, ACTION_LOW, CONTROL_HZ, TabletopEnv
from openmoo.sim.skills import SKILLS, get_skill, register_skill
from openmoo.sim.variants import VARIANTS, get_variant, register_variant

GYM_ID = "openmoo/Tabletop-v0"


def register_gym() -> None:
    """Register ``openmoo/Tabletop-v0`` with gymnasium (also done by gymnasium's plugin entry point)."""
    import gymnasium as gym

    if GYM_ID not in gym.registry:
        gym.register(id=GYM_ID, entry_point="openmoo.sim.env:TabletopEnv")


__all__ = [
    "ACTION_HIGH", "ACTION_LOW", "CONTROL_HZ", "GYM_ID", "SKILLS", "TabletopEnv", "VARIANTS",
    "get_skill", "get_variant", "register_gym", "register_skill", "register_variant",
]
