"""Teacher-forced error on the states a policy reaches itself, beside the error on the expert's.

    moo dagger --policy moo --out data/onpol-moo --episodes 300 --workers 2 --seed 7000000
    python recipes/on_policy_error.py --policy moo --policy runs/moo-20k-h2 --data data/val --data data/onpol-moo

``moo dagger`` (beta 0) rolls a policy out and labels every state it visited with the scripted
expert, so a dagger folder is a validation set of the policy's own states. Each policy is measured
on each dataset as ``moo train`` measures its held-out episodes (``openmoo.windows.ValidationSet``:
the step's translation error against the expert's label, gripper accuracy, terminate recall), over
all steps and per skill. The held-out demonstrations (``data/val``) show how well a policy imitates
the expert where the expert goes; a rollout folder shows it where the policy goes.

    python recipes/on_policy_error.py --policy moo --data data/onpol-moo --by-outcome

``--by-outcome`` adds, for a rollout folder, the same measures over every one of its steps (not a
sample), split by whether the rolled-out policy succeeded in the episode.

    python recipes/on_policy_error.py --data data/onpol-moo --first-close

``--first-close`` reads only the rollouts (no policy is run): per skill and outcome, whether the
policy's first close of the jaw came while the expert's label still said open, and whether the
policy ever opened the jaw again after it.
"""

from __future__ import annotations

import argparse
import collections
import sys

import torch

from openmoo.data import Dataset
from openmoo.data.format import DatasetError
from openmoo.policy import load_named
from openmoo.sim.skills import SKILLS
from openmoo.windows import ValidationSet


def row(label: str, name: str, vs: ValidationSet, policy) -> str:
    m = vs.measure(policy)
    per_skill = " | ".join(f"{m[s + '/trans_cm']:.2f}" if s + "/trans_cm" in m else "-" for s in SKILLS)
    return f"| {label} | {name} | {len(vs)} | {m['trans_cm']:.2f} | {per_skill} | {100 * m['grip_acc']:.1f} % | {100 * m['term_recall']:.0f} % |"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", action="append", help="a shipped name or a checkpoint folder (repeat)")
    p.add_argument("--data", action="append", required=True, help="a moo collect or moo dagger folder (repeat)")
    p.add_argument("--detector", default="miniowl", help="the mask source, as the policies were trained")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--by-outcome", action="store_true",
                   help="also every step of a rollout folder, split by whether its policy succeeded")
    p.add_argument("--first-close", action="store_true",
                   help="only: when each rollout's first close of the jaw came, and whether it reopened")
    args = p.parse_args()
    if args.first_close:
        if args.policy:
            p.error("--first-close reads the rollouts only; give no --policy")
        for root in args.data:
            first_close_table(root)
        return
    if not args.policy:
        p.error("--policy is required (unless --first-close)")
    torch.set_num_threads(args.threads)
    policies = {}
    for name in args.policy:
        try:
            policies[name] = load_named(name).eval()
        except (FileNotFoundError, ValueError) as e:
            sys.exit(f"--policy {name}: {e}")
    print("| dataset | policy | steps | translation error (cm, all) | " + " | ".join(SKILLS) + " | gripper | terminate recall |")
    print("|---|---|---|---|" + "---|" * len(SKILLS) + "---|---|")
    for root in args.data:
        for name, policy in policies.items():
            try:
                vs = ValidationSet(root, policy, args.detector)
            except (DatasetError, ValueError) as e:
                sys.exit(f"--data {root}: {e}")
            print(row(root, name, vs, policy))
            if not args.by_outcome:
                continue
            outcome = [m.get("policy_success") for m in vs.ds.metas]
            if None in outcome:
                sys.exit(f"--data {root}: not a moo dagger folder (its episodes record no policy_success); --by-outcome splits rollouts only")
            every = ValidationSet(root, policy, args.detector, max_windows=sys.maxsize)
            pairs = every.pairs
            for label, keep in ((f"{root}, succeeded", True), (f"{root}, failed", False)):
                every.pairs = [(i, t) for i, t in pairs if bool(outcome[i]) == keep]
                if every.pairs:
                    print(row(label, name, every, policy))


def first_close_table(root: str) -> None:
    """The rollouts of a moo dagger folder, by skill and outcome, by their first executed close of
    the jaw: before the expert's label closed (premature) or not, and whether the jaw was opened
    again afterwards."""
    try:
        ds = Dataset(root)
    except DatasetError as e:
        sys.exit(f"--data {root}: {e}")
    counts: dict = collections.defaultdict(collections.Counter)
    for i in range(len(ds)):
        ep = ds.episode(i)
        if "policy_success" not in ep.meta:
            sys.exit(f"--data {root}: not a moo dagger folder (its episodes record no policy_success)")
        if ep.meta.get("beta", 0.0):
            sys.exit(f"--data {root}: rolled out with beta {ep.meta['beta']}: the expert executed some steps, so the "
                     "executed jaw is not the policy's alone; --first-close reads beta-0 rounds")
        try:
            label, executed = ep.array("action")[:, 6] > 0.5, ep.array("executed")[:, 6] > 0.5
        except DatasetError as e:
            sys.exit(f"--data {root}: {e}")
        c = counts[(ep.meta["skill"], bool(ep.meta["policy_success"]))]
        c["rollouts"] += 1
        t0 = next((t for t in range(len(executed)) if executed[t]), None)
        if t0 is None:
            c["never closed"] += 1
            continue
        c["premature" if not label[t0] else "with the expert"] += 1
        c["reopened" if not executed[t0:].all() else "never reopened"] += 1
    print(f"{root}: rollouts by the policy's first close of the jaw")
    print("| skill | policy | rollouts | never closed | first close before the expert's label | with it | jaw never opened again |")
    print("|---|---|---|---|---|---|---|")
    for skill in SKILLS:
        for ok in (True, False):
            c = counts.get((skill, ok))
            if c:
                print(f"| {skill} | {'succeeded' if ok else 'failed'} | {c['rollouts']} | {c['never closed']} | {c['premature']} | "
                      f"{c['with the expert']} | {c['never reopened']} |")


if __name__ == "__main__":
    main()
