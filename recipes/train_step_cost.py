"""Seconds per training step of moo-cpu MOO variants, measured in one process, interleaved, so the
ratios hold on a busy machine: the shipped architecture in fp32 and in bf16 autocast, with two
frames of history (``--history 2``) and with the gripper crop.

    python recipes/train_step_cost.py                 # batch 32, 2 threads, 6 rounds of 5 steps each
"""

from __future__ import annotations

import argparse
import time

import torch

from openmoo.policy import make_policy, preset


def batch(cfg, b: int, g: torch.Generator) -> dict:
    t, s = cfg.history, cfg.image_size
    mask = torch.zeros(b, s, s)
    mask[:, s // 3, s // 2] = 1.0
    return {"rgb": torch.randint(0, 256, (b, t, s, s, 3), generator=g, dtype=torch.uint8), "mask": mask,
            "lang": torch.randn(b, 384, generator=g), "proprio": torch.rand(b, t, 8, generator=g) * 0.2,
            "action": torch.randint(0, 256, (b, t, 7), generator=g), "terminate": torch.randint(0, 2, (b, t), generator=g),
            "valid": torch.ones(b, t, dtype=torch.bool), "box_size": torch.rand(b, 2, 2, generator=g) * 0.3}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--crop", type=int, default=32, help="the gripper crop of the third variant, pixels")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    shipped = dict(history=1, gripper_token=True, lift_tokens=True)
    variants = {"shipped (fp32)": (preset("moo-cpu", "moo", **shipped), False),
                "shipped, bf16 autocast": (preset("moo-cpu", "moo", **shipped), True),
                "+ --history 2 (fp32)": (preset("moo-cpu", "moo", **(shipped | {"history": 2})), False),
                f"+ --gripper-crop {args.crop} (fp32)": (preset("moo-cpu", "moo", gripper_crop=args.crop, **shipped), False)}
    g = torch.Generator().manual_seed(0)
    state = {k: (make_policy(c), bf16) for k, (c, bf16) in variants.items()}
    opts = {k: torch.optim.AdamW(p.parameters(), 1e-4) for k, (p, _) in state.items()}
    times: dict[str, list[float]] = {k: [] for k in variants}
    for _ in range(args.rounds + 1):  # the first round warms up
        for k, (p, bf16) in state.items():
            b = batch(p.config, args.batch, g)
            t0 = time.perf_counter()
            for _ in range(5):
                with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                    loss = p(b)["loss"]
                opts[k].zero_grad()
                loss.backward()
                opts[k].step()
            times[k].append((time.perf_counter() - t0) / 5)
    base = None
    print(f"| variant | parameters | s per step (median, batch {args.batch}, {args.threads} threads) | x shipped |")
    print("|---|---|---|---|")
    for k, (p, _) in state.items():
        ts = sorted(times[k][1:])
        med = ts[len(ts) // 2]
        base = base or med
        print(f"| {k} | {p.num_parameters():,} | {med:.4f} | {med / base:.2f} |")


if __name__ == "__main__":
    main()
