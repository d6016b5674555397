"""Which objects an episode uses and where they start: the instruction's objects (from the split,
eligible for their roles), 2-4 distractors, placed within reach without overlap."""

from __future__ import annotations

import numpy as np

from openmoo.catalog import Catalog, CatalogError, ObjectSpec
from openmoo.sim.geometry import quat_mul, quat_to_mat, yaw_quat
from openmoo.sim.scene import WORKSPACE_HI, WORKSPACE_LO, PlacedObject
from openmoo.sim.skills import Skill
from openmoo.sim.variants import Variant

ROBOT_BASE_XY = np.array([0.0, -0.5])  # the arm reaches in from the camera side
MIN_PAIR_DIST = 0.22  # move near / place into: X and Y start at least this far apart
GAP = 0.015  # free space between footprints


def push_direction(xy: np.ndarray) -> np.ndarray:
    """Knock-over pushes away from the robot base (a direction visible in the image)."""
    d = np.asarray(xy[:2]) - ROBOT_BASE_XY
    return d / np.linalg.norm(d)


def choose_objects(
    catalog: Catalog, skill: Skill, split: str, variant: Variant, rng: np.random.Generator, n_range, options: dict
) -> tuple[list[ObjectSpec], list[ObjectSpec], int]:
    """The instruction's objects, distractor candidates (in the order to try) and how many to place."""
    explicit = options.pop("objects", None)
    if explicit is not None:
        if isinstance(explicit, str):
            explicit = [explicit]
        if len(explicit) != len(skill.roles):
            raise CatalogError(f"{skill.name} needs {len(skill.roles)} object(s) ({', '.join(skill.roles)}), got {len(explicit)}")
        role_objs = [catalog.get(k) for k in explicit]
        for o, role in zip(role_objs, skill.roles):
            catalog.require_role(o, skill.name, role)
    else:
        role_objs = []
        target_split = variant.object_split or split
        for k, role in enumerate(skill.roles):
            pool = [o for o in catalog.eligible(skill.name, role, target_split if k == 0 else split) if o not in role_objs]
            if not pool and k > 0:  # e.g. no container in this split: use a training one
                pool = [o for o in catalog.eligible(skill.name, role, "core") if o not in role_objs]
            if not pool:
                raise CatalogError(f"no object in split {target_split!r} can be the {role} of {skill.name}")
            role_objs.append(pool[rng.integers(len(pool))])

    names = options.pop("distractors", None)
    n = options.pop("n_distractors", None)
    if names is not None:
        distractors = [catalog.get(k) for k in names]
        n = len(distractors)
    else:
        n = int(rng.integers(n_range[0], n_range[1] + 1)) if n is None else int(n)
        taken = {o.id for o in role_objs}
        has_container = any(o.shape.container for o in role_objs)
        pool = [o for o in catalog.split(split) if o.id not in taken]
        if split != "train":
            pool += [o for o in catalog.split("core") if o.id not in taken and o not in pool]
        distractors = []  # candidates in order; place_objects keeps the first n that fit
        for i in rng.permutation(len(pool)):
            o = pool[i]
            if o.shape.container and has_container:
                continue  # at most one container per scene: they take a lot of table
            has_container |= o.shape.container is not None
            distractors.append(o)
    return role_objs, distractors, n


def _initial_quat(spec: ObjectSpec, pose: str, rng: np.random.Generator) -> np.ndarray:
    q = yaw_quat(rng.uniform(-np.pi, np.pi))
    if pose == "lying":  # lay the upright axis horizontal, then spin about z
        q = quat_mul(q, np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0]))
    return q


def _rest(spec: ObjectSpec, quat: np.ndarray) -> tuple[float, np.ndarray, float]:
    """For this orientation: the body-origin height that puts the object on the table, the xy offset
    of its footprint centre from the body origin, and the footprint radius about that centre."""
    c = spec.shape.corners() @ quat_to_mat(quat).T
    centre = (c[:, :2].min(axis=0) + c[:, :2].max(axis=0)) / 2
    return float(-c[:, 2].min()), centre, float(np.linalg.norm(c[:, :2] - centre, axis=1).max())


def place_objects(
    skill: Skill, role_objs: list[ObjectSpec], candidates: list[ObjectSpec], n_distractors: int, rng: np.random.Generator,
    tries: int = 200,
) -> list[PlacedObject]:
    """Sample non-overlapping poses: the instruction's objects first, in order, then the first
    ``n_distractors`` candidates that fit (at least 2 when there are that many candidates)."""
    need = min(2, n_distractors, len(candidates))
    for _attempt in range(20):
        placed: list[tuple[np.ndarray, float]] = []
        out: list[PlacedObject] = []
        for idx, spec in enumerate(list(role_objs) + list(candidates)):
            if len(out) == len(role_objs) + n_distractors:
                break
            pose = skill.target_pose if idx == 0 else "natural"
            pos = None
            for _ in range(tries if idx < len(role_objs) else tries // 4):
                quat = _initial_quat(spec, pose, rng)
                z, offset, radius = _rest(spec, quat)
                lo, hi = WORKSPACE_LO[:2] + radius * 0.6, WORKSPACE_HI[:2] - radius * 0.6
                xy = rng.uniform(lo, hi)
                if any(np.linalg.norm(xy - p) < radius + r + GAP for p, r in placed):
                    continue
                if idx == 1 and len(skill.roles) == 2 and np.linalg.norm(xy - placed[0][0]) < MIN_PAIR_DIST:
                    continue
                if skill.name == "knock_over" and idx > 0 and _in_push_lane(placed[0][0], xy, radius):
                    continue
                pos = np.array([xy[0] - offset[0], xy[1] - offset[1], z + 0.002])
                break
            if pos is None:
                if idx < len(role_objs):
                    break  # the instruction's objects must all fit: start over
                continue  # try the next candidate
            placed.append((xy, radius))
            out.append(PlacedObject(spec, pos, quat))
        if len(out) >= len(role_objs) + need:
            return out
    raise RuntimeError(f"could not place {[s.name for s in role_objs]} and {need} distractors on the table")


def _in_push_lane(target_xy: np.ndarray, xy: np.ndarray, radius: float) -> bool:
    """Keep the far side of a knock-over target clear so it can fall."""
    d = push_direction(target_xy)
    rel = xy - target_xy
    along, lateral = float(rel @ d), abs(float(rel[0] * d[1] - rel[1] * d[0]))
    return -0.08 < along < 0.28 and lateral < 0.1 + radius
