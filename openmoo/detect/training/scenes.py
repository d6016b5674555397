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
