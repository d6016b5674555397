"""The five skills: what each asks, how its scenes start, and when it has succeeded.

Success conditions follow RT-1's definitions (metres). Every predicate returns ``(ok, reason)``,
the reason saying why in numbers ("lifted 0.17 m >= 0.15 and held"). A skill's ``ending`` names how
a failed episode ended in a few fixed words ("never grasped", "upside down", ...; ``ENDINGS``), so
evaluations can count failures by kind.

Users add a skill with :func:`register_skill`; the expert (``openmoo.sim.expert``) needs an
oracle for it too (``register_oracle``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from openmoo.instruction import TEMPLATES
from openmoo.sim.world import ON_SIDE_COS, UPRIGHT_COS, World

LIFT_M = 0.15  # pick: at least 6 inches above where it started
NEAR_M = 0.15  # move near: centres within 0.15 m
MOVED_M = 0.05  # move near: X displaced by the robot by at least this much


@dataclass(frozen=True)
class Start:
    """What a predicate needs to know about how the episode began."""

    positions: tuple[np.ndarray, ...]  # each object's initial position
    up_cos: tuple[float, ...]  # each object's initial cos(tilt)


SuccessFn = Callable[[World, Start], "tuple[bool, str]"]
EndingFn = Callable[[World, Start, bool], str]  # (world, start, X held at some step) -> a failed episode's ending


@dataclass(frozen=True)
class Skill:
    name: str
    template: str
    roles: tuple[str, ...]  # role of object 0, 1 in the instruction
    target_pose: str  # natural | upright | lying: how object 0 starts
    max_steps: int  # time limit in control steps
    success: SuccessFn
    description: str
    ending: EndingFn | None = None  # how a failure ended (one of ENDINGS); None: "failed"


def _deg(cos: float) -> float:
    return float(np.degrees(np.arccos(np.clip(cos, -1, 1))))


def pick_success(w: World, s: Start) -> tuple[bool, str]:
    """Task: grasp X and lift it. Randomisations: X pose, 2-4 distractors.
    Success: X at least 0.15 m above its start and held by both fingers."""
    dz = float(w.obj(0).pos[2] - s.positions[0][2])
    held = w.is_grasped(0)
    ok = dz >= LIFT_M and held
    return ok, f"lifted {dz:.2f} m ({'>=' if dz >= LIFT_M else '<'} {LIFT_M}) and {'held' if held else 'not held'}"


def _moved(w: World, s: Start) -> float:
    """How far X's centre is from where it started, on the table plane (m)."""
    return float(np.linalg.norm(w.obj(0).pos[:2] - s.positions[0][:2]))


def move_near_success(w: World, s: Start) -> tuple[bool, str]:
    """Task: move X next to Y. Randomisations: X, Y at least 0.22 m apart, 2-4 distractors.
    Success: X's centre within 0.15 m of Y's (xy), X moved >= 0.05 m, X released."""
    x, y = w.obj(0).pos, w.obj(1).pos
    d = float(np.linalg.norm(x[:2] - y[:2]))
    moved = _moved(w, s)
    released = not w.hand_touches(0)
    ok = d <= NEAR_M and moved >= MOVED_M and released
    return ok, (
        f"ended {d:.2f} m from target ({'<=' if d <= NEAR_M else '>'} {NEAR_M}), moved {moved:.2f} m, "
        f"{'released' if released else 'still in hand'}"
    )


def knock_over_success(w: World, s: Start) -> tuple[bool, str]:
    """Task: knock X over. Randomisations: X upright, pose, 2-4 distractors clear of its far side.
    Success: X started upright and ends tilted more than 60 degrees, not in the hand."""
    tilt0, tilt = _deg(s.up_cos[0]), _deg(w.obj(0).up_cos)
    started = s.up_cos[0] >= UPRIGHT_COS
    free = not w.hand_touches(0)
    ok = started and w.obj(0).up_cos <= ON_SIDE_COS and free
    return ok, f"tilt {tilt0:.0f} -> {tilt:.0f} deg (need > 60 from upright start), {'free' if free else 'in hand'}"


def place_upright_success(w: World, s: Start) -> tuple[bool, str]:
    """Task: stand X up. Randomisations: X lying on its side with random yaw, 2-4 distractors.
    Success: X started on its side and ends within 20 degrees of vertical, on the table, released."""
    o = w.obj(0)
    started = s.up_cos[0] <= ON_SIDE_COS
    upright = o.up_cos >= UPRIGHT_COS
    on_table = o.bottom_z < 0.015
    free = not w.hand_touches(0)
    ok = started and upright and on_table and free
    return ok, (
        f"tilt {_deg(s.up_cos[0]):.0f} -> {_deg(o.up_cos):.0f} deg (need <= 20), bottom {o.bottom_z:.3f} m above table, "
        f"{'released' if free else 'still in hand'}"
    )


def inside(w: World, i: int, c: int) -> tuple[bool, str]:
    """Is object i's centre inside container c's interior (below rim + 4 cm)?"""
    box = w.obj(c)
    cont = box.shape.container
    p = box.rot.T @ (w.obj(i).pos - box.pos)  # in the container's frame
    if cont.radius is not None:
        r = float(np.hypot(p[0], p[1]))
        in_xy, xy = r <= cont.radius, f"{r:.3f} m from centre (radius {cont.radius:.3f})"
    else:
        hx, hy = cont.half_xy
        in_xy, xy = abs(p[0]) <= hx and abs(p[1]) <= hy, f"offset ({p[0]:.3f}, {p[1]:.3f}) m (half {hx:.3f} x {hy:.3f})"
    in_z = cont.floor - 0.01 <= p[2] <= cont.rim + 0.04
    return in_xy and in_z, f"{xy}, height {p[2]:.3f} m (rim {cont.rim:.3f})"


def place_into_success(w: World, s: Start) -> tuple[bool, str]:
    """Task: put X into container Y. Randomisations: X, Y >= 0.22 m apart, 2-4 distractors.
    Success: X's centre inside Y's interior, X released."""
    ok_in, why = inside(w, 0, 1)
    free = not w.hand_touches(0)
    return ok_in and free, f"{'inside' if ok_in else 'not inside'}: {why}, {'released' if free else 'still in hand'}"


# ------------------------------------------------------------------------------ how failures end
# A failed episode's ending, one of these words (plus "object not found" and "physics failure",
# which the episode runner and the env give before a skill is asked). "held" means both fingers on X
# at the end of some control step (``World.is_grasped``).
ENDINGS = ("object not found", "physics failure", "never grasped", "dropped", "held, not lifted", "in hand at the end",
           "released too far", "released, not moved", "not toppled", "upside down", "still lying", "upright, not on the table",
           "released outside", "failed")
UPSIDE_DOWN_COS = -UPRIGHT_COS  # within 20 degrees of upside down


def pick_ending(w: World, s: Start, held: bool) -> str:
    if not held:
        return "never grasped"
    return "held, not lifted" if w.is_grasped(0) else "dropped"


def move_near_ending(w: World, s: Start, held: bool) -> str:
    if not held:
        return "never grasped"
    if w.hand_touches(0):
        return "in hand at the end"
    return "released, not moved" if _moved(w, s) < MOVED_M else "released too far"


def knock_over_ending(w: World, s: Start, held: bool) -> str:
    return "in hand at the end" if w.obj(0).up_cos <= ON_SIDE_COS else "not toppled"


def place_upright_ending(w: World, s: Start, held: bool) -> str:
    if not held:
        return "never grasped"
    if w.hand_touches(0):
        return "in hand at the end"
    o = w.obj(0)
    if o.up_cos <= UPSIDE_DOWN_COS:
        return "upside down"
    return "upright, not on the table" if o.up_cos >= UPRIGHT_COS else "still lying"


def place_into_ending(w: World, s: Start, held: bool) -> str:
    if not held:
        return "never grasped"
    return "in hand at the end" if w.hand_touches(0) else "released outside"


SKILLS: dict[str, Skill] = {
    "pick": Skill("pick", TEMPLATES["pick"], ("target",), "natural", 60, pick_success, "lift X 0.15 m", pick_ending),
    "move_near": Skill(
        "move_near", TEMPLATES["move_near"], ("target", "reference"), "natural", 100, move_near_success,
        "carry X within 0.15 m of Y", move_near_ending,
    ),
    "knock_over": Skill(
        "knock_over", TEMPLATES["knock_over"], ("target",), "upright", 60, knock_over_success, "topple upright X",
        knock_over_ending,
    ),
    "place_upright": Skill(
        "place_upright", TEMPLATES["place_upright"], ("target",), "lying", 100, place_upright_success, "stand lying X up",
        place_upright_ending,
    ),
    "place_into": Skill(
        "place_into", TEMPLATES["place_into"], ("target", "container"), "natural", 100, place_into_success,
        "put X into container Y", place_into_ending,
    ),
}


def register_skill(skill: Skill) -> None:
    if skill.name in SKILLS:
        raise ValueError(f"skill {skill.name!r} already registered")
    SKILLS[skill.name] = skill


def get_skill(name: str) -> Skill:
    try:
        return SKILLS[name]
    except KeyError:
        raise ValueError(f"unknown skill {name!r}; valid skills: {', '.join(SKILLS)}") from None
