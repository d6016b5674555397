"""Where a policy's teacher-forced error is: per skill, on the steps whose label keeps the jaw open
(approaching), by how far the gripper is from the first object's dot in the image.

    python recipes/near_object_error.py --policy moo --val-data data/val
    python recipes/near_object_error.py --policy moo --val-data data/val --by-grasp-height   # within 6 px, by the jaw's closing height

The gripper's pixel is its TCP projected through the fixed camera (as the gripper token does), the
dot is the mask's 1.0 pixel (the detector's box centre on the first frame; the object has not moved
before it is grasped). Each row gives the step error and its horizontal (xy) and vertical (z) parts
in millimetres, beside the label's size.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from openmoo.camera import projection
from openmoo.policy import load_named
from openmoo.windows import ValidationSet

BANDS = ((0, 3), (3, 6), (6, 12), (12, None))  # pixels of a 128x128 frame (about 5 mm each on the table)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", default="moo", help="a shipped name or a checkpoint folder")
    p.add_argument("--val-data", default="data/val", help="held-out episodes (a moo collect folder)")
    p.add_argument("--detector", default="miniowl")
    p.add_argument("--skills", default="pick,move_near,place_upright,place_into")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--by-grasp-height", action="store_true",
                   help="instead: the steps within 6 px of the dot, by the TCP height where the expert's label first closes the jaw")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    policy = load_named(args.policy).eval()
    vs = ValidationSet(args.val_data, policy, args.detector)
    pred = []
    with torch.no_grad():
        for k in range(0, len(vs), 256):
            batch = vs._batch(vs.pairs[k : k + 256], "cpu")
            logits, _ = policy.window_logits(batch)
            pred.append(policy.tokenizer.decode(logits[:, -1, 0].argmax(-1).numpy()))
    pred = np.concatenate(pred)
    rows = np.array([vs.offsets[i] + t for i, t in vs.pairs])
    label, proprio = vs.labels["action"][rows], vs.labels["proprio"][rows]
    size = policy.config.image_size
    rot, pos, f = projection(size)
    c = (proprio[:, :3] - pos) @ rot.T
    u, v = size / 2 + f * c[:, 0] / c[:, 2], size / 2 - f * c[:, 1] / c[:, 2]
    dots = np.array([np.argwhere(vs.masks[i] == 1.0)[0][::-1] + 0.5 for i, _ in vs.pairs])
    dist = np.hypot(u - dots[:, 0], v - dots[:, 1]) * 128 / size
    skills = np.array([vs.skills[i] for i, _ in vs.pairs])
    approaching = label[:, 6] < 0.5
    if args.by_grasp_height:
        eps = np.array([i for i, _ in vs.pairs])
        closed = {}
        for j in np.argsort(rows):  # each episode's TCP height at its first closing label
            if eps[j] not in closed and label[j, 6] >= 0.5:
                closed[eps[j]] = proprio[j, 2]
        height = np.array([closed.get(e, np.nan) for e in eps])
        print(f"{args.policy} on {args.val_data}: jaw-open steps within 6 px of the dot, by the height the jaw closes at")
        print("| skill | closing height cm | steps | episodes | z error mm | z bias mm | xy error mm |")
        print("|---|---|---|---|---|---|---|")
        for skill in args.skills.split(","):
            for lo, hi in ((0, 0.03), (0.03, 0.045), (0.045, 0.08), (0.08, np.inf)):
                sel = (skills == skill) & approaching & (dist < 6) & (height >= lo) & (height < hi)
                if sel.sum() < 5:
                    continue
                dz = (pred[sel, 2] - label[sel, 2]) * 1000
                xy = np.linalg.norm(pred[sel, :2] - label[sel, :2], axis=1).mean() * 1000
                print(f"| {skill} | {lo * 100:.1f}-{'' if hi == np.inf else f'{hi * 100:.1f}'} | {sel.sum()} | {len(set(eps[sel]))} "
                      f"| {np.abs(dz).mean():.1f} | {dz.mean():+.1f} | {xy:.1f} |")
        return
    print(f"{args.policy} on {args.val_data}: jaw-open steps by the gripper's distance from the dot (pixels of 128)")
    print("| skill | pixels | steps | error cm | label cm | xy error mm | z error mm |")
    print("|---|---|---|---|---|---|---|")
    for skill in args.skills.split(","):
        for lo, hi in BANDS:
            sel = (skills == skill) & approaching & (dist >= lo) & (dist < (hi or np.inf))
            if not sel.any():
                continue
            err = np.linalg.norm(pred[sel, :3] - label[sel, :3], axis=1).mean() * 100
            xy = np.linalg.norm(pred[sel, :2] - label[sel, :2], axis=1).mean() * 1000
            z = np.abs(pred[sel, 2] - label[sel, 2]).mean() * 1000
            print(f"| {skill} | {lo}-{hi or ''} | {sel.sum()} | {err:.2f} | {np.linalg.norm(label[sel, :3], axis=1).mean() * 100:.2f} "
                  f"| {xy:.1f} | {z:.1f} |")


if __name__ == "__main__":
    main()
