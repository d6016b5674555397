"""`moo bench-policy`: parameters, FLOPs and latency per control step (with and without the frame
cache), and training samples/s, for each preset; and the same control-step figures for trained
policies as they are saved (a shipped name or a checkpoint folder, ensembles included).

    moo bench-policy --presets moo-cpu,moo-2m,moo-10m,moo-111m
    moo bench-policy --presets none --policy moo --policy runs/moo-ens2
"""

from __future__ import annotations

import time

import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from openmoo.policy import load_named, make_policy, preset


def _obs(s: int, rng) -> dict:
    return {"rgb": rng.integers(0, 256, (s, s, 3), dtype=np.uint8), "proprio": rng.normal(size=8).astype(np.float32)}


def _time(fn, min_time: float = 1.0, min_runs: int = 3) -> float:
    fn()  # warm-up
    runs, t0 = 0, time.perf_counter()
    while runs < min_runs or time.perf_counter() - t0 < min_time:
        fn()
        runs += 1
    return (time.perf_counter() - t0) / runs


def _started(p) -> tuple[np.ndarray, list[dict]]:
    """Start an episode of policy ``p`` on random frames, its frame history full: (mask, history)."""
    s = p.config.image_size
    rng = np.random.default_rng(0)
    mask = np.zeros((s, s), np.float32)
    mask[s // 2, s // 3] = 1.0
    box = np.array([[0.1, 0.15], [0.0, 0.0]], np.float32) if getattr(p, "reads_boxes", False) else None  # a can-sized box
    p.reset("pick red soda can", mask if p.uses_mask else None, lang=rng.normal(size=384).astype(np.float32), box_size=box)
    history = [_obs(s, rng) for _ in range(p.config.history)]
    for o in history:
        p.act(o)
    return mask, history


def _flops(fn) -> int:
    with FlopCounterMode(display=False) as fc:
        fn()
    return fc.get_total_flops()


def bench_preset(name: str, kind: str = "moo", train_batch: int = 8, train_steps: int = 3) -> dict:
    cfg = preset(name, kind)
    p = make_policy(cfg).eval()
    s, h = cfg.image_size, cfg.history
    mask, history = _started(p)
    flops_cached, flops_uncached = _flops(lambda: p.act(history[-1])), _flops(lambda: p.act_uncached(history))
    cached = _time(lambda: p.act(history[-1]))
    uncached = _time(lambda: p.act_uncached(history))
    # training throughput (windows of `history` frames)
    p.train()
    opt = torch.optim.AdamW(p.parameters(), 1e-4)
    b = {
        "rgb": torch.randint(0, 256, (train_batch, h, s, s, 3), dtype=torch.uint8),
        "mask": torch.from_numpy(np.repeat(mask[None], train_batch, 0)),
        "lang": torch.randn(train_batch, 384),
        "proprio": torch.randn(train_batch, h, 8),
        "action": torch.randint(0, 256, (train_batch, h, 7)),
        "terminate": torch.zeros(train_batch, h, dtype=torch.long),
        "valid": torch.ones(train_batch, h, dtype=torch.bool),
    }
    if not p.uses_mask:
        b.pop("mask")

    def step():
        loss = p(b)["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()

    t_step = _time(step, min_time=2.0, min_runs=train_steps)
    return {
        "preset": name,
        "kind": kind,
        "parameters": p.num_parameters(),
        "gflops_per_step_cached": flops_cached / 1e9,
        "gflops_per_step_uncached": flops_uncached / 1e9,
        "latency_ms_cached": cached * 1e3,
        "latency_ms_uncached": uncached * 1e3,
        "control_hz_cached": 1 / cached,
        "train_samples_per_s": train_batch / t_step,
        "threads": torch.get_num_threads(),
    }


def bench_trained(ref: str) -> dict:
    """Control-step cost of a trained policy as saved (its own history, tokens and members)."""
    p = load_named(ref).eval()
    _, history = _started(p)
    flops = _flops(lambda: p.act(history[-1]))
    cached = _time(lambda: p.act(history[-1]))
    members = len(getattr(p, "members", [])) or 1
    return {"preset": f"{ref} ({members} members)" if members > 1 else ref, "kind": p.config.kind, "parameters": p.num_parameters(),
            "gflops_per_step_cached": flops / 1e9, "gflops_per_step_uncached": None,
            "latency_ms_cached": cached * 1e3, "latency_ms_uncached": None, "control_hz_cached": 1 / cached,
            "train_samples_per_s": None, "threads": torch.get_num_threads()}


def _num(x, fmt: str) -> str:
    return "-" if x is None else format(x, fmt)


def format_report(rows: list[dict]) -> str:
    lines = [
        "| preset | kind | params | GFLOPs/step (cached / all frames) | latency ms (cached / all frames) | control Hz (cached) | train samples/s |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['preset']} | {r['kind']} | {r['parameters'] / 1e6:.2f}M | {r['gflops_per_step_cached']:.3f} / {_num(r['gflops_per_step_uncached'], '.3f')} | "
            f"{r['latency_ms_cached']:.1f} / {_num(r['latency_ms_uncached'], '.1f')} | {r['control_hz_cached']:.0f} | {_num(r['train_samples_per_s'], '.1f')} |"
        )
    return "\n".join(lines)
