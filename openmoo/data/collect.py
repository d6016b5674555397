"""Parallel, resumable collection of scripted-expert demonstrations.

    moo collect --out data/pick --skills pick --split train --episodes 200 --workers 2 --seed 0
    moo collect --out data/paper --mix paper --episodes 5000 --workers 2     # the paper's data shape

The dataset has ``episodes`` slots. Slot ``k`` gets its skill and split from the plan (a seeded
draw, so the same command gives the same dataset) and tries expert episodes with seeds derived
from (seed, k, attempt) until one succeeds (at most ``max_attempts``). Each finished slot is one
file written atomically; a slot whose attempts all fail leaves a ``.skip`` marker. Running the same
command again continues with the slots that have neither, so a ``kill -9`` loses at most the
episodes in flight, and nothing is duplicated or half-written.

With ``ray`` (``moo collect --ray [ADDRESS]``, :mod:`openmoo.parallel`) the same slots run as Ray
actors, on this machine or a cluster; their files come back to this process as bytes and are
written here, so the nodes need no shared disk and the dataset is the same, byte for byte.

    moo bench-dataset --ray --episodes 40                     # episodes/hour: local workers vs Ray, same plan
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from openmoo.catalog import SPLITS, check_choice
from openmoo.data.format import EPISODE_DIR, FORMAT_VERSION, DatasetError, EpisodeRecord, episode_path, write_episode
from openmoo.parallel import import_ray, returned_file, unordered, write_returned

# The paper: 59,051 episodes, 13,239 of them diverse-object picks; the rest use the core objects
# across the skills. (skill, split, share of episodes)
MIXES: dict[str, list[tuple[str, str, float]]] = {
    "paper": [
        ("pick", "diverse", 13239 / 59051),
        *[(s, "core", (1 - 13239 / 59051) / 5) for s in ("pick", "move_near", "knock_over", "place_upright", "place_into")],
    ],
}


@dataclass
class Plan:
    """What a dataset folder is collected with; stored in dataset.json and checked on resume."""

    entries: list[tuple[str, str, float]]  # (skill, split, weight)
    seed: int = 0
    noise: float = 0.0
    noise_near: float = 0.0  # the expert's noise near objects and in contact (DART-style); 0: none there
    descent_slope: float = 3.0  # the expert's height above its goal per metre of horizontal error (Expert)
    upright_yaw: str = "nearest"  # how the expert's place-upright grasp picks its wrist yaw (Expert)
    false_close: float = 0.0  # share of episodes whose executed jaw closes once too early (Expert); 0: none
    keep_failures: bool = False
    max_attempts: int = 5
    image_size: int = 128
    variant: str = "default"
    mix: str | None = None
    # DAgger (`moo dagger`): roll this policy out instead of the expert, label every visited state
    # with the expert, and keep every episode, successful or not
    policy: str | None = None
    beta: float = 0.0  # share of steps the expert executes instead of the policy
    detector: str = "miniowl"  # the policy's masks
    generated: int = 0  # split "generated": this many procedural objects (generated_catalog) make its pool
    generated_kinds: str = ""  # ... of these procedural kinds only (comma-separated); "": every kind generated_catalog uses

    def slot(self, k: int) -> tuple[str, str]:
        w = np.array([e[2] for e in self.entries], dtype=float)
        i = int(np.random.default_rng([self.seed, k, 7]).choice(len(w), p=w / w.sum()))
        return self.entries[i][0], self.entries[i][1]

    def episode_seed(self, k: int, attempt: int) -> int:
        return int(np.random.SeedSequence([self.seed, k, attempt]).generate_state(1)[0] & 0x7FFFFFFF)

    def comparable(self) -> dict:
        d = asdict(self)
        d["entries"] = [list(e) for e in self.entries]
        if self.policy is None:  # expert datasets: the header reads as it did before DAgger existed
            for k in ("policy", "beta", "detector"):
                d.pop(k)
        if not self.noise_near:  # ... and as it did before near-object noise existed
            d.pop("noise_near")
        if self.descent_slope == 3.0:  # ... and before the expert's descent slope was a choice
            d.pop("descent_slope")
        if self.upright_yaw == "nearest":  # ... and before its place-upright yaw was
            d.pop("upright_yaw")
        if not self.false_close:  # ... and before premature closes existed
            d.pop("false_close")
        if not self.generated:  # ... and before procedural objects could be collected
            d.pop("generated")
        if not self.generated_kinds:  # ... and before their kinds could be chosen
            d.pop("generated_kinds")
        return d


def make_plan(skills: list[str] | None, split: str, mix: str | None, **kw) -> Plan:
    from openmoo.sim.skills import get_skill

    generated = kw.get("generated", 0)
    if generated < 0:
        raise ValueError(f"--generated is a number of procedural objects, >= 0; got {generated}")
    if mix is not None:
        if mix not in MIXES:
            raise ValueError(f"unknown mix {mix!r}; valid: {', '.join(MIXES)}")
        if generated:
            raise ValueError(f"--generated {generated} goes with --split generated, not with --mix {mix}: collect the procedural "
                             "objects' episodes into their own folder and train on both (moo train --data A B --data-share ...)")
        return Plan(entries=list(MIXES[mix]), mix=mix, **kw)
    check_choice("split", split, SPLITS)
    kinds = kw.get("generated_kinds", "")
    if kinds:
        if not generated:
            raise ValueError(f"--generated-kinds {kinds} goes with --split generated --generated N")
        generated_kind_list(kinds)  # a bad kind fails here, before any file is written
    if (split == "generated") != bool(generated):
        raise ValueError("--split generated needs --generated N (how many procedural objects make the pool, e.g. 1000)"
                         if generated == 0 else f"--generated {generated} needs --split generated (got --split {split})")
    if not skills:
        raise ValueError("give --skills or --mix")
    for s in skills:
        get_skill(s)
    if split == "generated":
        from openmoo.catalog.procedural import SKILLS as GENERATED_SKILLS  # what every procedural object takes part in

        for s in skills:
            if s not in GENERATED_SKILLS:
                raise ValueError(f"procedural objects take part in {', '.join(GENERATED_SKILLS)} only; "
                                 f"--skills {s} cannot use --split generated")
    return Plan(entries=[(s, split, 1.0) for s in skills], **kw)


GENERATOR_SEED = 1  # the procedural generator's seed for collected objects (object k of N is the same for every N)
# Procedural kinds built like an evaluation object: the peg and the goblet use the builders of the
# open-world chess piece and trophy (the robustness variant open_world_objects), so they stay out
GENERATED_KINDS_LEFT_OUT = ("peg", "goblet")


def generated_kind_list(kinds: str = "") -> tuple[str, ...]:
    """The procedural kinds a generated pool draws from: those named in ``kinds`` (comma-separated,
    e.g. "block,cylinder,bottle"), or every kind but ``GENERATED_KINDS_LEFT_OUT`` when empty."""
    from openmoo.catalog.procedural import KINDS

    usable = [k for k in KINDS if k not in GENERATED_KINDS_LEFT_OUT]
    if not kinds:
        return tuple(usable)
    out = tuple(dict.fromkeys(k.strip() for k in kinds.split(",") if k.strip()))
    if not out:
        raise ValueError(f"--generated-kinds {kinds!r} names no kind; valid: {', '.join(usable)}")
    for k in out:
        if k in GENERATED_KINDS_LEFT_OUT:
            raise ValueError(f"--generated-kinds: {k} is left out (it is built like an open-world evaluation object); "
                             f"valid: {', '.join(usable)}")
        if k not in usable:
            raise ValueError(f"--generated-kinds: unknown procedural kind {k!r}; valid: {', '.join(usable)}")
    return out


def generated_catalog(n: int, kinds: str = ""):
    """The default catalog plus ``n`` procedural objects (``openmoo.catalog.procedural``, generator
    seed ``GENERATOR_SEED``, of the kinds ``generated_kind_list(kinds)``) as split "generated"."""
    from openmoo.catalog import Catalog, load_catalog
    from openmoo.catalog.procedural import generate_objects

    base = load_catalog()
    use = set(generated_kind_list(kinds))
    objs = generate_objects(GENERATOR_SEED, n, accept=lambda kind, colour: kind in use)
    suffix = f"+generated{n}" + (f"[{','.join(sorted(use))}]" if kinds else "")
    cat = Catalog(list(base) + objs, name=base.name + suffix, version=base.version, category_names=base.category_names)
    return cat


def dataset_header(plan: Plan, episodes: int, command: str) -> dict:
    from openmoo import action
    from openmoo.catalog import load_catalog
    from openmoo.sim import env as env_mod
    from openmoo.sim import scene

    cat = load_catalog()
    return {
        "format": "openmoo-dataset",
        "format_version": FORMAT_VERSION,
        "episodes": episodes,
        "plan": plan.comparable(),
        "command": command,
        "catalog": {"name": cat.name, "objects": len(cat)},
        "simulator": {
            "version": env_mod.SIM_VERSION,
            "control_hz": action.CONTROL_HZ,
            "substeps": env_mod.SUBSTEPS,
            "timestep": scene.TIMESTEP,
            "action_low": action.ACTION_LOW.tolist(),
            "action_high": action.ACTION_HIGH.tolist(),
        },
        "camera": {
            "name": "head",
            "pos": scene.CAMERA_POS.tolist(),
            "lookat": scene.CAMERA_LOOKAT.tolist(),
            "fovy": scene.CAMERA_FOVY,
            "image_size": plan.image_size,
            "quality": "fast",
        },
        "created": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }


# ------------------------------------------------------------------------------ worker side
_ENVS: dict = {}
# Ray workers (maybe on other machines) send their files back to the driver as bytes instead of writing them
_RETURN_FILES = False


def _worker_init(return_files: bool = False) -> None:
    global _RETURN_FILES
    os.environ.setdefault("LP_NUM_THREADS", "1")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    _RETURN_FILES = return_files


def _save_episode(root: Path, index: int, rec: EpisodeRecord, files: list) -> None:
    if not _RETURN_FILES:
        write_episode(root, index, rec)
        return
    files.append(returned_file(episode_path(root, index), lambda scratch: write_episode(scratch, index, rec)))  # the one episode writer


def _save_text(path: Path, text: str, files: list) -> None:
    if _RETURN_FILES:
        files.append((str(path), text.encode()))
    else:
        path.write_text(text)


def record_episode(env, agent, seed: int, options: dict | None = None) -> EpisodeRecord:
    """Run one episode with ``run_episode`` (the expert, or any agent that labels its steps),
    keeping every frame the camera saw and every label."""
    from openmoo.episode import run_episode

    rgb, proprio, action, executed, term, seg0 = [], [], [], [], [], []

    def keep(env, obs, step) -> None:
        if step is None:  # the final observation: no label
            return
        if not seg0:
            seg0.append(env.render_seg())
        rgb.append(obs["rgb"])
        proprio.append(obs["proprio"])
        action.append(step.action if step.label is None else step.label)
        executed.append(step.action)
        term.append(int(step.terminate if step.label_terminate is None else step.label_terminate))

    r = run_episode(env, agent, seed, options, on_step=keep)
    meta = {
        "instruction": r.instruction,
        "skill": r.skill,
        "split": r.split,
        "seed": seed,
        "targets": r.targets,
        "target_names": r.grounding.names,
        "objects": r.objects,
        "success": r.success,
        "reason": r.reason,
        "failure": r.failure,
        "truncated": r.truncated,
        "noise": getattr(agent, "noise", 0.0),
        **({"noise_near": agent.noise_near} if getattr(agent, "noise_near", 0.0) else {}),
        **({"descent_slope": agent.descent_slope} if getattr(agent, "descent_slope", 3.0) != 3.0 else {}),
        # the one skill it changes, so the other skills' episodes read as they did before it was a choice
        **({"upright_yaw": agent.upright_yaw} if getattr(agent, "upright_yaw", "nearest") != "nearest" and r.skill == "place_upright" else {}),
        **({"false_close": agent.false_close, "false_closed": agent.false_closed} if getattr(agent, "false_close", 0.0) else {}),
        "variant": env.variant.name,
        "detections": None,  # filled in beside the episode by the detector (detections/<name>/)
    }
    return EpisodeRecord(meta, rgb, np.array(proprio), np.array(action), np.array(executed), np.array(term, np.uint8),
                         seg0[0] if seg0 else env.render_seg())


def _collect_slot(job: tuple[str, dict, int]) -> dict:
    """One slot, start to finish: its files are written under ``root``, or (Ray workers) returned
    under "files" as (path, bytes), the slot's episode or skip marker last."""
    files: list = []
    result = _run_slot(job, files)
    return {**result, "files": files} if _RETURN_FILES else result


def _run_slot(job: tuple[str, dict, int], files: list) -> dict:
    from openmoo.episode import ExpertAgent
    from openmoo.sim.env import TabletopEnv

    root, plan_d, k = job
    plan = Plan(**{**plan_d, "entries": [tuple(e) for e in plan_d["entries"]]})
    skill, split = plan.slot(k)
    key = (skill, split, plan.generated, plan.generated_kinds)
    if key not in _ENVS:
        catalog = generated_catalog(plan.generated, plan.generated_kinds) if split == "generated" else None
        _ENVS[key] = TabletopEnv(skill=skill, split=split, variant=plan.variant, image_size=plan.image_size, segmentation=False,
                                 catalog=catalog)
    env = _ENVS[key]
    if plan.policy is not None:
        return _relabel_slot(Path(root), plan, k, env, files)
    attempts = 0
    for attempt in range(plan.max_attempts):
        seed = plan.episode_seed(k, attempt)
        rec = record_episode(env, ExpertAgent(noise=plan.noise, seed=seed, noise_near=plan.noise_near,
                                                descent_slope=plan.descent_slope, upright_yaw=plan.upright_yaw,
                                                false_close=plan.false_close), seed)
        attempts += 1
        if rec.meta["success"]:
            _save_episode(Path(root), k, rec, files)
            return {"slot": k, "attempts": attempts, "success": True, "steps": len(rec.rgb)}
        if plan.keep_failures:
            _save_episode(Path(root) / "failures", k * 100 + attempt, rec, files)
    marker = episode_path(Path(root), k).with_suffix(".skip")
    _save_text(marker, json.dumps({"slot": k, "attempts": attempts, "reason": rec.meta["reason"]}), files)
    return {"slot": k, "attempts": attempts, "success": False, "steps": 0}


_AGENTS: dict = {}


def _relabel_slot(root: Path, plan: Plan, k: int, env, files: list) -> dict:
    """DAgger: one rollout of the plan's policy, every state labelled by the expert, always kept."""
    from openmoo.episode import RelabelledAgent, make_agent

    if (plan.policy, plan.detector) not in _AGENTS:
        _AGENTS[(plan.policy, plan.detector)] = make_agent(plan.policy, plan.detector)
    seed = plan.episode_seed(k, 0)
    rec = record_episode(env, RelabelledAgent(_AGENTS[(plan.policy, plan.detector)], plan.beta, seed=seed,
                                               descent_slope=plan.descent_slope, upright_yaw=plan.upright_yaw), seed)
    if not rec.rgb:  # the detector missed an object: no state was visited
        marker = episode_path(root, k).with_suffix(".skip")
        _save_text(marker, json.dumps({"slot": k, "attempts": 1, "reason": rec.meta["reason"]}), files)
        return {"slot": k, "attempts": 1, "success": False, "steps": 0}
    rec.meta |= {"policy": plan.policy, "policy_success": rec.meta["success"], "beta": plan.beta}
    _save_episode(root, k, rec, files)
    return {"slot": k, "attempts": 1, "success": True, "steps": len(rec.rgb), "policy_success": rec.meta["policy_success"]}


# ------------------------------------------------------------------------------ driver
def pending_slots(root: Path, episodes: int) -> list[int]:
    d = Path(root) / EPISODE_DIR
    for stale in d.glob("*.tmp*"):  # left by a killed writer: never a finished episode
        stale.unlink()
    done = {int(p.stem) for p in d.glob("*.zip")} | {int(p.stem) for p in d.glob("*.skip")}
    return [k for k in range(episodes) if k not in done]


def collect(root: str | Path, plan: Plan, episodes: int, workers: int = 1, command: str = "", progress: bool = True,
            ray: str | None = None) -> dict:
    """Collect the slots of ``root`` that have no file yet; returns counts and speed. ``ray``: run
    them on Ray (an address, or "local" for an instance started here; see :mod:`openmoo.parallel`)
    with ``workers`` actors instead of local processes."""
    if ray is not None:
        import_ray()  # a missing extra fails here, before any file is written
    root = Path(root)
    (root / EPISODE_DIR).mkdir(parents=True, exist_ok=True)
    header_path = root / "dataset.json"
    header = dataset_header(plan, episodes, command)
    if header_path.exists():
        old = json.loads(header_path.read_text())
        if old.get("format_version") != FORMAT_VERSION:
            raise DatasetError(f"{header_path}: format version {old.get('format_version')}, this openmoo writes {FORMAT_VERSION}")
        if old["plan"] != header["plan"]:
            raise DatasetError(
                f"{root} was collected with a different plan: {old['plan']} (now {header['plan']}); use another --out"
            )
        header["created"] = old["created"]
    tmp = header_path.with_suffix(".tmp")
    tmp.write_text(json.dumps(header, indent=1))
    os.replace(tmp, header_path)

    todo = pending_slots(root, episodes)
    jobs = [(str(root), plan.comparable(), k) for k in todo]
    stats = {"slots": len(todo), "episodes": 0, "attempts": 0, "skipped": 0, "policy_success": 0}
    t0 = time.perf_counter()
    bar = tqdm(total=episodes, initial=episodes - len(todo), desc="collect", unit="ep", disable=not progress)

    def account(r: dict) -> None:
        write_returned(r.pop("files", ()))
        stats["attempts"] += r["attempts"]
        stats["episodes"] += int(r["success"])
        stats["skipped"] += int(not r["success"])
        stats["policy_success"] += int(r.get("policy_success", False))
        bar.update()
        rate = stats["episodes"] / max(time.perf_counter() - t0, 1e-9) * 3600
        if plan.policy:  # a DAgger round: every rollout is kept, what matters is how often the policy succeeded
            bar.set_postfix(policy_success=f"{stats['policy_success'] / max(stats['episodes'], 1):.1%}", ep_per_h=f"{rate:.0f}")
        else:  # demonstrations: the share of attempts the expert got right (failed ones are retried)
            bar.set_postfix(success=f"{stats['episodes'] / max(stats['attempts'], 1):.1%}", ep_per_h=f"{rate:.0f}")

    if (workers > 1 or ray is not None) and jobs:
        init = () if ray is None else (True,)
        for r in unordered(_collect_slot, jobs, workers, initializer=_worker_init, initargs=init, ray=ray, chunksize=2,
                           label=lambda job: f"slot {job[2]}"):
            account(r)
    else:
        for j in jobs:
            account(_collect_slot(j))
    bar.close()
    stats["seconds"] = time.perf_counter() - t0
    stats["episodes_per_hour"] = stats["episodes"] / max(stats["seconds"], 1e-9) * 3600
    return stats
