"""How tall are the objects a policy must grasp, in the training data and in the evaluation? No policy runs.

    python recipes/object_heights.py --slots 2000            # the paper mix's first 2,000 slots, and moo eval's scenes
    python recipes/object_heights.py --slots 2000 --episodes 50

``recipes/grasp_check.py`` finds that picks of tall objects (top >= 10 cm: soda cans, bottles,
cereal boxes) fail far more often than picks of medium ones. This prints, for the skills whose
first object is grasped, the share of flat, medium and tall first objects (their top above the
table in the starting pose, the bands of grasp_check) over the scenes of ``moo collect --mix paper
--seed S`` (slot k's skill and split from the plan, its first attempt's seed: the scene the expert
was given first) and over ``moo eval``'s scenes (seeds 2,000,000 + k per skill and split), so
the two distributions can be compared. Scenes are only reset, never stepped.
"""

from __future__ import annotations

import argparse
from collections import defaultdict

from openmoo.data.collect import make_plan
from openmoo.sim.env import TabletopEnv

EVAL_SEED = 2_000_000  # moo eval's first seed (openmoo.evaluate)
BANDS = ((0.0, 0.03, "flat"), (0.03, 0.10, "medium"), (0.10, 1.0, "tall"))
GRASPED = ("pick", "move_near", "place_into", "place_upright")  # skills whose first object the hand grasps


def band(top: float) -> str:
    return next(name for lo, hi, name in BANDS if lo <= top < hi)


def first_object_top(envs: dict, skill: str, split: str, seed: int) -> float:
    if (skill, split) not in envs:
        envs[skill, split] = TabletopEnv(skill=skill, split=split, segmentation=False, image_size=32)
    env = envs[skill, split]
    env.reset(seed=seed)
    return float(env.world.obj(0).top_z)


def table(title: str, counts: dict) -> None:
    print(f"\n{title}\n| skill / split | scenes | flat | medium | tall |\n|---|---|---|---|---|")
    for key in sorted(counts):
        c = counts[key]
        n = sum(c.values())
        print(f"| {key} | {n} | " + " | ".join(f"{100 * c[b] / n:.0f} %" for _, _, b in BANDS) + " |")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--slots", type=int, default=2000, help="slots of the paper mix to read (of the 10,000 the shipped data has)")
    p.add_argument("--seed", type=int, default=0, help="the collection seed (the shipped data: 0)")
    p.add_argument("--episodes", type=int, default=50, help="evaluation scenes per skill and split")
    args = p.parse_args()
    if args.slots < 1 or args.episodes < 0:
        p.error("--slots must be at least 1 and --episodes at least 0")
    plan = make_plan(None, "train", "paper", seed=args.seed)
    envs: dict = {}
    train: dict = defaultdict(lambda: defaultdict(int))
    for k in range(args.slots):
        skill, split = plan.slot(k)
        if skill in GRASPED:
            b = band(first_object_top(envs, skill, split, plan.episode_seed(k, 0)))
            train[f"{skill} / {split}"][b] += 1
            train["all grasped / training"][b] += 1
            if skill == "pick":
                train["pick / all training"][b] += 1
    table(f"training scenes (the paper mix, seed {args.seed}, slots 0-{args.slots - 1})", train)
    if args.episodes:
        ev: dict = defaultdict(lambda: defaultdict(int))
        for skill in GRASPED:
            for split in ("seen", "unseen_object", "unseen_category"):
                for k in range(args.episodes):
                    ev[f"{skill} / {split}"][band(first_object_top(envs, skill, split, EVAL_SEED + k))] += 1
        table(f"evaluation scenes (moo eval's seeds, {args.episodes} per cell)", ev)


if __name__ == "__main__":
    main()
