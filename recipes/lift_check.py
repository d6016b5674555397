"""How well does a detector's box say where the hand must grasp? No policy runs.

    python recipes/lift_check.py --val-data data/val --detector oracle
    python recipes/lift_check.py --val-data data/val --detector miniowl-v2

For the skills whose first object the hand grasps (pick, move-near, place-into), each held-out
demonstration's grasp point is the TCP where the expert's label first closes the jaw. Against it,
from the first frame's cached detection (the boxes the masks of ``moo train --detector D`` come
from, computed once if missing):

- ``lift``: the object's centre lifted from its box through the fixed camera onto the table
  (``openmoo.policy.base.lift_objects``, what ``--lift-tokens`` gives the policy);
- ``dot ray at Z cm``: the box centre's ray (the mask's dot) where it is Z cm above the table, the
  place a policy that reads only the dot's pixel must assume for every object.

Each row gives the median horizontal distance to the grasp point (cm), and for ``lift`` the median
of its top height and of that height minus the grasp TCP's, split by whether the first object is
tall (catalog shape >= 10 cm, ``openmoo.data.dataset.tall_objects``).
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from openmoo.camera import projection
from openmoo.data.dataset import Dataset, tall_objects
from openmoo.policy.base import dot_pixels, dot_positions, lift_objects, pixel_rays
from openmoo.windows import episode_groundings

GRASPED = ("pick", "move_near", "place_into")
RAY_HEIGHTS = (0.03, 0.05)


def dot_ray_at(dots: torch.Tensor, z: float, image_size: int) -> np.ndarray:
    """(N, 3) dot positions (:func:`dot_positions`) -> (N, 2): where each dot's pixel ray is ``z``
    metres above the table."""
    cam = torch.as_tensor(projection(image_size)[1], dtype=torch.float32)
    d = pixel_rays(*dot_pixels(dots, image_size), image_size)
    t = (z - cam[2]) / d[:, 2]
    return (cam + t[:, None] * d)[:, :2].numpy()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--val-data", default="data/val", help="held-out demonstrations (a moo collect folder)")
    p.add_argument("--detector", default="oracle", help="whose boxes: oracle, miniowl, miniowl-v2, ...")
    args = p.parse_args()
    ds = Dataset(args.val_data)
    size = 128
    masks, sizes = episode_groundings(ds, args.detector, size)
    tall = tall_objects()
    rows = []  # (tall, grasp point, dot (3,), box size (2, 2))
    for i in range(len(ds)):
        meta = ds.metas[i]
        if meta["skill"] not in GRASPED or masks[i] is None:
            continue
        ep = ds.episode(i)
        closes = np.flatnonzero(ep.array("action")[:, 6] > 0.5)
        if not len(closes):
            continue
        dots = dot_positions(torch.from_numpy(masks[i])[None])
        rows.append((tall(meta["targets"][0]), ep.array("proprio")[closes[0], :3], dots, torch.from_numpy(sizes[i])[None]))
    if not rows:
        raise SystemExit(f"{args.val_data}: no grasp-skill episode with a found first object and a closing label")
    is_tall = np.array([r[0] for r in rows])
    grasp = np.stack([r[1] for r in rows])
    dots = torch.cat([r[2] for r in rows])
    lift = lift_objects(dots, torch.cat([r[3] for r in rows]), size)[:, 0].numpy()
    print(f"{args.val_data}, {args.detector} boxes: {len(rows)} grasps ({int(is_tall.sum())} of tall first objects)\n")
    print("| estimate | tall: distance to the grasp point | other | tall: top height | other | tall: top - grasp TCP | other |")
    print("|---|---|---|---|---|---|---|")
    err = np.linalg.norm(lift[:, :2] - grasp[:, :2], axis=1) * 100
    top, dz = lift[:, 3] * 100, (lift[:, 3] - grasp[:, 2]) * 100
    cells = [f"{np.median(v[sel]):.1f} cm" for v in (err, top, dz) for sel in (is_tall, ~is_tall)]
    print("| lift (`--lift-tokens`) | " + " | ".join(cells) + " |")
    for z in RAY_HEIGHTS:
        e = np.linalg.norm(dot_ray_at(dots[:, 0], z, size) - grasp[:, :2], axis=1) * 100
        print(f"| dot ray at {z * 100:.0f} cm | {np.median(e[is_tall]):.1f} cm | {np.median(e[~is_tall]):.1f} cm | - | - | - | - |")


if __name__ == "__main__":
    main()
