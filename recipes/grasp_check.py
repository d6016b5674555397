"""Where does a policy close the jaw on a pick, and would the expert have closed it there? Closed loop.

    python recipes/grasp_check.py --policy moo --episodes 50
    python recipes/grasp_check.py --policy runs/moo-box --split unseen_category --episodes 50

Runs the policy on ``moo eval``'s pick seeds (2,000,000 + k, so episode k is the same scene as in
an evaluation) and, at the first step the policy commands the jaw closed, compares the TCP with
where the scripted expert would grasp the object from that state (``grasp_plan``: the grasp point,
raised so the palm clears the object's top) and asks the expert for its own label in that state.
Grouped by the object's height, it prints the success rate, the TCP's horizontal and vertical
offset from the grasp point at that step (vertical: TCP minus grasp height; negative is too low),
and the share of those closes the expert would also have made; also how far the mask's dot (the
detector's box centre) is from the centre of the object's bounding box projected into the first frame, to tell a
detector's miss from the policy's. With ``--per-episode`` it prints
one line per episode as well.

Reading it: a policy that localises the object well closes where the expert would; one that
regresses every object's grasp height to the mean closes too high over flat objects and too low
over tall ones, and one whose horizontal offset exceeds the jaw's clearance around the object
(jaw open 10 cm) knocks it over or squeezes it out.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from openmoo.camera import project
from openmoo.episode import make_agent, run_episode
from openmoo.mask import box_centre
from openmoo.sim.env import TabletopEnv
from openmoo.sim.expert import Expert, grasp_plan

EVAL_SEED = 2_000_000  # moo eval's first seed (openmoo.evaluate)
BANDS = ((0.0, 0.03, "flat (top < 3 cm)"), (0.03, 0.10, "medium (3-10 cm)"), (0.10, 1.0, "tall (top >= 10 cm)"))


def check(policy: str, split: str, episodes: int, detector: str | None, per_episode: bool) -> list[dict]:
    agent = make_agent(policy, detector)
    env = TabletopEnv(skill="pick", split=split, segmentation=False, image_size=agent.image_size)
    expert = Expert()
    rows = []
    for k in range(episodes):
        seen: dict = {"steps": 0}

        def on_step(env, obs, step, seen=seen):
            if step is None or "offset" in seen:
                return
            w = env.world
            if "top" not in seen:  # before the hand moved anything: the object's top and its centre's pixel
                c = w.obj(0).corners()
                seen["top"], seen["centre_px"] = w.obj(0).top_z, project(((c.min(0) + c.max(0)) / 2)[None], env.image_size)[0]
            if step.action[6] > 0.5:  # the policy's first close
                goal, _ = grasp_plan(w, 0)
                seen["offset"] = w.tcp_pos - goal
                seen["expert_closes"] = bool(expert.act(env).action[6] > 0.5)
                seen["step"] = seen["steps"]
            seen["steps"] += 1

        r = run_episode(env, agent, EVAL_SEED + k, on_step=on_step)
        row = {"k": k, "target": r.targets[0], "success": r.success, "not_found": r.not_found, "reason": r.reason, **seen}
        boxes = r.grounding.boxes
        if boxes and boxes[0] is not None and "centre_px" in seen:  # how far the mask's dot is from the object's centre, in pixels
            row["dot_px"] = float(np.hypot(*(np.array(box_centre(r.grounding.boxes[0])) - seen["centre_px"])))
        rows.append(row)
        if per_episode:
            off = row.get("offset")
            where = "never closed" if off is None else (f"closed at step {row['step']}: xy {100 * np.hypot(*off[:2]):.1f} cm, "
                                                        f"z {100 * off[2]:+.1f} cm, expert {'closes' if row['expert_closes'] else 'would not'}")
            print(f"{k:3d} {row['target']:24s} top {100 * row.get('top', float('nan')):5.1f} cm  dot {row.get('dot_px', float('nan')):4.1f} px off  "
                  f"{'success' if r.success else 'failure'}  {where}  ({r.reason})", flush=True)
    return rows


def report(rows: list[dict]) -> None:
    print("| object height | episodes | success | dot off the object's centre (px, median) | closed | xy offset at close (cm, median) | z offset (cm, median) | expert would close |")
    print("|---|---|---|---|---|---|---|---|")
    for lo, hi, name in BANDS:
        band = [r for r in rows if not r["not_found"] and lo <= r["top"] < hi]
        closed = [r for r in band if "offset" in r]
        if not band:
            continue
        xy = np.median([np.hypot(*r["offset"][:2]) for r in closed]) * 100 if closed else float("nan")
        z = np.median([r["offset"][2] for r in closed]) * 100 if closed else float("nan")
        agree = sum(r["expert_closes"] for r in closed)
        dots = [r["dot_px"] for r in band if "dot_px" in r]  # none for policies without a mask (rt1, expert)
        dot = f"{np.median(dots):.1f}" if dots else "-"
        print(f"| {name} | {len(band)} | {sum(r['success'] for r in band)} ({100 * np.mean([r['success'] for r in band]):.0f} %) | {dot} | "
              f"{len(closed)} | {xy:.1f} | {z:+.1f} | {agree} of {len(closed)} |")
    missing = sum(r["not_found"] for r in rows)
    if missing:
        print(f"\n{missing} of {len(rows)} episodes: the detector did not find the object (no step taken)")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", default="moo", help="a shipped policy name or a checkpoint folder")
    p.add_argument("--split", default="seen", choices=("seen", "unseen_object", "unseen_category"))
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--detector", help="the mask source (default: the one the policy trained with, as moo eval chooses)")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--per-episode", action="store_true")
    args = p.parse_args()
    if args.episodes < 1:
        p.error(f"--episodes must be at least 1, got {args.episodes}")
    torch.set_num_threads(args.threads)
    report(check(args.policy, args.split, args.episodes, args.detector, args.per_episode))


if __name__ == "__main__":
    main()
