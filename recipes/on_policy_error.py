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

    python recipes/on_policy_error.py --data data/onpol-moo --replay pick --episodes 8

``--replay SKILL`` runs the first failed rollouts of a skill (``--succeeded``: the successful ones) again in the simulator from their seeds
and executed actions (checking that every state comes back as recorded), and prints each step where
the policy's jaw or the expert's label is shut: the hand's horizontal distance and height from the
expert's grasp point (cm), the jaw gap (cm), the wrist's yaw from the one the expert would close
with (degrees; the expert closes within 9), the policy's jaw and the expert's (P / p: the policy
shut / open; E / e: the label), and G where the object is grasped. A summary follows: how often the
wrist was off by more than 9 degrees at the first close, and, for objects with a jaw axis (the
others accept any yaw), the median yaw error at the start and at the first close.
"""

from __future__ import annotations

import argparse
import collections
import sys

import torch

from openmoo.data import Dataset
from openmoo.data.format import DatasetError
from openmoo.policy import load_named, trained_detector
from openmoo.sim.skills import SKILLS
from openmoo.windows import ValidationSet


def row(label: str, name: str, vs: ValidationSet, policy) -> str:
    m = vs.measure(policy)
    per_skill = " | ".join(f"{m[s + '/trans_cm']:.2f}" if s + "/trans_cm" in m else "-" for s in SKILLS)
    turn = m.get("pick/yaw_turn_acc", float("nan"))
    turn = "-" if turn != turn else f"{100 * turn:.0f} %"  # nan: no pick step turns the wrist
    return (f"| {label} | {name} | {len(vs)} | {m['trans_cm']:.2f} | {per_skill} | {100 * m['grip_acc']:.1f} % | "
            f"{100 * m['term_recall']:.0f} % | {turn} |")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", action="append", help="a shipped name or a checkpoint folder (repeat)")
    p.add_argument("--data", action="append", required=True, help="a moo collect or moo dagger folder (repeat)")
    p.add_argument("--detector", help="the mask source (default: each policy's own, the one it trained with)")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--by-outcome", action="store_true",
                   help="also every step of a rollout folder, split by whether its policy succeeded")
    p.add_argument("--replay", metavar="SKILL", help="only: replay failed rollouts of SKILL step by step (see above)")
    p.add_argument("--episodes", type=int, default=8, help="--replay: how many rollouts")
    p.add_argument("--succeeded", action="store_true", help="--replay: the successful rollouts instead of the failed")
    p.add_argument("--first-close", action="store_true",
                   help="only: when each rollout's first close of the jaw came, and whether it reopened")
    args = p.parse_args()
    if args.replay:
        if args.policy or args.first_close:
            p.error("--replay reads the rollouts only; give no --policy or --first-close")
        if args.replay not in SKILLS:
            p.error(f"--replay: unknown skill {args.replay!r}; valid: {', '.join(SKILLS)}")
        for root in args.data:
            replay_rollouts(root, args.replay, args.episodes, failed=not args.succeeded)
        return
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
    print("| dataset | policy | steps | translation error (cm, all) | " + " | ".join(SKILLS)
          + " | gripper | terminate recall | pick: wrist turned the label's way |")
    print("|---|---|---|---|" + "---|" * len(SKILLS) + "---|---|---|")
    for root in args.data:
        for name, policy in policies.items():
            detector = args.detector or trained_detector(getattr(policy, "meta", {}))
            try:
                vs = ValidationSet(root, policy, detector)
            except (DatasetError, ValueError) as e:
                sys.exit(f"--data {root}: {e}")
            print(row(root, name, vs, policy))
            if not args.by_outcome:
                continue
            outcome = [m.get("policy_success") for m in vs.ds.metas]
            if None in outcome:
                sys.exit(f"--data {root}: not a moo dagger folder (its episodes record no policy_success); --by-outcome splits rollouts only")
            every = ValidationSet(root, policy, detector, max_windows=sys.maxsize)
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


def replay_rollouts(root: str, skill: str, episodes: int, failed: bool = True) -> None:
    """The first ``episodes`` failed (or successful) rollouts of ``skill`` in a beta-0 moo dagger
    folder, run again from their seeds and executed actions, with the steps where a jaw is shut."""
    import numpy as np

    from openmoo.sim.env import TabletopEnv
    from openmoo.sim.expert import grasp_plan, hand_yaw, jaw_yaw
    from openmoo.sim.geometry import wrap_angle

    def yaw_off(w, jaw) -> float:  # degrees between the wrist and the yaw the expert closes with
        return float(np.degrees(abs(wrap_angle(jaw_yaw(w, jaw) - hand_yaw(w), np.pi))))

    try:
        ds = Dataset(root)
    except DatasetError as e:
        sys.exit(f"--data {root}: {e}")
    envs: dict = {}
    shown, first_yaws, axis_turns = 0, [], []  # axis_turns: (yaw at the start, at the first close), objects with a jaw axis
    for i in range(len(ds)):
        ep = ds.episode(i)
        m = ep.meta
        if "policy_success" not in m or m.get("beta", 0.0):
            sys.exit(f"--data {root}: --replay reads beta-0 moo dagger folders (its episodes record policy_success)")
        if m["skill"] != skill or bool(m["policy_success"]) == failed:
            continue
        key = (m["skill"], m["split"], m.get("variant", "default"))
        if key not in envs:
            envs[key] = TabletopEnv(skill=m["skill"], split=m["split"], variant=key[2], segmentation=False)
        env = envs[key]
        env.reset(seed=m["seed"])
        label, executed, proprio = ep.array("action"), ep.array("executed"), ep.array("proprio")
        cells, first_yaw = [], None
        _, jaw0 = grasp_plan(env.world, 0)
        start_yaw = None if jaw0 is None else yaw_off(env.world, jaw0)
        for t in range(len(executed)):
            w = env.world
            if not np.allclose(env.proprio(), proprio[t], atol=1e-4):
                sys.exit(f"--data {root}: episode {i} does not replay (step {t}); the simulator differs from the recording's")
            if executed[t, 6] > 0.5 or label[t, 6] > 0.5:
                goal, jaw = grasp_plan(w, 0)
                tcp = w.tcp_pos
                yaw = yaw_off(w, jaw)
                if first_yaw is None and executed[t, 6] > 0.5:
                    first_yaw = yaw
                    if start_yaw is not None and jaw is not None:
                        axis_turns.append((start_yaw, yaw))
                cells.append(f"t{t}: {100 * np.linalg.norm(goal[:2] - tcp[:2]):.1f} / {100 * (tcp[2] - goal[2]):+.1f} / "
                             f"{100 * w.gripper_gap:.1f} / {yaw:.0f} {'P' if executed[t, 6] > 0.5 else 'p'}"
                             f"{'E' if label[t, 6] > 0.5 else 'e'}{' G' if w.is_grasped(0) else ''}")
            env.step({"action": executed[t], "terminate": 0})
        print(f"episode {i} ({m['split']}, {m['instruction']!r}): {m['reason']}")
        print("  " + "; ".join(cells[:16]) + (" ..." if len(cells) > 16 else ""))
        shown += 1
        if first_yaw is not None:
            first_yaws.append(first_yaw)
        if shown >= episodes:
            break
    outcome = "failed" if failed else "successful"
    if not shown:
        print(f"{root}: no {outcome} {skill} rollouts")
        return
    off = sum(y > 9 for y in first_yaws)
    print(f"{root}: {shown} {outcome} {skill} rollouts replayed; at the policy's first close the wrist was more than "
          f"9 deg from the expert's closing yaw in {off} of the {len(first_yaws)} that closed")
    if axis_turns:
        start, close = np.array(axis_turns).T
        print(f"  objects with a jaw axis ({len(axis_turns)}): wrist from the expert's closing yaw, median {np.median(start):.0f} deg "
              f"at the start, {np.median(close):.0f} at the first close; turned towards it in {int((close < start).sum())}")


if __name__ == "__main__":
    main()
