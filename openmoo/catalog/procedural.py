"""Procedural objects beyond the catalog: new objects built from the catalog's shape builders with
random part layouts, colours from the measured palette (``colours.PALETTE``), sizes and patterns,
and names made of attribute and shape words, phrased several ways. Deterministic from a seed.

    from openmoo.catalog.procedural import generate_objects
    objs = generate_objects(seed=7, n=100)    # list[ObjectSpec], ready for the scene builder
    objs[0].descriptions   # ('large cerulean two-tone goblet', 'large cerulean goblet on a charcoal base', ...)

Each object is one of the :data:`KINDS` (a builder, its shape words, how its dimensions and
parts are drawn, and its patterns): a block, cylinder, ball, rod, ring, dumbbell, brick, bottle,
oval, peg, jar or goblet. Its main colour is any palette colour; a pattern (stripes, a band, a lid,
a cap, a tip, rings, a base, ...) takes a second colour that shares no basic colour with the main
one, so every description names what the object shows (``describe.text_problems`` passes on each).
Sizes: small / medium / large scale the drawn dimensions by 0.8 / 1.0 / 1.2, and the ranges keep
every object within the gripper's 0.095 m.

Which seeds, colour words and (kind, colour) combinations are held out for benchmarking is the
detector's business (``openmoo.detect.heldout``): this module generates whatever it is asked for.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from openmoo.catalog import ObjectSpec
from openmoo.catalog.colours import PALETTE, families
from openmoo.catalog.shapes import build_shape

SIZES = {"small": 0.8, "medium": 1.0, "large": 1.2}
SIZE_WORDS = {"small": ("small ", "little "), "medium": ("", ""), "large": ("large ", "big ")}
DENSITY = 500.0  # kg/m^3 over the colliding volume, for the mass (clipped to 0.02-0.3 kg)
SKILLS = {"pick": ("target",), "move_near": ("target", "reference")}


@dataclass(frozen=True)
class Pattern:
    """A second colour (or, without ``colour``, a layout) on some part of the object."""

    adjective: str  # before the noun: "striped"
    phrase: str  # after it, {c} = the second colour: "with {c} stripes"
    params: Callable[[str, np.random.Generator], dict]  # second colour (a COLORS name), rng -> builder parameters
    colour: bool = True


@dataclass(frozen=True)
class Kind:
    builder: str
    shape: str  # the catalog's shape word (cylinder, sphere, box, ...)
    dims: Callable[[np.random.Generator], dict]  # medium-size builder parameters
    nouns: Callable[[dict], tuple[str, str]]  # dimensions -> (noun, another noun for the same thing)
    plain: Callable[[str], dict]  # main colour -> parameters that give every part that colour
    patterns: tuple[Pattern, ...] = ()


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return round(float(rng.uniform(lo, hi)), 4)


def _block_dims(rng):
    sx, sy = _u(rng, 0.015, 0.035), _u(rng, 0.015, 0.055)
    return {"sx": sx, "sy": sy, "sz": _u(rng, 0.01, 0.04), "grasp_along": "x" if sx <= sy else "y"}


def _block_nouns(d):
    a, b, h = sorted((d["sx"], d["sy"])) + [d["sz"]]
    if max(a, b, h) < 1.3 * min(a, b, h):
        return ("cube", "block")
    if h < 0.5 * a:
        return ("slab", "flat block")
    if b > 1.8 * a:
        return ("bar", "long block")
    if h > 1.5 * b:
        return ("pillar", "tall block")
    return ("block", "box")


def _cylinder_nouns(d):
    ratio = d["h"] / (2 * d["r"])
    return ("disc", "flat cylinder") if ratio < 0.6 else ("tube", "tall cylinder") if ratio > 1.6 else ("cylinder", "canister")


def _rod_dims(rng):
    return {"length": _u(rng, 0.08, 0.16), "r": _u(rng, 0.008, 0.016), "taper": 1.0 if rng.random() < 0.6 else _u(rng, 0.45, 0.8)}


def _oval_dims(rng):
    rx = _u(rng, 0.024, 0.04)
    ry = _u(rng, 0.015, min(rx, 0.03))
    return {"rx": rx, "ry": ry, "rz": _u(rng, 0.012, ry)}


def _brick_dims(rng):
    return {"sx": _u(rng, 0.02, 0.04), "sy": _u(rng, 0.012, 0.022), "sz": _u(rng, 0.008, 0.016),
            "studs": [int(rng.integers(2, 5)), int(rng.integers(1, 3))]}


def _studs(d):
    return d["studs"][0] * d["studs"][1]


KINDS: dict[str, Kind] = {
    "block": Kind("box", "box", _block_dims, _block_nouns, lambda c: {"color": c}, (
        Pattern("striped", "with {c} stripes", lambda c, rng: {"stripe": c, "stripes": int(rng.integers(2, 5))}),
        Pattern("two-tone", "with a {c} top", lambda c, rng: {"top": c}),
    )),
    "cylinder": Kind("can", "cylinder", lambda rng: {"r": _u(rng, 0.02, 0.037), "h": _u(rng, 0.03, 0.13)}, _cylinder_nouns,
                     lambda c: {"color": c, "label": c, "top": c}, (
        Pattern("banded", "with a {c} band", lambda c, rng: {"label": c}),
        Pattern("lidded", "with a {c} lid", lambda c, rng: {"top": c}),
    )),
    "ball": Kind("ball", "sphere", lambda rng: {"r": _u(rng, 0.02, 0.036)}, lambda d: ("ball", "sphere"), lambda c: {"color": c}, (
        Pattern("ringed", "with {c} rings", lambda c, rng: {"seam": c}),
    )),
    "rod": Kind("rod", "elongated", _rod_dims, lambda d: ("rod", "stick") if d["taper"] == 1.0 else ("tapered rod", "tapered stick"),
                lambda c: {"color": c}, (
        Pattern("tipped", "with a {c} tip", lambda c, rng: {"cap": c, "cap_len": _u(rng, 0.02, 0.04)}),
    )),
    "ring": Kind("donut", "ring", lambda rng: {"R": _u(rng, 0.02, 0.026), "r": _u(rng, 0.008, 0.011), "n": int(rng.integers(8, 13))},
                 lambda d: ("ring", "hoop"), lambda c: {"color": c, "frosting": c}, (
        Pattern("two-tone", "with a {c} top", lambda c, rng: {"frosting": c}),
    )),
    "dumbbell": Kind("dumbbell", "composite", lambda rng: {"length": _u(rng, 0.09, 0.13), "r": _u(rng, 0.022, 0.032),
                                                          "handle": _u(rng, 0.008, 0.012)},
                     lambda d: ("dumbbell", "weight"), lambda c: {"color": c, "handle_color": c}, (
        Pattern("two-tone", "with a {c} handle", lambda c, rng: {"handle_color": c}),
    )),
    "brick": Kind("brick", "box", _brick_dims, lambda d: ("brick", "building block"), lambda c: {"color": c}, (
        Pattern("studded", "with {n} studs", lambda c, rng: {}, colour=False),
    )),
    "bottle": Kind("bottle", "cylinder", lambda rng: {"r": _u(rng, 0.024, 0.035), "h": _u(rng, 0.12, 0.2), "neck": _u(rng, 0.3, 0.55)},
                   lambda d: ("bottle", "flask"), lambda c: {"color": c, "cap": c, "label": c}, (
        Pattern("capped", "with a {c} cap", lambda c, rng: {"cap": c}),
        Pattern("labelled", "with a {c} label", lambda c, rng: {"label": c}),
    )),
    "oval": Kind("ellipsoid", "ellipsoid", _oval_dims, lambda d: ("oval", "pebble"), lambda c: {"color": c}, (
        Pattern("tipped", "with a {c} tip", lambda c, rng: {"tip": c}),
    )),
    "peg": Kind("pawn", "composite", lambda rng: {"r": _u(rng, 0.016, 0.026)}, lambda d: ("peg", "skittle"), lambda c: {"color": c}),
    "jar": Kind("jar", "cylinder", lambda rng: {"r": _u(rng, 0.026, 0.037), "h": _u(rng, 0.06, 0.12)}, lambda d: ("jar", "pot"),
                lambda c: {"color": c, "lid": c, "label": c}, (
        Pattern("lidded", "with a {c} lid", lambda c, rng: {"lid": c}),
        Pattern("labelled", "with a {c} label", lambda c, rng: {"label": c}),
    )),
    "goblet": Kind("trophy", "composite", lambda rng: {"r": _u(rng, 0.02, 0.034)}, lambda d: ("goblet", "chalice"),
                   lambda c: {"color": c, "base": c}, (
        Pattern("two-tone", "on a {c} base", lambda c, rng: {"base": c}),
    )),
}


def palette_names(exclude_words: Iterable[str] = ()) -> list[str]:
    """Palette colours (COLORS names) whose words include none of ``exclude_words``."""
    bad = set(exclude_words)
    return [n for n in PALETTE if not set(n.split("_")) & bad]


def phrasings(size: str, colour: str, nouns: tuple[str, str], pattern: Pattern | None, second: str | None, dims: dict) -> tuple[str, ...]:
    """The object's descriptions, the canonical name first: size + colour + pattern + shape words."""
    s, s2 = SIZE_WORDS[size]
    n0, n1 = nouns
    if pattern is None:
        out = [f"{s}{colour} {n0}", f"{s}{colour} {n1}", f"{s2}{n0} in {colour}", f"{s2}{colour} colored {n1}", f"{s}plain {colour} {n0}"]
    else:
        p = pattern.phrase.format(c=second, n=_studs(dims) if "studs" in dims else "")
        out = [f"{s}{colour} {pattern.adjective} {n0}", f"{s}{colour} {n0} {p}", f"{s2}{colour} {n1} {p}",
               f"{s2}{pattern.adjective} {n1} in {colour}", f"{n0} that is {colour} {p}"]
    return tuple(dict.fromkeys(" ".join(d.split()) for d in out))


def generate_object(seed: int, index: int, attempt: int = 0, colours: list[str] | None = None,
                    accept: Callable[[str, str], bool] | None = None) -> ObjectSpec:
    """Object ``index`` of generator ``seed`` (``attempt`` > 0: another draw, for a name already
    taken); ``accept(kind, main colour)`` False: that combination is drawn again."""
    rng = np.random.default_rng([seed, index, attempt])
    colours = colours or list(PALETTE)
    for _ in range(10_000):
        kind_name = list(KINDS)[rng.integers(len(KINDS))]
        main = colours[rng.integers(len(colours))]
        if accept is None or accept(kind_name, main):
            break
    else:
        raise ValueError("accept() refused 10,000 draws of kind and colour in a row: it accepts (almost) nothing")
    kind = KINDS[kind_name]
    size = ("small", "medium", "large")[rng.integers(3)]
    dims = kind.dims(rng)
    params = dims | kind.plain(main)
    pattern, second = None, None
    if kind.patterns and rng.random() < 0.6:
        pattern = kind.patterns[rng.integers(len(kind.patterns))]
        if pattern.colour:
            others = [c for c in colours if not families(c) & families(main)]
            second = others[rng.integers(len(others))]
        params |= pattern.params(second or main, rng)
    colour_word = main.replace("_", " ")
    descriptions = phrasings(size, colour_word, kind.nouns(dims), pattern, second.replace("_", " ") if second else None, dims)
    shape = build_shape(kind.builder, params, SIZES[size])
    volume = sum(g.volume for g in shape.geoms if g.collide)
    return ObjectSpec(
        id=f"gen{seed}_{index:05d}", name=descriptions[0], category=f"generated_{kind_name}", color=colour_word, size=size,
        shape_word=kind.shape, split="generated", eval_seen=False, descriptions=descriptions, builder=kind.builder, params=params,
        mass=round(float(np.clip(volume * DENSITY, 0.02, 0.3)), 4), friction=1.5, skills=dict(SKILLS), scale=SIZES[size],
        source=f"openmoo.catalog.procedural seed {seed}",
    )


def generate_objects(seed: int, n: int, exclude_words: Iterable[str] = (), accept: Callable[[str, str], bool] | None = None) -> list[ObjectSpec]:
    """``n`` generated objects with distinct names, deterministic from ``seed``; their colours use
    no word of ``exclude_words`` (e.g. a detector's held-out colour words) and each (kind, main
    colour) passes ``accept`` (e.g. a detector's held-out combinations, or all but those)."""
    colours = palette_names(exclude_words)
    out, names = [], set()
    for i in range(n):
        for attempt in range(100):
            o = generate_object(seed, i, attempt, colours, accept)
            if o.name not in names:
                break
        names.add(o.name)
        out.append(o)
    return out
