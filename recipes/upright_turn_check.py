"""Does a policy turn a lying object the right way? Teacher-forced on held-out place-upright episodes.

    python recipes/upright_turn_check.py --policy moo --val-data data/val
    python recipes/upright_turn_check.py --policy runs/moo-top --val-data data/val-top   # demonstrations of --upright-yaw top

Standing a lying object up means turning it one way or the other, and only which end is its top
says which. Once the turn has begun the hand's tilt (proprioception) says which way it goes, so the
one step where the picture alone must decide is the first step of the turn. For each episode this
prints whether the policy's turn there (its roll and pitch) points the label's way (cosine > 0.5),
the other way (< -0.5) or neither, per object; a policy that cannot tell the ends apart scores
about half each way. It also scores the wrist-yaw steps before the grasp (where an expert collected
with ``--upright-yaw top`` turns the wrist to the one yaw that puts the top on a fixed side of the
hand): the share whose yaw has the label's sign.

    python recipes/upright_turn_check.py --episodes results/moo-shipped/moo/episodes.jsonl

instead sorts a closed-loop evaluation's failed place-upright episodes (``moo eval`` writes
episodes.jsonl) by how they ended, per split, from each episode's reason; then, over all the files
given, the share of each object category's episodes that ended stood on its head.
"""

from __future__ import annotations

import argparse
import collections
import json
import re

import numpy as np
import torch

from openmoo.policy import load_named, trained_detector
from openmoo.windows import ValidationSet

TURN_DEG = 2.0  # a label turning the object (roll / pitch) or the wrist (yaw) by more than this
ENDINGS = ("succeeded", "stood on its head (> 120 deg)", "still lying, in the hand", "still lying, released",
           "part turned (20-60 deg)", "upright, not released or not down", "object not found", "other")


def ending(e: dict) -> str:
    """How a place-upright episode of episodes.jsonl ended, from its reason (openmoo.sim.skills)."""
    if e["success"]:
        return ENDINGS[0]
    if e.get("not_found"):
        return ENDINGS[6]
    m = re.match(r"tilt \d+ -> (\d+) deg", e["reason"])
    if not m:
        return ENDINGS[7]
    tilt, held = int(m.group(1)), "still in hand" in e["reason"]
    if tilt > 120:
        return ENDINGS[1]
    if tilt >= 60:
        return ENDINGS[2] if held else ENDINGS[3]
    return ENDINGS[4] if tilt > 20 else ENDINGS[5]


def closed_loop(path: str) -> None:
    try:
        with open(path) as f:
            rows = [json.loads(line) for line in f if line.strip()]
    except OSError as e:
        raise SystemExit(f"cannot read {path}: {e.strerror} (moo eval --out DIR writes DIR/<policy>/episodes.jsonl)") from None
    rows = [e for e in rows if e["skill"] == "place_upright"]
    if not rows:
        raise SystemExit(f"{path} has no place_upright episodes")
    splits = sorted({e["split"] for e in rows}, key=["seen", "unseen_object", "unseen_category"].index)
    count = collections.Counter((e["split"], ending(e)) for e in rows)
    print(f"{path}: place-upright episodes by how they ended")
    print("| ending | " + " | ".join(splits) + " | all |")
    print("|---|" + "---|" * (len(splits) + 1))
    for name in ENDINGS:
        cells = [count[(sp, name)] for sp in splits]
        if any(cells):
            print(f"| {name} | " + " | ".join(map(str, cells)) + f" | {sum(cells)} |")
    return rows


def heads_by_category(rows: list[dict]) -> None:
    """Of the episodes whose object was found, the share that ended stood on its head, per catalog category."""
    from openmoo.catalog import load_catalog

    noun = {o.id: o.category.replace("_", " ") for o in load_catalog()}
    total, heads = collections.Counter(), collections.Counter()
    for e in rows:
        if not e.get("not_found"):
            cat = noun.get(e["target"], e["target"])
            total[cat] += 1
            heads[cat] += ending(e) == ENDINGS[1]
    print("\nstood on its head, by category (episodes whose object was found)")
    print("| category | episodes | stood on its head |")
    print("|---|---|---|")
    for cat in sorted(total, key=lambda c: -heads[c] / total[c]):
        print(f"| {cat} | {total[cat]} | {heads[cat]} ({heads[cat] / total[cat]:.0%}) |")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", default="moo", help="a shipped name or a checkpoint folder")
    p.add_argument("--val-data", default="data/val", help="held-out episodes (a moo collect folder)")
    p.add_argument("--detector", help="the mask source (default: the one the policy trained with, as moo eval chooses)")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--episodes", metavar="JSONL", nargs="+",
                   help="instead: sort the failures of moo eval episodes.jsonl files (each, then by category over all)")
    args = p.parse_args()
    if args.episodes:
        rows = [e for path in args.episodes for e in closed_loop(path)]
        return heads_by_category(rows)
    torch.set_num_threads(args.threads)
    policy = load_named(args.policy).eval()
    detector = args.detector or trained_detector(getattr(policy, "meta", {}))
    vs = ValidationSet(args.val_data, policy, detector, max_windows=10**9)
    pairs = [(i, t) for i, t in vs.pairs if vs.skills[i] == "place_upright"]
    if not pairs:
        raise SystemExit(f"{args.val_data} has no place_upright episodes")
    pred = []
    with torch.no_grad():
        for k in range(0, len(pairs), 256):
            batch = vs._batch(pairs[k : k + 256], "cpu")
            if not policy.uses_mask:
                batch.pop("mask")
            logits, _ = policy.window_logits(batch)
            pred.append(policy.tokenizer.decode(logits[:, -1, 0].argmax(-1).numpy()))
    pred = np.concatenate(pred)
    rows = np.array([vs.offsets[i] + t for i, t in pairs])
    label = vs.labels["action"][rows]
    eps = np.array([i for i, _ in pairs])
    closed = label[:, 6] >= 0.5
    turn = np.degrees(np.linalg.norm(label[:, 3:5], axis=1)) > TURN_DEG
    cos = (label[:, 3:5] * pred[:, 3:5]).sum(1) / (np.linalg.norm(label[:, 3:5], axis=1) * np.linalg.norm(pred[:, 3:5], axis=1) + 1e-9)
    first = {}
    for j in np.argsort(rows, kind="stable"):
        if closed[j] and turn[j] and eps[j] not in first:
            first[eps[j]] = j
    by = collections.defaultdict(list)
    for e, j in first.items():
        by[vs.ds.metas[e]["target_names"][0]].append(cos[j])
    by["all"] = [cos[j] for j in first.values()]
    print(f"{args.policy} on {args.val_data}: the first step of each place-upright turn, teacher-forced")
    print("| object | episodes | the label's way | the other way | neither |")
    print("|---|---|---|---|---|")
    for name in sorted(by, key=lambda n: (n == "all", n)):
        c = np.array(by[name])
        print(f"| {name} | {len(c)} | {(c > 0.5).mean():.0%} | {(c < -0.5).mean():.0%} | {((c >= -0.5) & (c <= 0.5)).mean():.0%} |")
    # the wrist's yaw before the grasp: does it turn the label's way?
    grasped, closed_in = np.zeros(len(rows), bool), set()
    for j in np.argsort(rows, kind="stable"):
        if closed[j]:
            closed_in.add(eps[j])
        grasped[j] = eps[j] in closed_in
    yaw = ~grasped & (np.degrees(np.abs(label[:, 5])) > TURN_DEG)
    if yaw.any():
        agree = np.sign(pred[yaw, 5]) == np.sign(label[yaw, 5])
        print(f"\nwrist-yaw steps before the grasp (|label yaw| > {TURN_DEG:g} deg): {yaw.sum()} in {len(set(eps[yaw]))} episodes, "
              f"{agree.mean():.0%} with the label's sign")


if __name__ == "__main__":
    main()
