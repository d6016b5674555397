"""The README's main job over many seeds: how often one instruction succeeds, with its Wilson interval.

    python recipes/main_job_seeds.py                                   # "pick purple eggplant", seeds 0-19, shipped moo
    python recipes/main_job_seeds.py --policy runs/moo --seeds 20      # another policy, same seeds
    python recipes/main_job_seeds.py --instruction "knock sprite can over" --seeds 50

Each seed builds its own scene (the instruction's object and 2-4 distractors) and runs
``openmoo.run.run_instruction`` exactly as ``moo run`` does, without writing a video. Prints one line
per seed (success and the predicate's reason), then the rate, the failed seeds and the interval.
"""

from __future__ import annotations

import argparse
import sys

from tqdm import tqdm

from openmoo.reports import wilson
from openmoo.run import run_instruction


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--instruction", default="pick purple eggplant", help="what `moo run` is given (default: the README's main job)")
    p.add_argument("--policy", default="moo", help="shipped name or run folder (default: moo)")
    p.add_argument("--detector", help="detector name or weights folder (default: the one the policy trained with)")
    p.add_argument("--seeds", type=int, default=20, help="run seeds 0..N-1 (default 20)")
    args = p.parse_args(argv)
    if args.seeds < 1:
        p.error(f"--seeds must be at least 1, got {args.seeds}")
    results = []
    for seed in tqdm(range(args.seeds), desc="seeds", unit="episode"):
        r = run_instruction(args.instruction, policy=args.policy, detector=args.detector, seed=seed)
        results.append((seed, bool(r["success"]), r["reason"]))
    for seed, ok, reason in results:
        print(f"seed {seed:3d}  {'SUCCESS' if ok else 'failure'}  {reason}")
    k, n = sum(ok for _, ok, _ in results), len(results)
    lo, hi = wilson(k, n)
    failed = [s for s, ok, _ in results if not ok]
    print(f"\n{args.instruction!r} with {args.policy}: {k} of {n} seeds succeed ({100 * k / n:.0f} %, "
          f"95 % Wilson interval {100 * lo:.0f}-{100 * hi:.0f} %)")
    print(f"failed seeds: {', '.join(map(str, failed)) or 'none'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
