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
UNTURNED = np.array([1.0, 0.0, 0.0, 0.0])  # how a distractor that object_xy places past the draw stands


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
                hint = ("; the generated split's procedural objects exist only in scenes of `moo collect` / `moo dagger "
                        "--split generated --generated N`" if target_split == "generated" and not catalog.split("generated") else "")
                raise CatalogError(f"no object in split {target_split!r} can be the {role} of {skill.name}{hint}")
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


def footprint(obj: PlacedObject) -> tuple[np.ndarray, float]:
    """A placed object's footprint on the table: its centre (xy) and radius, as place_objects keeps
    footprints apart."""
    _z, offset, radius = _rest(obj.spec, obj.quat)
    return obj.pos[:2] + offset, radius


def check_object_xy(value) -> list[np.ndarray | None]:
    """The reset option ``object_xy`` read: a list with, per object, None or two finite numbers (x, y,
    metres) on the workspace; ValueError otherwise."""
    if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__len__"):
        raise ValueError(f"object_xy must be a list with None or (x, y) per object, got {value!r}")
    lo, hi = WORKSPACE_LO[:2], WORKSPACE_HI[:2]
    out = []
    for k, v in enumerate(value):
        if v is None:
            out.append(None)
            continue
        try:
            xy = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"object_xy[{k}] must be None or two numbers (x, y) in metres, got {v!r}") from None
        if xy.shape != (2,) or not np.all(np.isfinite(xy)):
            raise ValueError(f"object_xy[{k}] must be None or two finite numbers (x, y) in metres, got {v!r}")
        if np.any(xy < lo) or np.any(xy > hi):
            raise ValueError(f"object_xy[{k}] {xy.tolist()} is off the workspace: x in [{lo[0]}, {hi[0]}], "
                             f"y in [{lo[1]}, {hi[1]}]")
        out.append(xy)
    return out


def as_asked(asked: list[ObjectSpec], placed: list[PlacedObject]) -> list[PlacedObject | None]:
    """Each object asked for (the instruction's, then the distractors, in order) as the draw placed
    it, None where the draw found it no room: place_objects keeps a subsequence of them, in order, so
    each one placed is the first match left (copies of one object are alike)."""
    out, j = [], 0
    for spec in asked:
        if j < len(placed) and placed[j].spec.id == spec.id:
            out.append(placed[j])
            j += 1
        else:
            out.append(None)
    return out


def drawn_or_asked(asked: list[ObjectSpec], placed: list[PlacedObject]) -> list[PlacedObject | ObjectSpec]:
    """:func:`as_asked` with each object the draw found no room for given as its ObjectSpec: what
    :func:`move_objects` takes."""
    return [spec if o is None else o for o, spec in zip(as_asked(asked, placed), asked)]


def move_objects(skill: Skill, objects: list[PlacedObject | ObjectSpec], xys: list) -> list[PlacedObject]:
    """The objects asked for, each drawn one (a PlacedObject) with its body origin at ``xys[k]`` where
    that is not None (height and orientation kept), each the draw found no room for (its ObjectSpec)
    standing unturned at ``xys[k]``, or left out where that is None; held to the rules place_objects
    draws by (footprints clear of each other, the pair distance, the knock-over push lane, the
    instruction's objects' footprints on the workspace), except that a distractor put somewhere,
    which the robot need not reach, may overhang the workspace's edge (its footprint centre on it).
    A scene can so put objects where a spatial word needs them, farther apart than a draw would, while
    the rest keep their drawn poses. ValueError for more places than objects; RuntimeError where they
    do not fit."""
    if len(xys) > len(objects):
        raise ValueError(f"object_xy gives {len(xys)} places for the {len(objects)} objects asked for")
    xys = list(xys) + [None] * (len(objects) - len(xys))
    out, moved = [], []
    for o, xy in zip(objects, xys):
        if isinstance(o, PlacedObject):
            out.append(o if xy is None else PlacedObject(o.spec, np.array([xy[0], xy[1], o.pos[2]]), o.quat))
        elif xy is not None:
            z = _rest(o, UNTURNED)[0]
            out.append(PlacedObject(o, np.array([xy[0], xy[1], z + 0.002]), UNTURNED.copy()))
        else:
            continue
        moved.append(xy is not None)
    fp = [footprint(o) for o in out]
    for k, (c, r) in enumerate(fp):
        inset = r * 0.6 if k < len(skill.roles) else 0.0
        if moved[k] and (np.any(c < WORKSPACE_LO[:2] + inset) or np.any(c > WORKSPACE_HI[:2] - inset)):
            raise RuntimeError(f"{out[k].spec.name} at {np.round(out[k].pos[:2], 4).tolist()} reaches past the workspace")
    for i in range(len(out)):
        for j in range(i + 1, len(out)):
            if not (moved[i] or moved[j]):
                continue
            (ci, ri), (cj, rj) = fp[i], fp[j]
            if np.linalg.norm(ci - cj) < ri + rj + GAP:
                raise RuntimeError(f"{out[i].spec.name} and {out[j].spec.name} overlap")
            if i == 0 and j == 1 and len(skill.roles) == 2 and np.linalg.norm(ci - cj) < MIN_PAIR_DIST:
                raise RuntimeError(f"{out[0].spec.name} and {out[1].spec.name} are within {MIN_PAIR_DIST} m")
            if i == 0 and skill.name == "knock_over" and _in_push_lane(ci, cj, rj):
                raise RuntimeError(f"{out[j].spec.name} is in the push lane of {out[0].spec.name}")
    return out
