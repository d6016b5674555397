"""Closed-loop evaluation of policies in the simulator: `moo eval`.

    moo eval --policy moo --policy rt1 --skills all --episodes 50 --workers 2 --out results/main
    moo eval --policy runs/moo --skills pick --variant table_checker --out results/checker

    from openmoo.evaluate import evaluate
    summary = evaluate("moo", skills=["pick"], splits=["seen", "unseen_category"], episodes=20, out="results/pick")

Each episode: a fresh scene with 2-4 distractors (evaluation seeds start at 2,000,000, disjoint from
collection and bench seeds), the detector once on the first frame, the mask, then the policy until
it terminates or the skill's time limit; the skill's success predicate gives the verdict and its
reason. A detector that does not find an instruction's object makes the episode a failure with the
reason "object not found".

Output folder, per policy (``OUT/<policy>/``):
    episodes.jsonl   one line per finished episode (resuming skips these)
    results.json     the success table by skill x split with Wilson 95 % intervals, per object,
                     and what produced it: policy, detector, dataset, seeds, code version
    results.md       the same table in markdown
    videos/          a sample of successes and failures per cell (first frame shows boxes and mask)
and, with several policies, ``OUT/comparison.md`` and ``OUT/comparison.png`` (a bar chart).
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import os
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from openmoo.catalog import EVAL_SPLITS
from openmoo.mask import ObjectNotFound, render_mask
from openmoo.sim.env import TabletopEnv
from openmoo.sim.skills import SKILLS, get_skill

EVAL_SEED = 2_000_000
RESULTS_VERSION = 1


# ------------------------------------------------------------------------------ one episode
def first_frame_boxes_for(env: TabletopEnv, n_objects: int, detector: str) -> tuple[list[str], list]:
    """The instruction's object names and the detector's best box for each on the current frame."""
    from openmoo.detect import first_frame_boxes

    names = [o.spec.name for o in env.episode.objects[:n_objects]]
    seg = env.render_seg() if detector == "oracle" else None
    return names, first_frame_boxes(detector, env.render_rgb(), names, seg=seg)


def rollout(policy, env: TabletopEnv, seed: int, options: dict | None = None, detector: str = "oracle", on_step=None) -> dict:
    """One closed-loop episode; returns the env's final info (+ ``boxes``, ``not_found``).

    ``policy``: a TokenPolicy or ``"expert"`` (the scripted oracle, which reads privileged state).
    ``on_step(obs, action, terminate)`` is called before every step."""
    obs, info = env.reset(seed=seed, options=options)
    n = len(get_skill(info["skill"]).roles)
    if policy == "expert":
        from openmoo.sim.expert import Expert

        expert = Expert()
        act = lambda o: (lambda s: (s.action, bool(s.terminate)))(expert.act(env))  # noqa: E731
        boxes = names = None
    else:
        mask = None
        boxes = names = None
        if policy.uses_mask:
            names, boxes = first_frame_boxes_for(env, n, detector)
            try:
                mask = render_mask(boxes, policy.config.image_size, env.image_size, names)
            except ObjectNotFound as e:
                return info | {"success": False, "reason": f"object not found: {e}", "not_found": True, "boxes": boxes, "names": names}
        policy.reset(info["instruction"], mask)
        act = policy.act
    while True:
        action, terminate = act(obs)
        if on_step is not None:
            on_step(obs, action, terminate)
        obs, _, term, trunc, info = env.step({"action": action, "terminate": int(terminate)})
        if term or trunc:
            return info | {"not_found": False, "boxes": boxes, "names": names}


# ------------------------------------------------------------------------------ statistics
def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval for k successes in n trials (95 % by default)."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def summarize(records: list[dict]) -> dict:
    """Success per skill x split (+ Wilson intervals), per skill and split averages, per object."""
    cells: dict[str, dict] = {}
    objects: dict[str, dict] = {}
    for r in records:
        c = cells.setdefault(f"{r['skill']}/{r['split']}", {"skill": r["skill"], "split": r["split"], "success": 0, "episodes": 0, "not_found": 0})
        c["success"] += r["success"]
        c["episodes"] += 1
        c["not_found"] += r["not_found"]
        o = objects.setdefault(r["target"], {"success": 0, "episodes": 0, "split": r["split"]})
        o["success"] += r["success"]
        o["episodes"] += 1
    for c in list(cells.values()) + list(objects.values()):
        c["rate"] = c["success"] / c["episodes"]
        c["ci95"] = list(wilson(c["success"], c["episodes"]))
    by_split: dict[str, list] = {}
    for c in cells.values():
        by_split.setdefault(c["split"], []).append(c["rate"])
    return {
        "cells": cells,
        "split_mean": {s: float(np.mean(v)) for s, v in by_split.items()},  # mean over skills, as in the paper's figure
        "per_object": dict(sorted(objects.items())),
        "episodes": len(records),
    }


# ------------------------------------------------------------------------------ workers
@dataclass(frozen=True)
class Job:
    skill: str
    split: str
    variant: str
    k: int  # episode index within the cell; seed = base seed + k

    @property
    def cell(self) -> str:
        return f"{self.skill}/{self.split}"


_STATE: dict = {}


def _init_worker(policy_ref: str, detector: str, seed: int, video_dir: str | None, videos_per_cell: int, threads: int) -> None:
    os.environ.setdefault("LP_NUM_THREADS", "1")
    import torch

    from openmoo.policy import load_named

    if threads:
        torch.set_num_threads(threads)
    policy = policy_ref if policy_ref == "expert" else load_named(policy_ref)
    _STATE.clear()
    _STATE.update(policy=policy, detector=detector, seed=seed, video_dir=video_dir, videos=videos_per_cell, envs={}, videos_written={})


def _run_job(job: Job) -> dict:
    st = _STATE
    policy = st["policy"]
    key = (job.skill, job.split, job.variant)
    if key not in st["envs"]:
        size = 128 if policy == "expert" else policy.config.image_size
        st["envs"][key] = TabletopEnv(skill=job.skill, split=job.split, variant=job.variant, segmentation=False, image_size=size)
    env = st["envs"][key]
    seed = st["seed"] + job.k
    frames: list = []
    record_video = st["video_dir"] is not None and st["videos"] > 0
    t0 = time.perf_counter()
    info = rollout(policy, env, seed, detector=st["detector"], on_step=(lambda o, a, t: frames.append(o["rgb"])) if record_video else None)
    rec = {
        "skill": job.skill,
        "split": job.split,
        "variant": job.variant,
        "k": job.k,
        "seed": seed,
        "instruction": info["instruction"],
        "target": info["targets"][0],
        "queries": info.get("names") or [],
        "success": bool(info["success"]),
        "reason": info.get("reason", ""),
        "steps": int(info.get("steps", 0)),
        "not_found": bool(info.get("not_found", False)),
        "seconds": round(time.perf_counter() - t0, 3),
    }
    outcome = "success" if rec["success"] else "failure"
    written = st["videos_written"]
    if record_video and written.get((job.cell, outcome), 0) < st["videos"]:
        written[(job.cell, outcome)] = written.get((job.cell, outcome), 0) + 1
        frames.append(env.render_rgb())  # the final state (or, when not found, the first frame alone)
        rec["video"] = str(_episode_video(rec, frames, info.get("boxes"), Path(st["video_dir"])))
    return rec


def _episode_video(rec: dict, frames: list, boxes, folder: Path) -> Path:
    from openmoo.video import box_centres, caption, draw_detections, draw_dots, upscale, write_video

    names = rec["queries"]
    scale = 2
    first = draw_detections(frames[0], boxes or [], names, scale=scale)
    out = [caption(first, [rec["instruction"], "detections + mask dots"])] * 5
    dots = box_centres(boxes, scale)
    out += [caption(draw_dots(np.asarray(upscale(f, scale)), dots), [rec["instruction"], f"step {t}"]) for t, f in enumerate(frames)]
    verdict = f"{'SUCCESS' if rec['success'] else 'FAILURE'}: {rec['reason']}"
    out += [caption(frames[-1], [rec["instruction"], verdict[:48]], scale=scale)] * 8
    variant = "" if rec["variant"] == "default" else f"-{rec['variant']}"
    name = f"{rec['skill']}-{rec['split']}{variant}-seed{rec['seed']}-{'success' if rec['success'] else 'failure'}.mp4"
    return write_video(folder / name, out)


# ------------------------------------------------------------------------------ the evaluation
def code_version() -> str:
    import openmoo

    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=Path(openmoo.__file__).parent, capture_output=True, text=True, timeout=5)
        if rev.returncode == 0:
            return f"{openmoo.__version__}+g{rev.stdout.strip()}"
    except (OSError, subprocess.SubprocessError):
        pass
    return openmoo.__version__


def describe_policy(ref: str) -> dict:
    if ref == "expert":
        return {"policy": "expert", "kind": "scripted expert (privileged state)", "dataset": None, "trained_with_detector": None}
    from openmoo.policy import load_named

    p = load_named(ref)
    meta = getattr(p, "meta", {})
    return {"policy": ref, "kind": p.config.kind, "parameters": p.num_parameters(), "config": p.config.to_dict(),
            "dataset": meta.get("dataset"), "trained_with_detector": meta.get("detector"), "train_steps": meta.get("steps")}


def evaluate(
    policy: str,
    skills: list[str],
    splits: list[str],
    episodes: int,
    detector: str = "miniowl",
    variant: str = "default",
    workers: int = 1,
    out: str | Path | None = None,
    seed: int = EVAL_SEED,
    videos: int = 1,
    resume: bool = True,
    progress: bool = True,
    threads: int = 1,
) -> dict:
    """Evaluate one policy (a shipped name, a checkpoint folder, or "expert"); returns the summary.

    With ``out``, finished episodes go to ``out/episodes.jsonl`` as they finish and a rerun with the
    same settings continues where it stopped; ``videos`` successes and failures per cell (and per
    worker) are written under ``out/videos``."""
    from tqdm import tqdm

    for s in skills:
        get_skill(s)
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    described = describe_policy(policy)  # a bad name or folder fails here, before any file is written
    from openmoo.sim.variants import get_variant

    get_variant(variant)
    settings = {"policy": policy, "detector": detector, "variant": variant, "seed": seed}
    records: list[dict] = []
    log = None
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        settings_path = out / "eval.json"
        if settings_path.exists() and resume:
            old = json.loads(settings_path.read_text())
            if old != settings:
                raise ValueError(f"{out} holds an evaluation with other settings ({old}); use another --out or --no-resume")
        elif (out / "episodes.jsonl").exists():
            (out / "episodes.jsonl").unlink()
        settings_path.write_text(json.dumps(settings, indent=1))
        log_path = out / "episodes.jsonl"
        if log_path.exists():
            records = [json.loads(line) for line in log_path.read_text().splitlines() if line.strip()]
        log = open(log_path, "a")
    done = {(r["skill"], r["split"], r["variant"], r["k"]) for r in records}
    jobs = [Job(sk, sp, variant, k) for k in range(episodes) for sk in skills for sp in splits if (sk, sp, variant, k) not in done]
    wanted = {(sk, sp, variant, k) for k in range(episodes) for sk in skills for sp in splits}
    records = [r for r in records if (r["skill"], r["split"], r["variant"], r["k"]) in wanted]
    video_dir = str(out / "videos") if out is not None and videos > 0 else None
    init = (policy, detector, seed, video_dir, videos, threads)
    bar = tqdm(total=len(wanted), initial=len(records), desc=f"eval {policy}", unit="ep", disable=not progress)

    def take(rec: dict) -> None:
        records.append(rec)
        if log:
            log.write(json.dumps(rec) + "\n")
            log.flush()
        bar.update()
        bar.set_postfix(success=f"{np.mean([r['success'] for r in records]):.0%}")

    try:
        if workers <= 1 or len(jobs) <= 1:
            _init_worker(*init)
            for job in jobs:
                take(_run_job(job))
        else:
            ctx = mp.get_context("spawn")  # torch and EGL do not survive fork
            with ctx.Pool(min(workers, len(jobs)), initializer=_init_worker, initargs=init) as pool:
                for rec in pool.imap_unordered(_run_job, jobs):
                    take(rec)
                pool.close()
                pool.join()
    finally:
        bar.close()
        if log:
            log.close()
    summary = summarize(records) | {
        "format_version": RESULTS_VERSION,
        "settings": settings | {"skills": skills, "splits": splits, "episodes_per_cell": episodes, "seeds": [seed, seed + episodes - 1]},
        "policy": described,
        "code_version": code_version(),
    }
    if out is not None:
        (out / "results.json").write_text(json.dumps(summary, indent=1))
        (out / "results.md").write_text(format_table(summary, skills, splits) + "\n\n" + format_objects(summary) + "\n")
    return summary


# ------------------------------------------------------------------------------ reports
def _pct(c: dict) -> str:
    lo, hi = c["ci95"]
    return f"{100 * c['rate']:.0f} % ({c['success']}/{c['episodes']}, {100 * lo:.0f}-{100 * hi:.0f})"


def format_table(summary: dict, skills: list[str], splits: list[str]) -> str:
    """Markdown: skills as rows, splits as columns, success with Wilson 95 % interval."""
    p = summary["policy"]
    det = "no detector" if p["policy"] == "expert" else f"detector `{summary['settings']['detector']}`"
    lines = [
        f"**{p['policy']}** ({p['kind']}), {det}, variant `{summary['settings']['variant']}`, "
        f"seeds {summary['settings']['seeds'][0]}-{summary['settings']['seeds'][1]}, openmoo {summary['code_version']}",
        "",
        "| skill | " + " | ".join(splits) + " |",
        "|---|" + "---|" * len(splits),
    ]
    for sk in skills:
        row = [_pct(summary["cells"][f"{sk}/{sp}"]) if f"{sk}/{sp}" in summary["cells"] else "-" for sp in splits]
        lines.append(f"| {sk} | " + " | ".join(row) + " |")
    lines.append("| **mean over skills** | " + " | ".join(f"**{100 * summary['split_mean'].get(sp, 0):.0f} %**" for sp in splits) + " |")
    return "\n".join(lines)


def format_objects(summary: dict) -> str:
    lines = ["| object | split | success |", "|---|---|---|"]
    for name, o in summary["per_object"].items():
        lines.append(f"| {name} | {o['split']} | {_pct(o)} |")
    return "\n".join(lines)


def format_comparison(summaries: dict[str, dict], splits: list[str]) -> str:
    """One row per policy: mean success over skills per split."""
    lines = ["| policy | " + " | ".join(splits) + " |", "|---|" + "---|" * len(splits)]
    for name, s in summaries.items():
        lines.append(f"| {name} | " + " | ".join(f"{100 * s['split_mean'].get(sp, 0):.0f} %" for sp in splits) + " |")
    return "\n".join(lines)


def plot_comparison(summaries: dict[str, dict], skills: list[str], splits: list[str], path: str | Path) -> Path:
    """Bar chart: one panel per split, skills on the x axis, one bar per policy, Wilson intervals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = skills + (["mean"] if len(skills) > 1 else [])
    fig, axes = plt.subplots(1, len(splits), figsize=(4.2 * len(splits), 3.6), sharey=True, squeeze=False)
    width = 0.8 / max(1, len(summaries))
    for ax, sp in zip(axes[0], splits):
        for j, (name, s) in enumerate(summaries.items()):
            rates, err = [], [[], []]
            for sk in groups:
                if sk == "mean":
                    r, lo, hi = s["split_mean"].get(sp, 0), None, None
                else:
                    c = s["cells"].get(f"{sk}/{sp}")
                    r, (lo, hi) = (c["rate"], c["ci95"]) if c else (0.0, (0.0, 0.0))
                rates.append(100 * r)
                err[0].append(100 * (r - lo) if lo is not None else 0)
                err[1].append(100 * (hi - r) if hi is not None else 0)
            x = np.arange(len(groups)) + (j - (len(summaries) - 1) / 2) * width
            ax.bar(x, rates, width, yerr=err, capsize=2, label=name)
        ax.set_title(sp.replace("_", " "))
        ax.set_xticks(np.arange(len(groups)), [g.replace("_", "\n") for g in groups], fontsize=8)
        ax.set_ylim(0, 105)
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].set_ylabel("success %")
    handles, names = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, names, loc="upper center", ncol=len(names), fontsize=9, frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 0.9))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def policy_label(ref: str) -> str:
    return Path(ref).name if os.sep in ref or Path(ref).exists() else ref


def evaluate_many(policies: list[str], skills: list[str], splits: list[str], episodes: int, out: str | Path, **kw) -> dict[str, dict]:
    """Evaluate several policies under the same seeds; one folder each, plus comparison files."""
    out = Path(out)
    labels = [policy_label(p) for p in policies]
    if len(set(labels)) != len(labels):
        raise ValueError(f"policies need distinct names for their result folders, got {labels}")
    summaries = {lab: evaluate(p, skills, splits, episodes, out=out / lab, **kw) for lab, p in zip(labels, policies)}
    if len(policies) > 1:
        (out / "comparison.md").write_text(format_comparison(summaries, splits) + "\n")
        plot_comparison(summaries, skills, splits, out / "comparison.png")
    else:
        plot_comparison(summaries, skills, splits, out / labels[0] / "chart.png")
    return summaries


def learning_curve(run: str | Path, skills: list[str], splits: list[str], episodes: int, out: str | Path | None = None, **kw) -> dict:
    """Closed-loop success against training time: every checkpoint kept under RUN/checkpoints
    (``moo train --keep-every N``) and the final one, evaluated under the same seeds."""
    from openmoo.policy import train_seconds

    run = Path(run)
    out = Path(out) if out else run / "curve"
    ckpts = {int(p.name.split("-")[1]): p for p in (run / "checkpoints").glob("step-*") if (p / "model.safetensors").exists()}
    if (run / "config.json").exists():
        ckpts.setdefault(int(json.loads((run / "config.json").read_text())["steps"]), run)
    if not ckpts:
        raise ValueError(f"{run}: no checkpoints (train with --keep-every N to keep some)")
    points = []
    for step in sorted(ckpts):
        meta = json.loads((ckpts[step] / "config.json").read_text())
        s = evaluate(str(ckpts[step]), skills, splits, episodes, out=out / f"step-{step}", **kw)
        points.append({"step": step, "train_minutes": train_seconds(meta) / 60, "split_mean": s["split_mean"],
                       "cells": {k: {"success": c["success"], "episodes": c["episodes"]} for k, c in s["cells"].items()}})
    curve = {"run": str(run), "skills": skills, "splits": splits, "episodes_per_cell": episodes, "points": points}
    (out / "curve.json").write_text(json.dumps(curve, indent=1))
    lines = ["| step | training minutes | " + " | ".join(splits) + " |", "|---|---|" + "---|" * len(splits)]
    for pt in points:
        lines.append(f"| {pt['step']} | {pt['train_minutes']:.0f} | " + " | ".join(f"{100 * pt['split_mean'].get(sp, 0):.0f} %" for sp in splits) + " |")
    (out / "curve.md").write_text("\n".join(lines) + "\n")
    _plot_curve(curve, out / "curve.png")
    return curve


def _plot_curve(curve: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.4))
    steps = [p["step"] for p in curve["points"]]
    for sp in curve["splits"]:
        ax.plot(steps, [100 * p["split_mean"].get(sp, 0) for p in curve["points"]], "o-", label=sp)
    ax.set_xlabel("training step (minutes on this machine below)")
    ax.set_xticks(steps, [f"{s}\n{p['train_minutes']:.0f} min" for s, p in zip(steps, curve["points"])], fontsize=7)
    ax.set_ylabel(f"success % ({', '.join(curve['skills'])})")
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(Path(curve["run"]).name, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def parse_list(value: str, valid: tuple[str, ...], what: str) -> list[str]:
    items = list(valid) if value == "all" else [v for v in value.split(",") if v]
    bad = [v for v in items if v not in valid]
    if bad or not items:
        raise ValueError(f"unknown {what} {', '.join(bad) or repr(value)}; valid: all, {', '.join(valid)}")
    return items


ALL_SKILLS = tuple(SKILLS)
ALL_SPLITS = EVAL_SPLITS
__all__ = ["EVAL_SEED", "Job", "evaluate", "evaluate_many", "rollout", "summarize", "wilson"]
