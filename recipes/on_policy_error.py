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
"""

from __future__ import annotations

import argparse
import sys

import torch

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
    p.add_argument("--policy", action="append", required=True, help="a shipped name or a checkpoint folder (repeat)")
    p.add_argument("--data", action="append", required=True, help="a moo collect or moo dagger folder (repeat)")
    p.add_argument("--detector", default="miniowl", help="the mask source, as the policies were trained")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--by-outcome", action="store_true",
                   help="also every step of a rollout folder, split by whether its policy succeeded")
    args = p.parse_args()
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

if __name__ == "__main__":
    main()
