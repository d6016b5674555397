"""Scenes where only a spatial word tells the instruction's object from others like it, and the
measurement of the spatial resolver with the detector in the loop.

    python -m openmoo.spatial_scenes --bench --scenes 200      # share of references resolved to the right object
    python -m openmoo.spatial_scenes --bench --scenes 200 --bare   # the same, the bare descriptions only (no catalog names)

A scene for a reference ("pick the soda can on the left") holds the target and one or two more
objects matching its bare description (other catalog objects of its category: "soda can" -> red,
blue, ... soda cans; copies of the object where the description names one object), its anchors
(the bowl of "nearest to the bowl") and the instruction's other object, placed by the simulator's
usual layout. The target is instruction object 0 (what the success predicate judges), so a layout is
kept only where the ground truth (the objects' table positions, with ``MARGIN`` to spare) makes the
reference pick object 0: layouts are tried with seeds derived from the episode's seed, in order.
A "between" reference is seldom met by chance, so there a layout that misses it is tried again with
object 0 moved onto the anchors' segment, the anchors moved apart where they stand too close and
the objects the draw found no room for put in (the reset option ``object_xy``, kept in the scene's
options, so a reset with them gives the same scene).

Ground truth reads the simulator (positions; the segmentation for the boxes a choice is scored
against): it is for building and scoring scenes only; the resolver sees the detector's boxes.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from openmoo.catalog import Catalog, CatalogError, ObjectSpec
from openmoo.sim.env import TabletopEnv

MARGIN = 0.05  # metres: the truth's winner leads the next by this much (left / right / front / back / near / far)
MAX_TRIES = 200  # layouts tried for one scene
BENCH_SEED = 6_000_000  # apart from the other benches' and evaluation seeds
BENCH_KINDS = ("left", "right", "front", "back", "left2", "near", "between")
LAYOUT_TRIES = 100  # anchor pairs tried on one drawn layout for a "between" scene
PAIR_DRAWS = 4000  # anchor pairs drawn to find those far enough apart
DRAWS = 30  # places drawn for one other object of such an arrangement


def matching(catalog: Catalog, description: str) -> list[ObjectSpec]:
    """The catalog objects a bare description names: itself where it is an object's id or name
    (copies of it then tell nothing but place), else every object whose name or a description is it
    or ends with it ("soda can" -> every soda can). Raises CatalogError with the closest names."""
    d = " ".join(description.lower().split())
    exact = [o for o in catalog if d in (o.id, o.name)]
    if exact:
        return exact
    found = [o for o in catalog if any(x == d or x.endswith(" " + d) for x in (o.name, *o.descriptions))]
    if not found:
        catalog.get(d)  # raises, with the closest names
    return found


def catalog_names(catalog: Catalog, description: str) -> tuple[str, ...]:
    """The names of the catalog objects a bare description matches (:func:`matching`), for the
    detector to be asked too (catalog expansion, :class:`openmoo.episode.SpatialQuery`): () where the
    description is itself one object's id or name (its copies have no other name) or matches no
    catalog object (a user's new category: the bare description is all there is)."""
    d = " ".join(description.lower().split())
    try:
        found = matching(catalog, description)
    except CatalogError:
        return ()
    if any(d in (o.id, o.name) for o in found):
        return ()
    return tuple(dict.fromkeys(o.name for o in found))


def spatial_query(catalog: Catalog | None, description: str, reference):
    """The :class:`openmoo.episode.SpatialQuery` for ``description`` and ``reference``, with the
    catalog names it and each anchor match (:func:`catalog_names`); ``catalog`` None: none (the bare
    descriptions only)."""
    from openmoo.episode import SpatialQuery

    if catalog is None:
        return SpatialQuery(description, reference)
    anchors = tuple(catalog_names(catalog, a) for a in reference.anchors)
    return SpatialQuery(description, reference, catalog_names(catalog, description), anchors if any(anchors) else ())


def _pick(rng: np.random.Generator, pool: list[ObjectSpec]) -> ObjectSpec:
    return pool[int(rng.integers(len(pool)))]


def scene_objects(skill: str, descriptions: tuple[str, ...], references: tuple, catalog: Catalog, rng: np.random.Generator,
                  alike: int | None = None) -> tuple[list[str], list[str]]:
    """(instruction object ids, distractor ids) for an instruction whose objects have references:
    each referenced description gets ``alike`` (default 1-2) more objects matching it, each anchor one."""
    from openmoo.sim.skills import get_skill

    roles = get_skill(skill).roles
    ids: list[str] = []
    for desc, role in zip(descriptions, roles):
        pool = [o for o in matching(catalog, desc) if role in o.roles(skill) and o.id not in ids]
        if not pool:
            raise CatalogError(f"no catalog object matching {desc!r} can be the {role} of {skill}")
        ids.append(_pick(rng, pool).id)
    distractors: list[str] = []
    for k, (desc, ref) in enumerate(zip(descriptions, references)):
        if ref is None or ref.kind == "other":
            continue
        same = [o.id for o in matching(catalog, desc) if o.id not in ids]
        n = (int(rng.integers(1, 3)) if alike is None else alike) + (ref.ordinal - 1)
        for _ in range(n):
            free = [i for i in same if i not in distractors]
            distractors.append(free[int(rng.integers(len(free)))] if free else ids[k])  # copies once the category runs out
        for a in ref.anchors:
            if not any(a in (catalog.get(i).name,) or i in [o.id for o in matching(catalog, a)] for i in ids + distractors):
                distractors.append(_pick(rng, matching(catalog, a)).id)
    return ids, distractors


def truth(env: TabletopEnv, index: int, reference, alike: list[int], anchors: list[int]) -> bool:
    """Whether ``reference`` means object ``index`` among the objects ``alike`` (indices, ``index``
    among them), by a clear ``MARGIN``, from the simulator's positions (x right, y away from the camera)."""
    pos = {i: env.world.obj(i).pos[:2] for i in range(len(env.episode.objects))}
    others = [i for i in alike if i != index]
    if not others and reference.kind != "other":
        return False
    kind, n = reference.kind, reference.ordinal
    if kind in ("left", "right", "front", "back"):
        axis, sign = (0, 1) if kind == "left" else (0, -1) if kind == "right" else (1, 1) if kind == "front" else (1, -1)
        vals = sorted(((sign * pos[i][axis], i) for i in alike))
        if len(vals) < n or vals[n - 1][1] != index:
            return False
        return all(abs(vals[n - 1][0] - vals[j][0]) >= MARGIN for j in (n - 2, n) if 0 <= j < len(vals))
    if kind in ("near", "far"):
        d = sorted(((np.linalg.norm(pos[i] - pos[anchors[0]]) * (1 if kind == "near" else -1), i) for i in alike))
        return d[0][1] == index and abs(d[1][0] - d[0][0]) >= MARGIN
    if kind == "between":
        return _between(pos, index, alike, anchors)
    return False


def _between(pos: dict, index: int, alike: list[int], anchors: list[int]) -> bool:
    """Whether object ``index`` is the one of ``alike`` between the two anchors: within the middle of
    the segment joining them, nearest its line (under 4 cm), the next one ``MARGIN`` farther off it."""
    a, b = pos[anchors[0]], pos[anchors[1]]
    ab = b - a
    best = []
    for i in alike:
        rel = pos[i] - a
        t = rel @ ab / (ab @ ab)
        off = abs(rel[0] * ab[1] - rel[1] * ab[0]) / np.linalg.norm(ab)
        if 0.15 < t < 0.85:
            best.append((off, i))
    best.sort()
    return bool(best) and best[0][1] == index and best[0][0] < 0.04 and (len(best) == 1 or best[1][0] - best[0][0] >= MARGIN)


def build(env: TabletopEnv, skill: str, descriptions: tuple[str, ...], references: tuple, seed: int,
          alike: int | None = None) -> tuple[int, dict, dict]:
    """(episode seed, reset options, first observation) of a scene where every reference means its
    instruction object (see the module docstring); the env is left reset to it. RuntimeError when no
    layout of ``MAX_TRIES`` fits; ValueError for "the other X" (not built yet).

    A drawn layout seldom puts object 0 between two anchors, so where the target's reference is
    "between" and the drawn layout does not fit, the layout is tried once more with object 0 (and
    the anchors, what is in the way and what the draw left out, where need be) placed anew
    (:func:`_between_layout`; the reset option ``object_xy``, in the options returned)."""
    if any(r is not None and r.kind == "other" for r in references):
        raise ValueError("scenes for 'the other X' are not built yet: say which one another way ('the X on the right')")
    catalog = env.catalog
    between = bool(references) and references[0] is not None and references[0].kind == "between"
    for t in range(MAX_TRIES):
        s = seed if t == 0 else (seed * 7919 + t * 104_729) % (2**31)
        rng = np.random.default_rng(s + 17)
        ids, distractors = scene_objects(skill, descriptions, references, catalog, rng, alike)
        options = {"skill": skill, "objects": ids, "distractors": distractors}
        try:
            obs, _ = env.reset(seed=s, options=dict(options))
        except RuntimeError:  # these objects do not fit on the table in this layout
            continue
        if _fits(env, descriptions, references):
            return s, options, obs
        if not between:
            continue
        xys = _between_layout(env, options, descriptions, references, s)
        if xys is None:
            continue
        options = options | {"object_xy": xys}
        try:
            obs, _ = env.reset(seed=s, options=dict(options))
        except RuntimeError:  # these places do not fit the layout reset ended with
            continue
        if _fits(env, descriptions, references) and _anchors_seen(env, descriptions[0], references[0]):
            return s, options, obs
    raise RuntimeError(f"no layout in {MAX_TRIES} tries where {', '.join(r.say(d) for d, r in zip(descriptions, references) if r)} "
                       "is clear")


def _roles(env: TabletopEnv, description: str, reference) -> tuple[list[int], list[int]]:
    """(indices of the scene's objects matching ``description``, index of each anchor's first match or -1)."""
    return _roles_among([o.spec.id for o in env.episode.objects], env.catalog, description, reference)


def _roles_among(specs: list[str], catalog: Catalog, description: str, reference) -> tuple[list[int], list[int]]:
    """:func:`_roles` among the objects ``specs`` (ids)."""
    like = {o.id for o in matching(catalog, description)}
    alike_idx = [i for i, sp in enumerate(specs) if sp in like]
    anchor_like = [{o.id for o in matching(catalog, a)} for a in reference.anchors]
    anchor_idx = [next((i for i, sp in enumerate(specs) if sp in ids), -1) for ids in anchor_like]
    return alike_idx, anchor_idx


def _anchors_seen(env: TabletopEnv, description: str, reference) -> bool:
    """Whether the first frame shows each anchor as a reset shows the instruction's objects (moved
    anchors may stand at the workspace's edge)."""
    from openmoo.sim.env import MIN_VISIBLE_PX

    seg = env.render_seg()
    return all((seg == a).sum() >= MIN_VISIBLE_PX for a in _roles(env, description, reference)[1])


def _fits(env: TabletopEnv, descriptions: tuple[str, ...], references: tuple) -> bool:
    """Whether every reference means its instruction object in the env's scene."""
    for k, (desc, ref) in enumerate(zip(descriptions, references)):
        if ref is None:
            continue
        alike_idx, anchor_idx = _roles(env, desc, ref)
        if -1 in anchor_idx or not truth(env, k, ref, alike_idx, anchor_idx):
            return False
    return True


def _between_layout(env: TabletopEnv, options: dict, descriptions: tuple[str, ...], references: tuple,
                    seed: int) -> list | None:
    """Reset option ``object_xy`` for the env's drawn layout of ``options`` where its target's
    "between" reference means object 0, or None (another kind; nothing fits). Object 0 goes on the
    anchors' segment with room on both sides, the anchors where they were drawn or, failing that, at a
    pair of places drawn far enough apart to hold it; every other object keeps its drawn place unless
    that is in the way (or another alike object would be as near the line), then it is drawn anew,
    as is each object the draw found no room for. The layout's own rules
    (:func:`openmoo.sim.layout.move_objects`) have the last word."""
    from openmoo.sim.layout import GAP, UNTURNED, as_asked, drawn_or_asked, footprint, move_objects
    from openmoo.sim.scene import WORKSPACE_HI, WORKSPACE_LO, PlacedObject
    from openmoo.sim.skills import get_skill

    ref = references[0] if references else None
    if ref is None or ref.kind != "between":
        return None
    ids = [*options["objects"], *options["distractors"]]
    alike, anchors = _roles_among(ids, env.catalog, descriptions[0], ref)
    if -1 in anchors or 0 in anchors or anchors[0] == anchors[1] or 0 not in alike or len(alike) < 2:
        return None
    specs, skill = [env.catalog.get(i) for i in ids], get_skill(env.episode.skill)
    drawn_objs = as_asked(specs, env.episode.objects)
    objs = [PlacedObject(sp, np.zeros(3), UNTURNED) if o is None else o  # those not drawn stand as move_objects puts them
            for o, sp in zip(drawn_objs, specs)]
    drawn = [None if o is None else np.round(o.pos[:2], 4) for o in drawn_objs]
    feet = [footprint(o) for o in objs]
    offset = [c - o.pos[:2] for o, (c, _r) in zip(objs, feet)]  # body origin to footprint centre
    radius = [r for _c, r in feet]
    inset = [r * 0.6 if k < len(skill.roles) else 0.0 for k, r in enumerate(radius)]  # as move_objects keeps them
    lo = [np.maximum(WORKSPACE_LO[:2] + e - d, WORKSPACE_LO[:2]) for e, d in zip(inset, offset)]  # body origins and footprints
    hi = [np.minimum(WORKSPACE_HI[:2] - e - d, WORKSPACE_HI[:2]) for e, d in zip(inset, offset)]  # on the workspace
    rng = np.random.default_rng(seed + 29)
    a, b = anchors

    def fits(k: int, xy: np.ndarray | None, plan: dict) -> bool:
        if xy is None or np.any(xy < lo[k]) or np.any(xy > hi[k]):
            return False
        c = xy + offset[k]
        if any(np.linalg.norm(c - (p + offset[j])) < radius[k] + radius[j] + GAP for j, p in plan.items()):
            return False
        return k not in alike or 0 not in plan or _between(plan | {k: xy}, 0, [0, k], anchors)

    def draw(k: int, plan: dict) -> np.ndarray | None:
        for _ in range(DRAWS):
            xy = np.round(rng.uniform(lo[k], hi[k]), 4)
            if fits(k, xy, plan):
                return xy
        return None

    at_a, at_b = rng.uniform(lo[a], hi[a], (PAIR_DRAWS, 2)), rng.uniform(lo[b], hi[b], (PAIR_DRAWS, 2))
    gap = np.linalg.norm(at_a + offset[a] - at_b - offset[b], axis=1)
    far = gap >= radius[a] + radius[b] + 2 * radius[0] + 2 * GAP  # room for object 0 between them
    pairs = [(np.round(x, 4), np.round(y, 4)) for x, y in zip(at_a[far], at_b[far])][:LAYOUT_TRIES]
    if drawn[a] is not None and drawn[b] is not None:
        pairs.insert(0, (drawn[a], drawn[b]))
    for pa, pb in pairs:
        plan = {a: pa}
        if not fits(b, pb, plan):
            continue
        plan[b] = pb
        d = float(np.linalg.norm(pb + offset[b] - pa - offset[a]))
        t_lo, t_hi = max(0.25, (radius[a] + radius[0] + GAP) / d), min(0.75, 1 - (radius[b] + radius[0] + GAP) / d)
        if t_lo > t_hi:
            continue
        xy = np.round(pa + rng.uniform(t_lo, t_hi) * (pb - pa), 4)
        if not fits(0, xy, plan):
            continue
        plan[0] = xy
        for k in range(1, len(objs)):
            if k not in plan:
                xy = drawn[k] if fits(k, drawn[k], plan) else draw(k, plan)
                if xy is None:
                    break
                plan[k] = xy
        else:
            if not _between(plan, 0, alike, anchors):
                continue
            xys = [None if drawn[k] is not None and np.array_equal(plan[k], drawn[k]) else [float(v) for v in plan[k]]
                   for k in range(len(objs))]
            try:
                move_objects(skill, drawn_or_asked(specs, env.episode.objects), [None if v is None else np.array(v) for v in xys])
            except RuntimeError:  # the pair distance or the push lane
                continue
            return xys
    return None


# ------------------------------------------------------------------------------ the bench
def _bench_reference(kind: str, rng: np.random.Generator, catalog: Catalog):
    from openmoo.freeform import Reference

    if kind == "left2":
        return Reference("left", 2)
    if kind == "near":
        return Reference("near", 1, (_anchor_noun(catalog, rng),))
    if kind == "between":
        a = _anchor_noun(catalog, rng)
        b = _anchor_noun(catalog, rng, exclude=a)
        return Reference("between", 1, (a, b))
    return Reference(kind)


_ANCHORS = ("bowl", "bin", "basket", "mug", "cereal box", "tissue box")


def _anchor_noun(catalog: Catalog, rng, exclude: str | None = None) -> str:
    pool = [a for a in _ANCHORS if a != exclude]
    return pool[int(rng.integers(len(pool)))]


def categories(catalog: Catalog) -> list[tuple[str, list[ObjectSpec]]]:
    """(bare description, its objects) for categories of 3 objects or more that can be picked: the
    words all their names end with ("soda can")."""
    out = []
    for cat in catalog.categories:
        objs = [o for o in catalog if o.category == cat and "target" in o.roles("pick")]
        if len(objs) < 3:
            continue
        words = [o.name.split() for o in objs]
        common = []
        for ws in zip(*(w[::-1] for w in words)):
            if len(set(ws)) != 1:
                break
            common.insert(0, ws[0])
        noun = " ".join(common)
        if noun and noun not in _ANCHORS and {o.id for o in matching(catalog, noun)} == {o.id for o in objs}:
            out.append((noun, objs))
    return out


def bench(scenes: int = 200, detector: str = "miniowl", seed: int = BENCH_SEED, progress: bool = True, expand: bool = True) -> dict:
    """Over ``scenes`` generated pick scenes (the kinds in turn, a category drawn per scene), the share
    of references the resolver, fed the detector's boxes of the first frame, resolves to the right
    object (the one whose ground-truth box the chosen box overlaps most). ``expand``: the detector is
    asked the catalog names of the bare description and anchors too (:func:`spatial_query`), as
    `moo run` does; False: the bare descriptions only. The scenes are built from catalog objects, so
    expansion names every object in them: it cannot show how objects outside the catalog fare."""
    from openmoo.detect import boxes_from_segmentation
    from openmoo.episode import ground
    from openmoo.spatial import SpatialError, iou

    env = TabletopEnv(skill="pick")
    cats = categories(env.catalog)
    rows, t0 = [], time.time()
    for k in range(scenes):
        kind = BENCH_KINDS[k % len(BENCH_KINDS)]
        rng = np.random.default_rng(seed + k)
        noun, _ = cats[int(rng.integers(len(cats)))]
        ref = _bench_reference(kind, rng, env.catalog)
        try:
            s, _, obs = build(env, "pick", (noun,), (ref,), seed + 1000 * k, alike=1 + int(rng.integers(2)))
        except RuntimeError:
            rows.append({"kind": kind, "noun": noun, "result": "no scene"})
            continue
        seg = obs["seg"]
        gt = boxes_from_segmentation(seg, list(range(len(env.episode.objects))))
        try:
            box = ground(detector, obs["rgb"], [spatial_query(env.catalog if expand else None, noun, ref)])[0]
            chosen = int(np.argmax([0.0 if g is None else iou(box, g) for g in gt]))
            result = "right" if chosen == 0 else "wrong"
        except SpatialError as e:
            result, box = "refused", str(e)
        rows.append({"kind": kind, "noun": noun, "reference": ref.say(noun), "seed": s, "result": result})
        if progress and (k + 1) % 25 == 0:
            done = [r for r in rows if r["result"] != "no scene"]
            print(f"  {k + 1}/{scenes}: {sum(r['result'] == 'right' for r in done)}/{len(done)} right, {time.time() - t0:.0f} s",
                  file=sys.stderr)
    env.close()
    scored = [r for r in rows if r["result"] != "no scene"]
    per_kind = {}
    for kind in BENCH_KINDS:
        rs = [r for r in scored if r["kind"] == kind]
        per_kind[kind] = {"right": sum(r["result"] == "right" for r in rs), "wrong": sum(r["result"] == "wrong" for r in rs),
                          "refused": sum(r["result"] == "refused" for r in rs), "n": len(rs)}
    right = sum(r["result"] == "right" for r in scored)
    return {"scenes": len(scored), "no_scene": len(rows) - len(scored), "right": right,
            "accuracy": right / len(scored) if scored else 0.0, "per_kind": per_kind, "detector": detector if isinstance(detector, str) else detector.name, "seed": seed,
            "expand": expand, "rows": rows, "seconds": round(time.time() - t0, 1)}


def format_bench(r: dict) -> str:
    how = "with catalog names" if r.get("expand", True) else "bare descriptions only"
    lines = [f"spatial references, {r['detector']} on the first frame ({how}): {r['right']}/{r['scenes']} resolved to the right object "
             f"({100 * r['accuracy']:.1f} %), {r['no_scene']} scenes could not be built, {r['seconds']} s"]
    for kind, c in r["per_kind"].items():
        lines.append(f"  {kind:8s} {c['right']:3d}/{c['n']:3d} right, {c['wrong']} wrong, {c['refused']} refused")
    lines += [f"  {x['result']}: {x['reference']!r} seed {x['seed']}" for x in r["rows"] if x["result"] in ("wrong", "refused")][:30]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m openmoo.spatial_scenes", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--bench", action="store_true", help="measure the resolver with the detector in the loop")
    p.add_argument("--scenes", type=int, default=200)
    p.add_argument("--detector", default="miniowl")
    p.add_argument("--seed", type=int, default=BENCH_SEED)
    p.add_argument("--bare", action="store_true", help="ask the detector the bare descriptions only (no catalog names)")
    args = p.parse_args(argv)
    if not args.bench:
        p.print_help()
        return 2
    print(format_bench(bench(args.scenes, args.detector, args.seed, expand=not args.bare)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
