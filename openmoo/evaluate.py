"""Closed-loop evaluation of policies in the simulator: `moo eval`.

    moo eval --policy moo --policy rt1 --skills all --episodes 50 --workers 2 --out results/main
    moo eval --policy runs/moo --skills pick --variant table_checker --out results/checker
    moo eval --policy moo --skills pick,move_near --splits seen,unseen_category --modality image --out results/modality-image

    from openmoo.evaluate import evaluate
    summary = evaluate("moo", skills=["pick"], splits=["seen", "unseen_category"], episodes=20, out="results/pick")

Each episode: a fresh scene with 2-4 distractors (evaluation seeds start at 2,000,000, disjoint from
collection and bench seeds), the detector once on the first frame, the mask, then the policy until
it terminates or the skill's time limit; the skill's success predicate gives the verdict and its
reason. A detector that does not find an instruction's object makes the episode a failure with the
reason "object not found".

The modality says how each episode names its objects to the policy's grounding: ``text`` (the
instruction's descriptions, to the detector), ``image`` (an exemplar crop of each object from another
scene, to the detector: :class:`openmoo.episode.ExemplarQueries`, crops kept under
``OUT/<policy>/exemplars``), ``click`` (the centre of each object's ground-truth box in the first
frame, the dot itself, no detector) or ``pointing`` (a simulated person points at each object in a
gesture frame of the first state, and the object the finger meets in that picture is the dot, no
detector: :class:`openmoo.pointing.PointingQueries`, frames kept under ``OUT/<policy>/gestures``).

Output folder, per policy (``OUT/<policy>/``):
    episodes.jsonl   one line per finished episode (resuming skips these)
    results.json     the success table by skill x split with Wilson 95 % intervals, per object,
                     how each skill's failures ended ("never grasped", "upside down", ...),
                     and what produced it: policy, detector, dataset, seeds, code version
    results.md       the same tables in markdown
    videos/          a sample of successes and failures per cell (first frame shows boxes and mask)
and, with several policies, ``OUT/comparison.md`` and ``OUT/comparison.png`` (a bar chart).

With ``ray`` (``moo eval --ray [ADDRESS]``, :mod:`openmoo.parallel`) the episodes run as Ray actors,
here or on a cluster; records and videos come back to this process, which writes them as above.
"""

from __future__ import annotations

import json
import os
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from openmoo.catalog import EVAL_SPLITS
from openmoo.episode import EpisodeVideo, make_agent, modality_queries, policy_detector, policy_label, run_episode
from openmoo.parallel import each, import_ray, returned_file, write_returned
from openmoo.reports import (format_comparison, format_endings, format_objects, format_table, plot_comparison, plot_curve,
                             summarize)
from openmoo.sim.env import TabletopEnv
from openmoo.sim.skills import get_skill

EVAL_SEED = 2_000_000
RESULTS_VERSION = 1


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


def _init_worker(policy_ref: str, detector: str, modality: str, cache_dir: str | None, seed: int, video_dir: str | None,
                 videos_per_cell: int, threads: int, return_files: bool = False) -> None:
    """``return_files`` (Ray workers, maybe on other machines): videos go back to the driver with the
    record, under "files" as (path, bytes), instead of being written here."""
    os.environ.setdefault("LP_NUM_THREADS", "1")
    import torch

    if threads:
        torch.set_num_threads(threads)
    _STATE.clear()
    queries = modality_queries(modality, detector, cache_dir)
    _STATE.update(agent=make_agent(policy_ref, detector, queries), seed=seed, video_dir=video_dir, videos=videos_per_cell, envs={},
                  videos_written={}, return_files=return_files)


def _run_job(job: Job) -> dict:
    st = _STATE
    agent = st["agent"]
    key = (job.skill, job.split, job.variant)
    if key not in st["envs"]:
        st["envs"][key] = TabletopEnv(skill=job.skill, split=job.split, variant=job.variant, segmentation=False, image_size=agent.image_size)
    env = st["envs"][key]
    seed = st["seed"] + job.k
    video = EpisodeVideo() if st["video_dir"] is not None and st["videos"] > 0 else None
    t0 = time.perf_counter()
    r = run_episode(env, agent, seed, on_step=video)
    rec = {
        "skill": job.skill,
        "split": job.split,
        "variant": job.variant,
        "k": job.k,
        "seed": seed,
        "instruction": r.instruction,
        "target": r.targets[0],
        "queries": r.grounding.queries if r.grounding.boxes is not None else [],
        "success": r.success,
        "reason": r.reason,
        "steps": r.steps,
        "not_found": r.not_found,
        "ending": r.ending,
        "time_limit": r.truncated,
        "seconds": round(time.perf_counter() - t0, 3),
    }
    outcome = "success" if rec["success"] else "failure"
    written = st["videos_written"]
    if video is not None and written.get((job.cell, outcome), 0) < st["videos"]:
        written[(job.cell, outcome)] = written.get((job.cell, outcome), 0) + 1
        variant = "" if job.variant == "default" else f"-{job.variant}"
        name = f"{job.skill}-{job.split}{variant}-seed{seed}-{outcome}.mp4"
        if st["return_files"]:
            rec["files"] = [returned_file(Path(st["video_dir"]) / name, lambda scratch: video.write(scratch / name, r))]
            rec["video"] = rec["files"][0][0]
        else:
            rec["video"] = str(video.write(Path(st["video_dir"]) / name, r))
    return rec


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


def weights_key(ref: str) -> str | None:
    """Content hash of the policy's weights: an evaluation resumes only with the same weights."""
    if ref == "expert":
        return None
    from openmoo.checkpoint import weights_digest
    from openmoo.policy import policy_folder

    return weights_digest(policy_folder(ref))


def describe_policy(ref: str) -> dict:
    if ref == "expert":
        return {"policy": "expert", "kind": "scripted expert (privileged state)", "dataset": None, "trained_with_detector": None,
                "reads_mask": False}
    from openmoo.policy import load_named

    p = load_named(ref)
    meta = getattr(p, "meta", {})
    return {"policy": ref, "kind": p.config.kind, "reads_mask": p.uses_mask, "parameters": p.num_parameters(), "config": p.config.to_dict(),
            "dataset": meta.get("dataset"), "trained_with_detector": meta.get("detector"), "train_steps": meta.get("steps")}


def evaluate(
    policy: str,
    skills: list[str],
    splits: list[str],
    episodes: int,
    detector: str | None = None,
    variant: str = "default",
    workers: int = 1,
    out: str | Path | None = None,
    seed: int = EVAL_SEED,
    videos: int = 1,
    resume: bool = True,
    progress: bool = True,
    threads: int = 1,
    modality: str = "text",
    ray: str | None = None,
) -> dict:
    """Evaluate one policy (a shipped name, a checkpoint folder, or "expert"); returns the summary.
    ``modality`` (text, image, click, pointing) says how each episode names its objects (see the module docstring).
    ``detector``: the mask source; left out, the one the policy trained with (``policy_detector``).
    ``ray``: run the episodes on Ray (an address, or "local" for an instance started here; see
    :mod:`openmoo.parallel`) with ``workers`` actors instead of local processes.

    With ``out``, finished episodes go to ``out/episodes.jsonl`` as they finish and a rerun with the
    same settings continues where it stopped; ``videos`` successes and failures per cell (and per
    worker) are written under ``out/videos``."""
    from tqdm import tqdm

    for s in skills:
        get_skill(s)
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    described = describe_policy(policy)  # a bad name or folder fails here, before any file is written
    detector = policy_detector(policy, detector)  # none named: the masks it trained on
    if ray is not None:
        import_ray()  # and so does a missing Ray
    from openmoo.sim.variants import get_variant

    get_variant(variant)
    modality_queries(modality, detector)  # a bad modality, or one the mask source cannot take, fails before any file is written
    if modality != "text" and not described["reads_mask"]:
        raise ValueError(f"modality {modality} names the objects through the mask; {policy} ({described['kind']}) reads none")
    settings = {"policy": policy, "weights": weights_key(policy), "detector": detector, "variant": variant, "seed": seed, "modality": modality}
    records: list[dict] = []
    log = None
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        settings_path = out / "eval.json"
        if settings_path.exists() and resume:
            try:
                old = {"modality": "text"} | json.loads(settings_path.read_text())  # folders from before modalities were text
            except (OSError, UnicodeDecodeError, json.JSONDecodeError, TypeError) as e:
                raise ValueError(f"{settings_path}: unreadable ({e}); use another --out, or --no-resume to start over") from None
            if old != settings:
                diff = ", ".join(f"{k} {old.get(k)!r} now {v!r}" for k, v in settings.items() if old.get(k) != v)
                raise ValueError(f"{out} holds an evaluation made with other settings ({diff}): its episodes cannot be mixed "
                                 "with these; use another --out, or --no-resume to start over")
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
    kept = {"image": "exemplars", "pointing": "gestures"}.get(modality)  # what a modality's query source keeps to look at
    cache_dir = str(out / kept) if out is not None and kept else None
    init = (policy, detector, modality, cache_dir, seed, video_dir, videos, threads)
    bar = tqdm(total=len(wanted), initial=len(records), desc=f"eval {policy}", unit="ep", disable=not progress)

    def take(rec: dict) -> None:
        write_returned(rec.pop("files", ()))
        records.append(rec)
        if log:
            log.write(json.dumps(rec) + "\n")
            log.flush()
        bar.update()
        bar.set_postfix(success=f"{np.mean([r['success'] for r in records]):.0%}")

    try:
        for rec in each(_run_job, jobs, workers, _init_worker, init if ray is None else (*init, True), ray=ray,
                        label=lambda job: f"{job.cell} episode {job.k}"):
            take(rec)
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
        parts = [format_table(summary, skills, splits), format_endings(summary, skills), format_objects(summary)]
        (out / "results.md").write_text("\n\n".join(part for part in parts if part) + "\n")
    return summary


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
    plot_curve(curve, out / "curve.png", run / "metrics.csv")
    return curve


def parse_list(value: str, valid: tuple[str, ...], what: str) -> list[str]:
    items = list(valid) if value == "all" else [v for v in value.split(",") if v]
    bad = [v for v in items if v not in valid]
    if bad or not items:
        raise ValueError(f"unknown {what} {', '.join(bad) or repr(value)}; valid: all, {', '.join(valid)}")
    return items


ALL_SPLITS = EVAL_SPLITS
__all__ = ["EVAL_SEED", "Job", "evaluate", "evaluate_many", "learning_curve"]
