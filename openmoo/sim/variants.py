"""Scene appearance variants for the robustness evaluation (the paper's patterned tablecloths,
new environments, and additional open-world objects), selectable by name.

A variant changes only how the scene looks (table texture, lighting, background) or which objects
are the targets (``object_split``); the physics and the robot are the same in every variant.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Texture:
    """A MuJoCo builtin 2D texture: builtin in {flat, checker, gradient}, mark in {none, edge, cross, random}."""

    builtin: str = "flat"
    rgb1: tuple[float, float, float] = (0.72, 0.6, 0.45)
    rgb2: tuple[float, float, float] = (0.6, 0.48, 0.34)
    mark: str = "random"
    markrgb: tuple[float, float, float] = (0.55, 0.44, 0.32)
    random: float = 0.05
    repeat: tuple[float, float] = (4, 4)
    size: int = 128


@dataclass(frozen=True)
class Variant:
    name: str
    description: str
    table: Texture = field(default_factory=Texture)
    background: tuple[float, float, float] = (0.78, 0.8, 0.82)
    floor: tuple[float, float, float] = (0.35, 0.33, 0.32)
    light_diffuse: tuple[float, float, float] = (0.7, 0.7, 0.7)
    light_dir: tuple[float, float, float] = (0.2, 0.3, -1.0)
    ambient: tuple[float, float, float] = (0.35, 0.35, 0.35)
    object_split: str | None = None  # targets drawn from this split instead of the episode's split


VARIANTS: dict[str, Variant] = {
    v.name: v
    for v in [
        Variant("default", "light wooden table, grey wall, overhead light"),
        # Patterned tables (the paper's "patterned tablecloths").
        Variant(
            "table_checker",
            "red and white checked tablecloth",
            table=Texture("checker", (0.85, 0.2, 0.2), (0.95, 0.95, 0.92), mark="none", repeat=(6, 6)),
        ),
        Variant(
            "table_grid",
            "blue tablecloth with a white grid",
            table=Texture("flat", (0.25, 0.4, 0.75), (0.25, 0.4, 0.75), mark="edge", markrgb=(0.95, 0.95, 0.95), repeat=(8, 8)),
        ),
        Variant(
            "table_dots",
            "green tablecloth with scattered yellow dots",
            table=Texture("flat", (0.2, 0.5, 0.3), (0.2, 0.5, 0.3), mark="random", markrgb=(0.95, 0.85, 0.2), random=0.08, repeat=(3, 3)),
        ),
        # New environments: lighting, background, table material.
        Variant(
            "env_dim_warm",
            "dim warm light from the side",
            light_diffuse=(0.55, 0.42, 0.3),
            light_dir=(-0.8, 0.2, -0.6),
            ambient=(0.22, 0.18, 0.15),
        ),
        Variant(
            "env_dark_room",
            "dark walls and floor, black laminate table",
            table=Texture("flat", (0.16, 0.16, 0.18), (0.16, 0.16, 0.18), mark="random", markrgb=(0.25, 0.25, 0.27), random=0.02),
            background=(0.12, 0.12, 0.15),
            floor=(0.08, 0.08, 0.1),
        ),
        Variant(
            "env_bright_office",
            "white desk, blue wall, bright cool light",
            table=Texture("flat", (0.93, 0.93, 0.95), (0.93, 0.93, 0.95), mark="none"),
            background=(0.35, 0.5, 0.8),
            light_diffuse=(0.8, 0.85, 0.95),
            ambient=(0.45, 0.45, 0.5),
        ),
        # Additional open-world objects as targets.
        Variant("open_world_objects", "targets from the open_world object set", object_split="open_world"),
    ]
}


def register_variant(variant: Variant) -> None:
    if variant.name in VARIANTS:
        raise ValueError(f"variant {variant.name!r} already registered")
    VARIANTS[variant.name] = variant


def get_variant(name: str) -> Variant:
    try:
        return VARIANTS[name]
    except KeyError:
        raise ValueError(f"unknown variant {name!r}; valid variants: {', '.join(VARIANTS)}") from None
