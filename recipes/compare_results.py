"""Two or more closed-loop evaluations of the same episodes, compared episode by episode.

    python recipes/compare_results.py results/moo-shipped/moo results/moo-seed1/moo-seed1

Each argument is a `moo eval` output folder holding `episodes.jsonl` (the per-policy folder). The
episodes are matched by (skill, split, variant, seed), so the comparison is paired: both policies
met the same scenes. Prints, per skill and for the mean over skills and splits, each evaluation's
success rate, and for each against the first the difference with a 95 % interval from a paired
bootstrap over episodes (2,000 resamples), and the episodes only one of the two succeeded in.

    python recipes/compare_results.py results/moo-shipped/moo results/moo-tall3/moo-tall3 --by-height

An evaluation may pool several folders, joined with ``+``: each episode of the pool counts the mean
success over the folders that hold it. Joining a policy's default-seed and fresh-seed evaluations
gives one evaluation of both episode sets; joining two training seeds' evaluations of the same
episodes averages the seeds, so that two recipes are compared on two seeds each:

    python recipes/compare_results.py results/a/moo+results/a-s1/moo-s1 results/b/moo-b+results/b-s1/moo-b-s1

Each pool's line says how many of its episodes were averaged over how many folders.

``--by-height`` adds the grasps of an object as it stands (pick, move-near, place-into) split by
whether that object is tall (its catalog shape >= 10 cm high, as ``moo train --tall-weight`` counts
it): episodes, and successes of each evaluation, per split.
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
from pathlib import Path

import numpy as np


def load(folder: Path) -> dict[tuple, tuple[bool, str | None]]:
    path = folder / "episodes.jsonl"
    if not path.exists():
        sys.exit(f"{path}: not found; give the per-policy folder of a `moo eval --out` (the one holding episodes.jsonl)")
    out = {}
    for n, line in enumerate(path.read_text().splitlines(), 1):
        try:
            e = json.loads(line)
            out[(e["skill"], e["split"], e.get("variant", "default"), int(e["seed"]))] = (bool(e["success"]), e.get("target"))
        except (ValueError, KeyError) as err:
            sys.exit(f"{path}:{n}: not an episode record ({err})")
    return out


def load_pool(spec: str) -> tuple[dict[tuple, tuple[float, str | None]], str]:
    """One evaluation from ``A`` or ``A+B+...``: the mean success per episode over the folders holding it."""
    folders = [Path(p) for p in spec.split("+")]
    if len(set(folders)) < len(folders):
        sys.exit(f"{spec}: a folder appears twice in one pool; give each evaluation once")
    total, target, count = collections.Counter(), {}, collections.Counter()
    for f in folders:
        for k, (ok, t) in load(f).items():
            total[k] += ok
            target.setdefault(k, t)
            count[k] += 1
    out = {k: (total[k] / n, target[k]) for k, n in count.items()}
    by_n = collections.Counter(count.values())
    summary = ", ".join(f"{by_n[n]} averaged over {n} folder{'s' if n > 1 else ''}" for n in sorted(by_n, reverse=True))
    return out, f"{spec}: {len(out)} episodes ({summary})"


def cell_mean(x: np.ndarray, groups: np.ndarray) -> float:
    """The mean over groups (skill x split cells) of each group's mean of ``x``."""
    return float(np.mean([x[groups == g].mean() for g in np.unique(groups)]))


def bootstrap(diff: np.ndarray, groups: np.ndarray, rng: np.random.Generator, n: int = 2000) -> tuple[float, float]:
    """95 % interval of the mean over groups of the per-group mean difference, resampling within groups."""
    stats = []
    idx = [np.flatnonzero(groups == g) for g in np.unique(groups)]
    for _ in range(n):
        stats.append(np.mean([diff[rng.choice(i, len(i))].mean() for i in idx]))
    lo, hi = np.percentile(stats, [2.5, 97.5])
    return float(lo), float(hi)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="+", help="`moo eval` per-policy folders, each one or several joined with + "
                    "(pooled: the mean success per episode); the first is the baseline")
    ap.add_argument("--by-height", action="store_true", help="also split the grasp skills' episodes by tall / other first object")
    args = ap.parse_args()
    if len(args.folders) < 2:
        ap.error("give two or more evaluation folders")
    pools = [load_pool(f) for f in args.folders]
    runs = [r for r, _ in pools]
    pooled = any("+" in f for f in args.folders)
    if pooled:  # say what each pool averaged
        print("\n".join(line for _, line in pools) + "\n")
    keys = sorted(set.intersection(*(set(r) for r in runs)))
    if not keys:
        sys.exit("the evaluations share no episodes (skill, split, variant, seed); evaluate with the same --episodes and --seed")
    skills = list(dict.fromkeys(k[0] for k in keys))
    succ = np.array([[r[k][0] for k in keys] for r in runs], float)
    rng = np.random.default_rng(0)
    names = [str(f) for f in args.folders]
    tally = ("+/-: episodes where this one's / the baseline's mean success is higher" if pooled
             else "+/-: episodes only this one / only the baseline succeeded in")
    print(f"{len(keys)} episodes in common; difference against {names[0]} (paired bootstrap 95 % interval); {tally}\n")
    print("| skill | " + " | ".join(names) + " |")
    print("|---|" + "---|" * len(names))
    for skill in [*skills, None]:
        sel = np.array([skill is None or k[0] == skill for k in keys])
        groups = np.array([f"{k[0]}/{k[1]}" for k in keys])[sel]  # the mean is over skill x split cells
        base = cell_mean(succ[0][sel], groups)
        cells = [f"{100 * base:.0f} %"]
        for s in succ[1:]:
            rate, d = cell_mean(s[sel], groups), s[sel] - succ[0][sel]
            lo, hi = bootstrap(d, groups, rng)
            cells.append(f"{100 * rate:.0f} % ({100 * (rate - base):+.0f}, {100 * lo:+.0f} to {100 * hi:+.0f}; "
                         f"+{int((d > 0).sum())}/-{int((d < 0).sum())})")
        print(f"| {skill or '**mean**'} | " + " | ".join(cells) + " |")
    if args.by_height:
        by_height(keys, runs, succ, names)
    return 0


def by_height(keys: list[tuple], runs: list[dict], succ: np.ndarray, names: list[str]) -> None:
    from openmoo.data.dataset import TALL_GRASPS, tall_objects

    tall = tall_objects()
    target = [runs[0][k][1] for k in keys]
    if any(t is None for t, k in zip(target, keys) if k[0] in TALL_GRASPS):
        sys.exit(f"{names[0]}: the episode records carry no target object; evaluate again with this openmoo")
    splits = list(dict.fromkeys(k[1] for k in keys))
    print("\ngrasps of an object as it stands (" + ", ".join(TALL_GRASPS) + "), by the first object's height; "
          "successes / episodes\n")
    print("| first object | split | " + " | ".join(names) + " |")
    print("|---|---|" + "---|" * len(names))
    for band, want in (("tall (>= 10 cm)", True), ("other", False)):
        for split in [*splits, None]:
            sel = np.array([k[0] in TALL_GRASPS and (split is None or k[1] == split) and tall(t) == want
                            for k, t in zip(keys, target)])
            n = int(sel.sum())
            cells = [f"{s[sel].sum():g} / {n} ({100 * s[sel].mean():.0f} %)" if n else "-" for s in succ]
            print(f"| {band} | {split or 'all'} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    sys.exit(main())
