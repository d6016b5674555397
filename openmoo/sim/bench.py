"""Gymnasium vector-env speed: env steps/s with 1 and 2 async envs (one process and renderer each).

    python -m openmoo.sim.bench                           # 1 and 2 async envs, 300 vector steps each
    python -m openmoo.sim.bench --envs 1,2,4 --steps 50 --json
"""

from __future__ import annotations

import argparse
import json
import os
import time

import gymnasium as gym
import numpy as np

from openmoo.sim import GYM_ID


def vec_step_speed(num_envs: int, steps: int = 300, mode: str = "async", segmentation: bool = True, seed: int = 0) -> dict:
    """Env steps per second, summed over ``num_envs`` envs made by ``gym.make_vec``, under uniform random
    motion from the action space with ``terminate`` held at 0, so episodes end at the skill's time limit
    (or on a physics failure) and their resets are timed at that rate. Start-up and the first reset are not
    timed. The motion is not the expert's, so these numbers are not ``moo bench-expert``'s."""
    # spawn: a forked child cannot use a GL context this process may already hold
    vector_kwargs = {"context": "spawn"} if mode == "async" else {}
    envs = gym.make_vec(GYM_ID, num_envs=num_envs, vectorization_mode=mode, vector_kwargs=vector_kwargs,
                        segmentation=segmentation)
    envs.action_space["action"].seed(seed)
    envs.reset(seed=seed)
    hold = np.zeros(num_envs, np.int64)
    t0 = time.perf_counter()
    for _ in range(steps):
        envs.step({"action": envs.action_space["action"].sample(), "terminate": hold})
    seconds = time.perf_counter() - t0
    envs.close()
    return {"mode": mode, "num_envs": num_envs, "vector_steps": steps, "seconds": seconds,
            "env_steps_per_s": steps * num_envs / seconds}


def format_report(rows: list[dict]) -> str:
    base = rows[0]["env_steps_per_s"]
    lines = ["| envs | mode | env steps/s | vs first row |", "|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['num_envs']} | {r['mode']} | {r['env_steps_per_s']:.0f} | {r['env_steps_per_s'] / base:.2f}x |")
    return "\n".join(lines + [f"({os.cpu_count()} CPU cores, {rows[0]['vector_steps']} vector steps per row)"])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--envs", default="1,2", help="comma-separated numbers of envs, one row each")
    p.add_argument("--steps", type=int, default=300, help="vector steps timed per row")
    p.add_argument("--mode", default="async", choices=["async", "sync"])
    p.add_argument("--no-seg", action="store_true", help="render RGB only")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    rows = [vec_step_speed(int(n), args.steps, args.mode, segmentation=not args.no_seg) for n in args.envs.split(",")]
    print(json.dumps(rows, indent=2) if args.json else format_report(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
