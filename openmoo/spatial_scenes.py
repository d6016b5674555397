"""Scenes where only a spatial word tells the instruction's object from others like it, and the
measurement of the spatial resolver with the detector in the loop.

    python -m openmoo.spatial_scenes --bench --scenes 200      # share of references resolved to the right object

A scene for a reference ("pick the soda can on the left") holds the target and one or two more
objects matching its bare description (other catalog objects of its category: "soda can" -> red,
blue, ... soda cans; copies of the object where the description names one object), its anchors
(the bowl of "nearest to the bowl") and the instruction's other object, placed by the simulator's
usual layout. The target is instruction object 0 (what the success predicate judges), so a layout is
kept only where the ground truth (the objects' table positions, with ``MARGIN`` to spare) makes the
reference pick object 0: layouts are tried with seeds derived from the episode's seed, in order.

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
    return False


def build(env: TabletopEnv, skill: str, descriptions: tuple[str, ...], references: tuple, seed: int,
          alike: int | None = None) -> tuple[int, dict, dict]:
    """(episode seed, reset options, first observation) of a scene where every reference means its
    instruction object (see the module docstring); the env is left reset to it. RuntimeError when no
    layout of ``MAX_TRIES`` fits; ValueError for "the other X" (not built yet)."""
    if any(r is not None and r.kind == "other" for r in references):
        raise ValueError("scenes for 'the other X' are not built yet: say which one another way ('the X on the right')")
    catalog = env.catalog
    for t in range(MAX_TRIES):
        s = seed if t == 0 else (seed * 7919 + t * 104_729) % (2**31)
        rng = np.random.default_rng(s + 17)
        ids, distractors = scene_objects(skill, descriptions, references, catalog, rng, alike)
        options = {"skill": skill, "objects": ids, "distractors": distractors}
        try:
            obs, _ = env.reset(seed=s, options=dict(options))
        except RuntimeError:  # these objects do not fit on the table in this layout
            continue
        specs = [o.spec.id for o in env.episode.objects]
        ok = True
        for k, (desc, ref) in enumerate(zip(descriptions, references)):
            if ref is None:
                continue
            like = {o.id for o in matching(catalog, desc)}
            alike_idx = [i for i, sp in enumerate(specs) if sp in like]
            anchor_idx = [next((i for i, sp in enumerate(specs) if sp in {o.id for o in matching(catalog, a)}), -1) for a in ref.anchors]
            ok = ok and -1 not in anchor_idx and truth(env, k, ref, alike_idx, anchor_idx)
        if ok:
            return s, options, obs
    raise RuntimeError(f"no layout in {MAX_TRIES} tries where {', '.join(r.say(d) for d, r in zip(descriptions, references) if r)} "
                       "is clear")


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


def bench(scenes: int = 200, detector: str = "miniowl", seed: int = BENCH_SEED, progress: bool = True) -> dict:
    """Over ``scenes`` generated pick scenes (the kinds in turn, a category drawn per scene), the share
    of references the resolver, fed the detector's boxes of the first frame, resolves to the right
    object (the one whose ground-truth box the chosen box overlaps most)."""
    from openmoo.detect import boxes_from_segmentation
    from openmoo.episode import SpatialQuery, ground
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
            box = ground(detector, obs["rgb"], [SpatialQuery(noun, ref)])[0]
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
            "rows": rows, "seconds": round(time.time() - t0, 1)}


def format_bench(r: dict) -> str:
    lines = [f"spatial references, {r['detector']} on the first frame: {r['right']}/{r['scenes']} resolved to the right object "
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
    args = p.parse_args(argv)
    if not args.bench:
        p.print_help()
        return 2
    print(format_bench(bench(args.scenes, args.detector, args.seed)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
