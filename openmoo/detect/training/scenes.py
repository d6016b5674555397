"""Random scenes of catalog objects for training and benchmarking detectors (uses the simulator's
scene builder and renderer; the detectors themselves never import the simulator)."""

from __future__ import annotations

import mujoco
import numpy as np

MIN_PIXELS = 12  # an object showing fewer pixels is not queried as present
VARIANT_NAMES = ("default", "table_checker", "table_grid", "table_dots", "env_dim_warm", "env_dark_room", "env_bright_office")


def render_scene(objs: list, rng: np.random.Generator, image_size: int = 128, n_range=(2, 6), variant: str | None = None,
                 first=None, extra: list | None = None, skill: str = "pick") -> tuple[np.ndarray, np.ndarray, list]:
    """A random scene of catalog objects: (rgb, seg (object index or -1), objects in the scene).
    ``first`` forces that object in as object 0, ``extra`` forces distractors in (before random ones);
    object 0 starts in ``skill``'s pose (pick: natural, knock_over: upright, place_upright: lying)."""
    from openmoo.sim.layout import place_objects
    from openmoo.sim.render import FrameRenderer
    from openmoo.sim.scene import build_mjcf
    from openmoo.sim.skills import get_skill
    from openmoo.sim.variants import get_variant
    from openmoo.sim.world import World

    n = int(rng.integers(n_range[0], n_range[1] + 1))
    order = rng.permutation(len(objs))
    forced = list(extra or [])
    chosen = forced + [objs[i] for i in order if objs[i] is not first and objs[i] not in forced]
    head = [first] if first is not None else [chosen.pop(0)]
    n = max(n, len(forced) + 1)
    placed = place_objects(get_skill(skill), head, chosen[: 3 * n], n - 1, rng)
    var = get_variant(variant or VARIANT_NAMES[rng.integers(len(VARIANT_NAMES))])
    hand = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.15, 0.2), rng.uniform(0.12, 0.32)])
    model = mujoco.MjModel.from_xml_string(build_mjcf(placed, var, hand, np.array([1.0, 0, 0, 0]), image_size))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    world = World(model, data, placed)
    with FrameRenderer(model, image_size) as r:
        rgb, ids = r.rgb(data), r.geom_ids(data)
    seg = np.full(ids.shape, -1, np.int32)
    seg[ids >= 0] = world.geom_object[ids[ids >= 0]]
    return rgb, seg, [p.spec for p in placed]


def hard_distractors(target, objs: list, rng: np.random.Generator) -> list:
    """A same-colour object of another category and a same-category object, where the catalog has
    them: the distractors that make a detector bind colour and category together."""
    same_colour = [o for o in objs if o.color == target.color and o.category != target.category and not o.shape.container]
    same_category = [o for o in objs if o.category == target.category and o.id != target.id]
    return [pool[rng.integers(len(pool))] for pool in (same_colour, same_category) if pool]


def crop(rgb: np.ndarray, seg: np.ndarray, index: int, pad: int = 2) -> np.ndarray:
    """The object's bounding-box crop (an exemplar for image queries)."""
    ys, xs = np.nonzero(seg == index)
    y0, y1 = max(ys.min() - pad, 0), min(ys.max() + 1 + pad, rgb.shape[0])
    x0, x1 = max(xs.min() - pad, 0), min(xs.max() + 1 + pad, rgb.shape[1])
    return np.ascontiguousarray(rgb[y0:y1, x0:x1])


def training_generated_objects(seed: int, n: int) -> list:
    """Procedural objects for training: generator ``seed`` (refused if it is a held-out one), no
    held-out colour word in any name and no held-out (kind, colour) combination."""
    from openmoo.catalog.procedural import generate_objects
    from openmoo.detect.heldout import HELDOUT_GENERATOR_SEEDS, heldout_colour_words, heldout_combo

    if seed in HELDOUT_GENERATOR_SEEDS:
        raise ValueError(f"generator seed {seed} is held out for the benchmark (HELDOUT_GENERATOR_SEEDS in "
                         "openmoo/detect/heldout.py): train on another seed")
    return generate_objects(seed, n, exclude_words=heldout_colour_words(), accept=lambda k, c: not heldout_combo(k, c))


def training_recoloured_objects(catalog, seed: int, n: int, balance: bool = False) -> list:
    """Catalog shapes in new colours, for training composition: each a trainable catalog object (not
    held out) with its main colour replaced by a palette colour of another basic colour, named by
    that colour and its category's noun and synonyms ("teal soda can", "teal can of soda"). Never a
    held-out object's (category, basic colour), so "black soda can" stays a combination the detector
    has not seen, and never a held-out string (a catalog object's held-out paraphrase, a held-out
    colour word). Deterministic from ``seed``; ``split`` is "generated" (every phrasing trains).

    The colour is drawn from the palette as a whole (version 5's pool), or with ``balance`` first a
    basic colour family uniformly, then a palette colour of that family: the palette's 103 colours
    hold 22 greens and 3 blacks, so a palette-wide draw gives black 3.5 % of the pool, white 5 % and
    blue 20 %."""
    import dataclasses

    from openmoo.catalog.colours import families, text_families
    from openmoo.catalog.describe import object_colours, text_problems
    from openmoo.catalog.procedural import palette_names
    from openmoo.detect.heldout import HELDOUT_OBJECTS, HELDOUT_PARAPHRASE, heldout_colour_words

    held = [o for o in catalog if o.id in HELDOUT_OBJECTS]
    banned = {o.descriptions[HELDOUT_PARAPHRASE] for o in catalog} | {d for o in held for d in o.descriptions}
    bases = [o for o in catalog if o.id not in HELDOUT_OBJECTS and "color" in o.params and o.color]
    colours = palette_names(heldout_colour_words())
    if not bases or n <= 0:
        return []
    rng = np.random.default_rng([seed, 7])
    by_family: dict[str, list[str]] = {}
    for c in colours:
        for f in sorted(families(c)):
            by_family.setdefault(f, []).append(c)
    fams = sorted(by_family)
    out, names = [], set()
    for _ in range(100 * n):
        if len(out) == n:
            break
        if balance:
            family = by_family[fams[rng.integers(len(fams))]]
            base, colour = bases[rng.integers(len(bases))], family[rng.integers(len(family))]
        else:
            base, colour = bases[rng.integers(len(bases))], colours[rng.integers(len(colours))]
        fam = families(colour)
        if fam & text_families(base.color) or any(h.category == base.category and fam & text_families(h.color) for h in held):
            continue
        word = colour.replace("_", " ")
        spec = dataclasses.replace(base, id=f"recolour{seed}_{len(out):05d}", color=word, split="generated", eval_seen=False,
                                   params=base.params | {"color": colour}, source=f"{base.id} recoloured, seed {seed}")
        own, parts = object_colours(spec)
        # none that contradicts the object (a noun that is a colour word, "orange"; a synonym naming a part's colour)
        descriptions = tuple(d for d in dict.fromkeys(f"{word} {noun}" for noun in catalog.category_names[base.category])
                             if d not in banned and not text_problems(d, own, parts))
        if not descriptions or descriptions[0] in names:
            continue
        names.add(descriptions[0])
        out.append(dataclasses.replace(spec, name=descriptions[0], descriptions=descriptions))
    return out


def heldout_generated_objects(n: int) -> list:
    """The benchmark's procedural objects ("generated unseen objects"): the held-out generator seed
    and held-out (kind, colour) combinations only, so never a training object's name."""
    from openmoo.catalog.procedural import generate_objects
    from openmoo.detect.heldout import HELDOUT_GENERATOR_SEEDS, heldout_colour_words, heldout_combo

    return generate_objects(HELDOUT_GENERATOR_SEEDS[0], n, exclude_words=heldout_colour_words(), accept=heldout_combo)


def describes(a, b) -> bool:
    """Whether a description of ``a`` could fairly be read as one of ``b``, so that ``a`` is no
    negative while ``b`` is present: a basic colour in common and the same category ("green
    cucumber", "light green cucumber"), or, where one of them is a generated object (whose nouns
    are shape words), the same shape word ("royal blue cylinder", a blue soda can)."""
    from openmoo.catalog.colours import text_families

    same_colour = bool(text_families(a.color) & text_families(b.color)) or a.color == b.color
    generic = "generated" in (a.split, b.split)
    return a.id == b.id or (same_colour and (a.category == b.category or (generic and a.shape_word == b.shape_word)))


def attribute_negatives(present: list, pool: list, rng: np.random.Generator, index: Relations | None = None) -> list:
    """Hard negatives for the objects in a scene: per present object, an absent one of the same
    colour and another shape, and one of the same shape (category) and another colour; none of
    them describes any present object (:func:`describes`). ``index``: a :class:`Relations` over
    objects that include ``pool``, for the same answer (draw for draw) in array operations."""
    if index is not None:
        return index.attribute_negatives(present, pool, rng)
    from openmoo.catalog.colours import text_families as fam

    ok = [o for o in pool if not any(describes(o, p) for p in present)]
    out = []
    for p in present:
        same_colour = [o for o in ok if fam(o.color) & fam(p.color) and o.shape_word != p.shape_word]
        same_shape = [o for o in ok if o.category == p.category and not fam(o.color) & fam(p.color)]
        out += [pool_[rng.integers(len(pool_))] for pool_ in (same_colour, same_shape) if pool_]
    return list(dict.fromkeys(out))


class Relations:
    """:func:`describes` and :func:`attribute_negatives` over a fixed set of objects as array
    operations: detector training asks them of thousands of candidate negatives per image (the
    generated pool), which made choosing negatives cost as much as rendering. The answers are the
    functions' own, in the same order, so the random draws that follow are the same."""

    def __init__(self, objs: list):
        from openmoo.catalog.colours import text_families

        self.objs = list(objs)
        self.pos = {o.id: i for i, o in enumerate(self.objs)}
        if len(self.pos) != len(self.objs):
            raise ValueError("Relations needs objects with distinct ids")
        fams = sorted(set().union(*(text_families(o.color) for o in self.objs)))
        self._bit = {f: 1 << k for k, f in enumerate(fams)}
        self._codes = {key: {v: k for k, v in enumerate(sorted({getattr(o, key) for o in self.objs}))}
                       for key in ("color", "category", "shape_word")}
        self.fam = np.array([self._fam_bits(o) for o in self.objs], np.int64)
        self.code = {key: np.array([c[getattr(o, key)] for o in self.objs], np.int64) for key, c in self._codes.items()}
        self.generic = np.array([o.split == "generated" for o in self.objs])

    def _fam_bits(self, o) -> int:
        from openmoo.catalog.colours import text_families

        return sum(self._bit.get(f, 0) for f in text_families(o.color))

    def indices(self, objs: list) -> np.ndarray:
        try:
            return np.array([self.pos[o.id] for o in objs], np.int64)
        except KeyError as e:
            raise ValueError(f"object {e.args[0]!r} is not among the {len(self.objs)} objects of this index") from None

    def describes(self, b, idx: np.ndarray) -> np.ndarray:
        """describes(objs[j], b) (which is symmetric) for every j in ``idx``, as a bool array."""
        code = {key: self._codes[key].get(getattr(b, key), -1) for key in self._codes}
        same_colour = ((self.fam[idx] & self._fam_bits(b)) != 0) | (self.code["color"][idx] == code["color"])
        generic = self.generic[idx] | (b.split == "generated")
        same_kind = (self.code["category"][idx] == code["category"]) | (generic & (self.code["shape_word"][idx] == code["shape_word"]))
        return (idx == self.pos.get(b.id, -1)) | (same_colour & same_kind)

    def describes_any(self, idx: np.ndarray, present: list) -> np.ndarray:
        """For each of ``objs[j]``, j in ``idx``: whether it describes any of ``present`` (or one of them it)."""
        out = np.zeros(len(idx), bool)
        for p in present:
            out |= self.describes(p, idx)
        return out

    def attribute_negatives(self, present: list, pool: list, rng: np.random.Generator) -> list:
        """:func:`attribute_negatives`, the same draws."""
        idx = self.indices(pool)
        ok = idx[~self.describes_any(idx, present)]
        out = []
        for p in present:
            shared = (self.fam[ok] & self._fam_bits(p)) != 0
            same_colour = ok[shared & (self.code["shape_word"][ok] != self._codes["shape_word"].get(p.shape_word, -1))]
            same_shape = ok[(self.code["category"][ok] == self._codes["category"].get(p.category, -1)) & ~shared]
            out += [self.objs[int(c[rng.integers(len(c))])] for c in (same_colour, same_shape) if len(c)]
        return list(dict.fromkeys(out))
