"""`moo bench-expert`: simulator speed and scripted-expert success per skill x split.

    moo bench-expert --episodes 100 --workers 2            # the README's table
    moo bench-expert --episodes 5 --skills pick --json     # a quick look
    moo bench-expert --episodes 40 --splits train --noise 0.01 --noise-near 0.003 --speed-steps 20   # how much noise it survives
"""

from __future__ import annotations

import collections
import multiprocessing as mp
import os
import time

import numpy as np
from tqdm import tqdm

from openmoo.sim.skills import SKILLS

BENCH_SEED = 1_000_000  # bench seeds are disjoint from collection seeds (which start at 0)
_ENVS: dict = {}


def _worker_init() -> None:
    os.environ.setdefault("LP_NUM_THREADS", "1")  # llvmpipe: one render thread per worker


def _episode(task: tuple[str, str, int, float, float, float, str, float]) -> dict:
    from openmoo.episode import ExpertAgent, run_episode
    from openmoo.sim.env import TabletopEnv

    skill, split, seed, noise, noise_near, slope, upright_yaw, false_close = task
    key = (skill, split)
    if key not in _ENVS:
        _ENVS[key] = TabletopEnv(skill=skill, split=split, segmentation=False)
    agent = ExpertAgent(noise=noise, seed=seed, noise_near=noise_near, descent_slope=slope, upright_yaw=upright_yaw,
                        false_close=false_close)
    r = run_episode(_ENVS[key], agent, seed)
    return {"skill": skill, "split": split, "seed": seed, "success": r.success, "reason": r.reason, "target": r.targets[0],
            "steps": r.steps, "failure": r.failure, "false_closed": agent.false_closed}


def step_speed(steps: int = 300, segmentation: bool = True, seed: int = 0) -> float:
    """Env control steps per second (physics + rendering) on one process: episodes run by
    ``run_episode``, timed between consecutive observations, the expert's own time taken out."""
    from openmoo.episode import ExpertAgent, run_episode
    from openmoo.sim.env import TabletopEnv

    class Timed(ExpertAgent):
        def act(self, env, obs):
            t = time.perf_counter()
            s = super().act(env, obs)
            acts.append(time.perf_counter() - t)
            return s

    env, agent = TabletopEnv(skill="pick", segmentation=segmentation), Timed()
    acts: list[float] = []
    stamps: list[float] = []
    env_seconds, done, k = 0.0, 0, 0
    while done < steps:
        acts.clear()
        stamps.clear()
        run_episode(env, agent, seed + k, on_step=lambda e, o, s: stamps.append(time.perf_counter()))
        # from the first observation to the last: every env.step, and every act but the first
        env_seconds += stamps[-1] - stamps[0] - sum(acts[1:])
        done += len(stamps) - 1
        k += 1
    env.close()
    return done / env_seconds


def bench_expert(episodes: int, workers: int, skills: list[str], splits: list[str], speed_steps: int = 300,
                 noise: float = 0.0, noise_near: float = 0.0, descent_slope: float = 3.0, upright_yaw: str = "nearest",
                 false_close: float = 0.0) -> dict:
    """``noise`` / ``noise_near``: the expert's execution noise away from / near objects,
    ``descent_slope`` its approach, ``upright_yaw`` its place-upright grasp and ``false_close`` its
    share of premature closes (:class:`openmoo.sim.expert.Expert`), to measure how the expert does
    with them."""
    from openmoo.sim.expert import Expert

    Expert(noise=noise, noise_near=noise_near, descent_slope=descent_slope, upright_yaw=upright_yaw,
           false_close=false_close)  # a bad value fails here, before the speed runs and the workers
    speed = {
        "steps_per_s_rgb_seg": step_speed(speed_steps, segmentation=True),
        "steps_per_s_rgb": step_speed(speed_steps, segmentation=False),
    }
    tasks = [(sk, sp, BENCH_SEED + i, noise, noise_near, descent_slope, upright_yaw, false_close) for sk in skills for sp in splits for i in range(episodes)]
    results = []
    t0 = time.perf_counter()
    bar = tqdm(total=len(tasks), desc="expert episodes", unit="ep")
    if workers > 1:
        ctx = mp.get_context("spawn")
        with ctx.Pool(workers, initializer=_worker_init) as pool:
            for r in pool.imap_unordered(_episode, tasks, chunksize=4):
                results.append(r)
                bar.update()
                bar.set_postfix(success=f"{np.mean([x['success'] for x in results]):.1%}")
    else:
        for t in tasks:
            results.append(_episode(t))
            bar.update()
            bar.set_postfix(success=f"{np.mean([x['success'] for x in results]):.1%}")
    bar.close()
    wall = time.perf_counter() - t0
    table = {}
    failures = collections.defaultdict(list)
    for sk in skills:
        for sp in splits:
            rs = [r for r in results if r["skill"] == sk and r["split"] == sp]
            closed = [r for r in rs if r["false_closed"]]
            table[f"{sk}/{sp}"] = {"success": sum(r["success"] for r in rs), "episodes": len(rs),
                                   "mean_steps": float(np.mean([r["steps"] for r in rs])),
                                   "false_closed": len(closed), "false_closed_success": sum(r["success"] for r in closed)}
            for r in rs:
                if not r["success"]:
                    failures[f"{sk}/{sp}"].append(f"seed {r['seed']} {r['target']}: {r['failure'] or r['reason']}")
    return {
        "speed": speed | {"episodes_per_hour": len(tasks) / wall * 3600, "workers": workers},
        "success": table,
        "failures": dict(failures),
        "cpu_count": os.cpu_count(),
        "noise": {"far": noise, "near": noise_near},
        "descent_slope": descent_slope,
        "upright_yaw": upright_yaw,
        "false_close": false_close,
    }


def format_report(rep: dict, skills: list[str], splits: list[str]) -> str:
    s = rep["speed"]
    lines = [
        f"control steps/s, one process, 128x128: RGB+segmentation {s['steps_per_s_rgb_seg']:.0f}, RGB only {s['steps_per_s_rgb']:.0f}",
        f"expert episodes/hour with {s['workers']} worker(s): {s['episodes_per_hour']:.0f}",
        *([f"execution noise per step: {rep['noise']['far']} m away from objects, {rep['noise']['near']} m near them"]
          if any(rep.get("noise", {}).values()) else []),
        *([f"descent slope: {rep['descent_slope']} m of height per m of horizontal error"]
          if rep.get("descent_slope", 3.0) != 3.0 else []),
        *([f"place-upright wrist yaw: {rep['upright_yaw']}"] if rep.get("upright_yaw", "nearest") != "nearest" else []),
        *([f"premature closes: in a share {rep['false_close']} of episodes (cells: episodes where one happened, "
           "and how many of those the expert still won)"] if rep.get("false_close") else []),
        "",
        "| skill | " + " | ".join(splits) + " |",
        "|---|" + "---|" * len(splits),
    ]
    for sk in skills:
        cells = []
        for sp in splits:
            c = rep["success"][f"{sk}/{sp}"]
            cell = f"{c['success']}/{c['episodes']} ({c['success'] / max(c['episodes'], 1):.0%}), {c['mean_steps']:.1f} steps"
            if rep.get("false_close"):
                cell += f", closed early in {c['false_closed']} (won {c['false_closed_success']})"
            cells.append(cell)
        lines.append(f"| {sk} | " + " | ".join(cells) + " |")
    if rep["failures"]:
        lines.append("")
        lines.append("failures:")
        for k, v in rep["failures"].items():
            for f in v:
                lines.append(f"  {k}: {f}")
    return "\n".join(lines)


DEFAULT_SKILLS = list(SKILLS)
