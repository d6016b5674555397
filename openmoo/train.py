"""Behaviour cloning: `moo train`. One plain loop; the same script runs under torchrun (DDP).

    moo train --data data/paper --policy moo --preset moo-cpu --steps 3000 --out runs/moo
    torchrun --nproc_per_node 2 -m openmoo.train --data data/paper --policy moo --steps 3000 --out runs/moo

Masks come from a detector run once on each episode's first frame and cached beside the dataset
(``DIR/detections/<detector>-<version>/<episode>.json``, a miniowl's version with its weights' digest), so the policy trains with the detector's
errors in the loop (default: the shipped miniowl). ``--detector oracle`` uses the simulator's
segmentation instead; episodes whose objects the detector does not find are left out.

Augmentation (``--augment``): a random shift of up to 6 px (the same for every frame of a window and
for its mask) and brightness/contrast jitter of +-15 %. ``--colour-jitter S``: light alone, one per
window (brightness x [1-S, 1+S], each colour channel x [1-S/2, 1+S/2], an offset up to S/4), drawn
from a stream of its own, so the same windows are drawn as without it and nothing moves.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import pickle
import shutil
import sys
import time
from pathlib import Path

import numpy as np
import torch

from openmoo.argtypes import name_weight, non_negative_float, non_negative_int, positive_float, positive_int
from openmoo.data.dataset import Dataset, skill_weights, tall_targets
from openmoo.policy import (DEFAULT_DETECTOR, POLICY_CLASSES, PRESETS, TokenPolicy, load_encoder, load_policy, make_policy, preset,
                            save_policy, train_seconds)
from openmoo.windows import METRICS, ValidationSet, WindowSource, dataset_groundings, dataset_langs, episode_labels


# ------------------------------------------------------------------------------ the loop
def setup_distributed() -> tuple[int, int]:
    if "WORLD_SIZE" not in os.environ:
        return 0, 1
    import torch.distributed as dist

    dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    return dist.get_rank(), dist.get_world_size()


def lr_at(step: int, total: int, base: float, warmup: int = 100) -> float:
    if step < warmup:
        return base * (step + 1) / warmup
    return base * 0.5 * (1 + math.cos(math.pi * min(1.0, (step - warmup) / max(1, total - warmup))))


def train(args: argparse.Namespace) -> Path:
    rank, world = setup_distributed()
    torch.manual_seed(args.seed + rank)
    if args.threads:
        torch.set_num_threads(args.threads)
    out = Path(args.out)
    device = "cuda" if torch.cuda.is_available() and not args.cpu else "cpu"
    args.skill_weight = _skill_weight_dict(getattr(args, "skill_weight", None))

    policy, step, optimizer_state = _start(args, out, device)
    cfg = policy.config
    datasets = [Dataset(d) for d in args.data]
    for d in datasets:
        if len(d) == 0:
            raise ValueError(f"{d.root} has no episodes")
        episode_labels(d)  # reads and checks every label array now (a bad one is named), not in a loader worker
    if args.data_share and len(args.data_share) != len(datasets):
        raise ValueError(f"--data-share needs one share per --data folder ({len(datasets)}), got {len(args.data_share)}")
    groundings = [dataset_groundings(d, policy, args.detector, progress=rank == 0) for d in datasets]
    masks = [m for g in groundings for m in g[0]]
    box_sizes = [b for g in groundings for b in g[1]] if policy.reads_boxes else None
    missed = sum(m is None for m in masks)
    if missed == len(masks):
        raise ValueError(f"the {args.detector} detector found the instruction's objects in none of the {len(masks)} episodes")
    if missed and rank == 0:
        print(f"{args.detector}: objects not found in {missed}/{len(masks)} first frames; those episodes are left out", file=sys.stderr)
    langs = np.concatenate([dataset_langs(d, policy) for d in datasets])
    weights = None
    if args.tall_weight not in (None, 1.0):
        tall = np.concatenate([tall_targets(d) for d in datasets])
        weights = np.where(tall, args.tall_weight, 1.0)
        if rank == 0:
            print(f"--tall-weight {args.tall_weight:g}: {int(tall.sum())} of {len(tall)} episodes have a tall first object",
                  file=sys.stderr)
    if args.skill_weight:
        by_skill = np.concatenate([skill_weights(d, args.skill_weight) for d in datasets])
        weights = by_skill if weights is None else weights * by_skill
        counts = {s: sum(m["skill"] == s for d in datasets for m in d.metas) for s in args.skill_weight}
        if not any(counts.values()):  # every rank: none may go on alone
            raise ValueError(f"--skill-weight names {', '.join(args.skill_weight)}, but the data holds no episode of "
                             + ("it" if len(args.skill_weight) == 1 else "them"))
        if rank == 0:
            print("--skill-weight: " + ", ".join(f"{s} x{w:g} ({counts[s]} episodes)" for s, w in args.skill_weight.items()),
                  file=sys.stderr)
    val = None
    if args.val_data and rank == 0:
        val = ValidationSet(args.val_data, policy, args.detector, max_windows=args.val_windows)
        print(f"validation: {len(val)} steps of {len(val.ds) - val.left_out} held-out episodes in {args.val_data}"
              + (f" ({val.left_out} left out: objects not found)" if val.left_out else ""), file=sys.stderr)

    model = policy
    if world > 1:
        model = torch.nn.parallel.DistributedDataParallel(policy)
    scale = args.encoder_lr_scale if args.encoder_lr_scale is not None else 1.0
    if scale == 1.0:
        opt = torch.optim.AdamW(policy.parameters(), lr=args.lr, weight_decay=0.01)
    else:  # the image encoder at its own share of the schedule's rate (the rest first: the "lr" logged is theirs)
        named = list(policy.named_parameters())
        opt = torch.optim.AdamW([{"params": [p for n, p in named if not n.startswith("encoder.")], "lr_scale": 1.0},
                                 {"params": [p for n, p in named if n.startswith("encoder.")], "lr_scale": scale}],
                                lr=args.lr, weight_decay=0.01)
    if optimizer_state is not None:
        opt.load_state_dict(optimizer_state)

    if rank == 0:
        for d in datasets:
            d.frame_store()  # decode once, before the loader workers start reading it
    if world > 1:
        import torch.distributed as dist

        dist.barrier()
    source = WindowSource([str(d.root) for d in datasets], cfg.history, masks, langs, args.seed + 1000 * rank + step, args.augment,
                          shares=args.data_share, chunk=cfg.chunk, failed_steps=args.failed_steps, box_sizes=box_sizes,
                          weights=weights, colour_jitter=args.colour_jitter or 0.0)
    loader = torch.utils.data.DataLoader(source, batch_size=args.batch, num_workers=args.loader_workers)
    metrics_path = out / "metrics.csv"
    columns = TRAIN_COLUMNS + (["goal_loss"] if cfg.aux_goal > 0 else []) + (val_columns(val, cfg.aux_goal > 0) if val is not None else [])
    log = MetricsLog(metrics_path, columns, resumed_step=step) if rank == 0 else None
    writer = _tensorboard(out) if rank == 0 else None

    from tqdm import tqdm

    bar = tqdm(total=args.steps, initial=step, desc="train", unit="step", disable=rank != 0)
    t0 = time.perf_counter()
    seen = 0
    it = iter(loader)
    policy.train()
    while step < args.steps:
        batch = {k: v.to(device) for k, v in next(it).items()}
        for g in opt.param_groups:
            g["lr"] = lr_at(step, args.steps, args.lr) * g.get("lr_scale", 1.0)
        if not policy.uses_mask:
            batch.pop("mask")
        with torch.autocast(device_type=device, dtype=torch.bfloat16, enabled=args.bf16):
            res = model(batch, label_sigma=args.label_sigma)
        if not torch.isfinite(res["loss"]):
            raise TrainingError(f"step {step + 1}: the loss is {res['loss'].item()} (not finite); nothing was saved after step "
                                f"{step - step % args.save_every}. Check the labels with `moo dataset check` on {', '.join(args.data)}, "
                                f"or lower --lr (now {args.lr})")
        opt.zero_grad(set_to_none=True)
        res["loss"].backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), 1.0)
        opt.step()
        step += 1
        seen += args.batch * world
        if rank == 0:
            rate = seen / (time.perf_counter() - t0)
            bar.update()
            bar.set_postfix(loss=f"{res['loss'].item():.3f}", acc=f"{res['token_accuracy'].item():.2f}", samples_s=f"{rate:.0f}")
            validate = val is not None and (step % args.val_every == 0 or step == args.steps)
            if step % args.log_every == 0 or step == args.steps or validate:
                row = {"step": step, **{k: round(res[k].item(), 5) for k in ("loss", "action_loss", "terminate_loss", "token_accuracy", "goal_loss")
                                        if k in res},
                       "lr": opt.param_groups[0]["lr"], "samples_per_s": round(rate, 1), "elapsed_s": round(time.perf_counter() - t0, 1),
                       "train_minutes": round((_prior_seconds(policy) + time.perf_counter() - t0) / 60, 2)}
                if validate:
                    row |= {f"val_{k}": round(v, 5) for k, v in val.measure(policy).items()}
                    bar.write(f"step {step}: validation translation error {row['val_trans_cm']:.2f} cm "
                              f"({100 * row['val_trans_rel']:.0f} % of the label), gripper {100 * row['val_grip_acc']:.1f} %, "
                              f"terminate recall {100 * row['val_term_recall']:.0f} %")
                log.write(row)
                if validate:
                    from openmoo.reports import plot_training

                    plot_training(metrics_path, out / "learning.png")
                if writer:
                    for k in ("loss", "token_accuracy"):
                        writer.add_scalar(k, res[k].item(), step)
            if step % args.save_every == 0 or step == args.steps:
                _save(policy, opt, step, out, args, datasets, time.perf_counter() - t0)
            if args.keep_every and step % args.keep_every == 0:  # for learning curves (moo learning-curve)
                save_policy(policy, out / "checkpoints" / f"step-{step}", _meta(policy, step, args, datasets, time.perf_counter() - t0))
    bar.close()
    if log:
        log.close()
    if world > 1:
        import torch.distributed as dist

        dist.destroy_process_group()
    return out


TRAIN_COLUMNS = ["step", "loss", "action_loss", "terminate_loss", "token_accuracy", "lr", "samples_per_s", "elapsed_s", "train_minutes"]


def val_columns(val: ValidationSet, goal: bool = False) -> list[str]:
    skills = sorted({val.skills[i] for i, _ in val.pairs})
    metrics = METRICS + (("goal_cm",) if goal else ())
    return [f"val_{k}" for k in metrics] + [f"val_{s}/{k}" for s in skills for k in metrics]


class MetricsLog:
    """``metrics.csv``: one row per logged step; validation columns filled on validation steps.

    On resume, rows after the checkpoint's step are dropped (they will be trained again) and the
    file is rewritten with this run's columns; starting over empties it."""

    def __init__(self, path: Path, columns: list[str], resumed_step: int):
        rows: list[dict] = []
        if path.exists() and path.stat().st_size and resumed_step:
            with open(path, newline="") as f:
                rows = [r for r in csv.DictReader(f) if int(r["step"]) <= resumed_step]
            columns = columns + [c for c in (rows[0] if rows else {}) if c not in columns]
        path.parent.mkdir(parents=True, exist_ok=True)
        self.file = open(path, "w", newline="")
        self.writer = csv.DictWriter(self.file, columns, restval="", extrasaction="ignore")
        self.writer.writeheader()
        self.writer.writerows(rows)
        self.file.flush()

    def write(self, row: dict) -> None:
        self.writer.writerow(row)
        self.file.flush()

    def close(self) -> None:
        self.file.close()


def _jitter(text: str) -> float:
    v = non_negative_float(text)
    if v >= 1:
        raise argparse.ArgumentTypeError(f"must be below 1 (a share of the light), got {text}")
    return v


def _skill_weight_dict(pairs) -> dict[str, float] | None:
    """--skill-weight's (skill, weight) pairs as a dict; an unknown skill, or one named twice, is refused.
    None: left out."""
    from openmoo.data.dataset import known_skills

    if pairs is None:
        return None
    skills, weights = known_skills(), {}
    for name, w in (pairs.items() if isinstance(pairs, dict) else pairs):
        if name not in skills:
            raise ValueError(f"--skill-weight {name}={w:g}: unknown skill {name!r}; skills: {', '.join(skills)}")
        if name in weights:
            raise ValueError(f"--skill-weight names {name} twice ({name}={weights[name]:g} and {name}={w:g}); give each skill once")
        weights[name] = float(w)
    return weights


def _meta(policy, step: int, args, datasets: list[Dataset], seconds: float) -> dict:
    """What a checkpoint's config.json says about how it was made."""
    return {
        "command": args.recorded_command or _command_line(),
        "dataset": str(datasets[0].root) if len(datasets) == 1 else [str(d.root) for d in datasets],
        "dataset_episodes": sum(len(d) for d in datasets),
        "data_share": args.data_share,
        "failed_steps": args.failed_steps,
        "tall_weight": args.tall_weight or 1.0,
        "skill_weight": dict(args.skill_weight or {}),
        "encoder_lr_scale": args.encoder_lr_scale if args.encoder_lr_scale is not None else 1.0,
        "detector": args.detector if policy.uses_mask else None,
        "steps": step,
        "batch": args.batch,
        "label_sigma": args.label_sigma,
        "init_encoder": args.init_encoder or getattr(policy, "meta", {}).get("init_encoder"),
        "augment": args.augment,
        "colour_jitter": args.colour_jitter or 0.0,
        "train_seconds_this_run": round(seconds, 1),
        # wall-clock training time over every run that led here (--resume adds to the checkpoint's)
        "train_seconds": round(_prior_seconds(policy) + seconds, 1),
    }


def _prior_seconds(policy) -> float:
    return train_seconds(getattr(policy, "meta", {}))  # meta is set when the policy was loaded from a checkpoint (--resume)


class TrainingError(RuntimeError):
    pass


STATE = "train_state.pt"
# the flags that define the model; on --resume they must agree with the checkpoint (or be left out)
MODEL_FLAGS = {"policy": "moo", "preset": "moo-cpu", "history": 6, "gripper_token": False, "chunk": 1, "proprio_bands": 0,
               "gripper_crop": 0, "object_crop": 0, "aux_goal": 0.0, "box_tokens": False, "lift_tokens": False}


def _start(args, out: Path, device: str):
    """The policy, the step and the optimiser state to start from: a fresh model, or with
    ``--resume`` the run's last checkpoint (the model flags checked against it)."""
    from openmoo.checkpoint import COMMIT, CONFIG, finish, member

    exists = (out / CONFIG).exists() or (out / STATE).exists() or (out / COMMIT).exists()
    if exists and not args.resume and not args.overwrite:
        raise TrainingError(f"{out} already holds a training run: add --resume to continue it, --overwrite to start it over, "
                            "or choose another --out")
    if not (args.resume and exists):
        if args.overwrite and exists:
            finish(out)
            for name in (CONFIG, "model.safetensors", STATE, "metrics.csv", "learning.png"):
                (out / name).unlink(missing_ok=True)
            shutil.rmtree(out / "checkpoints", ignore_errors=True)
        for flag, default in MODEL_FLAGS.items():
            if getattr(args, flag) is None:
                setattr(args, flag, default)
        if args.detector is None:
            args.detector = DEFAULT_DETECTOR
        policy = make_policy(preset(args.preset, args.policy, history=args.history, gripper_token=args.gripper_token,
                                    chunk=args.chunk, proprio_bands=args.proprio_bands,
                                    gripper_crop=args.gripper_crop, object_crop=args.object_crop, aux_goal=args.aux_goal, box_tokens=args.box_tokens,
                                    lift_tokens=args.lift_tokens))
        if args.init_encoder:
            load_encoder(policy, args.init_encoder)
        return policy.to(device), 0, None
    if args.init_encoder:
        raise TrainingError(f"--init-encoder starts a new run from a pretrained encoder; {out} already has its weights. "
                            "Leave it out with --resume (the run's config.json records it), or choose another --out")
    finish(out)  # a save killed after it committed is completed, one killed before is discarded
    policy = load_policy(out, device).train()
    if not isinstance(policy, TokenPolicy):
        raise TrainingError(f"{out} holds an ensemble of {len(policy.members)} policies (moo ensemble), which does not train; "
                            "resume one of its members' runs, or choose another --out")
    _check_flags(args, policy, out)
    if not member(out, STATE).exists():
        raise TrainingError(f"{out / STATE} is missing: the run's weights are there but not its optimiser state, so it cannot "
                            "continue exactly; start a new run from it with another --out, or --overwrite")
    try:
        st = torch.load(out / STATE, weights_only=False)
        step = int(st["step"])
    except (OSError, RuntimeError, EOFError, KeyError, TypeError, ValueError, pickle.UnpicklingError) as e:
        raise TrainingError(f"{out / STATE}: unreadable optimiser state ({type(e).__name__}: {e}); resume from a copy under "
                            f"{out / 'checkpoints'} or start over with --overwrite") from None
    if step != policy.meta.get("steps"):
        raise TrainingError(f"{out}: {STATE} is at step {step} but {CONFIG} at step {policy.meta.get('steps')} (files from "
                            "different saves); resume from a copy under checkpoints/ or start over with --overwrite")
    return policy, step, st["optimizer"]


def _check_flags(args, policy, out: Path) -> None:
    """--resume with a model flag that contradicts the checkpoint is refused (it would be ignored), and
    so is a --tall-weight or --skill-weight other than the run's (it would change the data order); left
    out, it is the run's."""
    cfg = policy.config
    given = {f: getattr(args, f) for f in MODEL_FLAGS if getattr(args, f) is not None}
    wrong = []
    if given.get("policy", cfg.kind) != cfg.kind:
        wrong.append(f"--policy {given['policy']} (the run is {cfg.kind})")
    if given.get("history", cfg.history) != cfg.history:
        wrong.append(f"--history {given['history']} (the run has {cfg.history})")
    if given.get("gripper_token") and not cfg.gripper_token:
        wrong.append("--gripper-token (the run has none)")
    if given.get("chunk", cfg.chunk) != cfg.chunk:
        wrong.append(f"--chunk {given['chunk']} (the run has {cfg.chunk})")
    if given.get("proprio_bands", cfg.proprio_bands) != cfg.proprio_bands:
        wrong.append(f"--proprio-bands {given['proprio_bands']} (the run has {cfg.proprio_bands})")
    if given.get("gripper_crop", cfg.gripper_crop) != cfg.gripper_crop:
        wrong.append(f"--gripper-crop {given['gripper_crop']} (the run has {cfg.gripper_crop})")
    if given.get("object_crop", cfg.object_crop) != cfg.object_crop:
        wrong.append(f"--object-crop {given['object_crop']} (the run has {cfg.object_crop})")
    if given.get("aux_goal", cfg.aux_goal) != cfg.aux_goal:
        wrong.append(f"--aux-goal {given['aux_goal']} (the run has {cfg.aux_goal})")
    if given.get("box_tokens") and not cfg.box_tokens:
        wrong.append("--box-tokens (the run has none)")
    if given.get("lift_tokens") and not cfg.lift_tokens:
        wrong.append("--lift-tokens (the run has none)")
    arch = {"history": cfg.history, "gripper_token": cfg.gripper_token, "chunk": cfg.chunk, "proprio_bands": cfg.proprio_bands,
            "gripper_crop": cfg.gripper_crop, "object_crop": cfg.object_crop, "aux_goal": cfg.aux_goal, "box_tokens": cfg.box_tokens,
            "lift_tokens": cfg.lift_tokens}  # the config's model flags
    if "preset" in given and preset(given["preset"], cfg.kind, **arch).to_dict() != cfg.to_dict():
        wrong.append(f"--preset {given['preset']} (the run's architecture differs from it)")
    trained_with = policy.meta.get("detector")
    if args.detector is None:  # left out: the run's masks
        args.detector = trained_with or DEFAULT_DETECTOR
    elif policy.uses_mask and trained_with and args.detector != trained_with:
        wrong.append(f"--detector {args.detector} (the run trained with {trained_with})")
    # settings recorded in the run's config.json, not its architecture: left out, each continues as it was
    # (the data order, the augmentation, the optimiser groups)
    for attr, default in (("tall_weight", 1.0), ("colour_jitter", 0.0), ("encoder_lr_scale", 1.0)):
        ran = float(policy.meta.get(attr, default))
        if getattr(args, attr) is None:
            setattr(args, attr, ran)
        elif getattr(args, attr) != ran:
            wrong.append(f"--{attr.replace('_', '-')} {getattr(args, attr):g} (the run has {ran:g})")
    ran_skills = {k: float(v) for k, v in (policy.meta.get("skill_weight") or {}).items()}
    if args.skill_weight is None:
        args.skill_weight = ran_skills
    elif args.skill_weight != ran_skills:
        given_text = " ".join(f"{k}={v:g}" for k, v in args.skill_weight.items())
        ran_text = " ".join(f"{k}={v:g}" for k, v in ran_skills.items()) or "none"
        wrong.append(f"--skill-weight {given_text} (the run has {ran_text})")
    if wrong:
        raise TrainingError(f"{out}: --resume continues the run as it was made, but " + "; ".join(wrong)
                            + ". Leave these flags out, or start a new run with another --out")
    for flag in MODEL_FLAGS:
        setattr(args, flag, {"policy": cfg.kind, **arch}.get(flag, getattr(args, flag)))


def _save(policy, opt, step: int, out: Path, args, datasets: list[Dataset], seconds: float) -> None:
    """Weights, config and optimiser state as one unit: a kill leaves the previous save or this one."""
    state = {"optimizer": opt.state_dict(), "step": step}
    save_policy(policy, out, _meta(policy, step, args, datasets, seconds), more={STATE: lambda path: torch.save(state, path)})


def _command_line() -> str:
    argv = sys.argv[1:]
    return "moo train " + " ".join(argv[1:] if argv[:1] == ["train"] else argv)


def _tensorboard(out: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        return None
    return SummaryWriter(str(out / "tb"))


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", required=True, nargs="+", metavar="DIR", help="one or more datasets (e.g. demonstrations and DAgger rounds)")
    p.add_argument("--data-share", type=float, nargs="+", metavar="W",
                   help="share of training windows drawn from each --data folder (default: in proportion to its steps)")
    p.add_argument("--failed-steps", type=positive_int, metavar="N",
                   help="cut the tails of failed DAgger rollouts (meta policy_success false): train on their first N steps only "
                        "(default: every step)")
    p.add_argument("--tall-weight", type=positive_float, metavar="W",
                   help="draw windows of episodes whose first object is tall (its shape >= 10 cm high: cans, bottles, cereal "
                        "boxes) W times as often per step (default 1)")
    p.add_argument("--skill-weight", type=name_weight, nargs="+", metavar="SKILL=W",
                   help="draw windows of this skill's episodes W times as often per step, e.g. place_upright=2 "
                        "(default: every skill 1; multiplies --tall-weight)")
    p.add_argument("--policy", choices=list(POLICY_CLASSES), help="policy kind (default moo)")
    p.add_argument("--preset", help=f"size preset (default moo-cpu): {', '.join(PRESETS)}")
    p.add_argument("--history", type=positive_int, help="frames per window (default 6; the expert needs only the current one)")
    p.add_argument("--gripper-token", action="store_true", default=None,
                   help="add a token with the gripper projected into the image (PolicyConfig.gripper_token)")
    p.add_argument("--chunk", type=positive_int,
                   help="action chunking: each step also predicts the next CHUNK - 1 actions, ensembled at run time (default 1)")
    p.add_argument("--proprio-bands", type=non_negative_int,
                   help="Fourier features of the TCP position and jaw gap in the proprioception token, this many octaves "
                        "from 64 cm down (default 0: the raw numbers; PolicyConfig.proprio_bands)")
    p.add_argument("--gripper-crop", type=non_negative_int, metavar="PIXELS",
                   help="add a token from a PIXELS x PIXELS crop of the full-resolution frame around the gripper, a multiple "
                        "of 8 (default 0: none; PolicyConfig.gripper_crop)")
    p.add_argument("--object-crop", type=non_negative_int, metavar="PIXELS",
                   help="MOO: add a token from a PIXELS x PIXELS crop of the full-resolution frame around the first "
                        "object's mask dot, a multiple of 8 (default 0: none; PolicyConfig.object_crop)")
    p.add_argument("--aux-goal", type=non_negative_float, metavar="WEIGHT",
                   help="train an auxiliary target with this loss weight: where the hand will be at the next jaw change (the "
                        "grasp or release point), relative to it, in cm (default 0: none; PolicyConfig.aux_goal)")
    p.add_argument("--box-tokens", action="store_true", default=None,
                   help="MOO: each mask dot's token also reads the width and height of the detector's box it came from "
                        "(PolicyConfig.box_tokens)")
    p.add_argument("--lift-tokens", action="store_true", default=None,
                   help="MOO: each mask dot's token also reads where its object stands, its box lifted through the fixed "
                        "camera onto the table (centre and top height, metres), and the gripper token reads them relative "
                        "to the TCP (PolicyConfig.lift_tokens)")
    p.add_argument("--detector", default=None,
                   help="masks from this detector on each first frame: a backend of `moo detect`, oracle (ground truth), "
                        "none (all-zero masks, the no-grounding control), or a miniowl weights folder (default miniowl; "
                        "with --resume, the one the run trained with)")
    p.add_argument("--init-encoder", metavar="DIR",
                   help="start the image encoder from a pretrained one (`moo pretrain-encoder --out DIR`; same preset and policy)")
    p.add_argument("--encoder-lr-scale", type=positive_float, metavar="S",
                   help="the image encoder learns at S times the schedule's rate, the rest at the rate itself (default 1; "
                        "below 1 keeps more of a pretrained encoder, --init-encoder)")
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--batch", type=int, default=32)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--augment", action="store_true")
    p.add_argument("--colour-jitter", type=_jitter, metavar="S",
                   help="random light per window, the same for its frames: brightness x [1-S, 1+S], each colour channel "
                        "x [1-S/2, 1+S/2], an offset up to S/4; nothing moves (default 0: none; windows.colour_jitter)")
    p.add_argument("--label-sigma", type=float, default=2.0, help="Gaussian soft action labels, in bins (0: one-hot cross-entropy)")
    p.add_argument("--bf16", action="store_true", help="bfloat16 autocast")
    p.add_argument("--threads", type=int, default=0, help="torch intra-op threads (0: torch's default)")
    p.add_argument("--loader-workers", type=int, default=1)
    p.add_argument("--seed", type=non_negative_int, default=0)
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint (state, schedule, data order)")
    p.add_argument("--overwrite", action="store_true",
                   help="start over in an --out that already holds a run (its checkpoint, metrics and kept checkpoints are deleted)")
    p.add_argument("--cpu", action="store_true", help="train on the CPU even if a GPU is present")
    p.add_argument("--log-every", type=int, default=10)
    p.add_argument("--save-every", type=int, default=500)
    p.add_argument("--val-data", metavar="DIR", help="held-out episodes (another `moo collect` folder) for teacher-forced validation")
    p.add_argument("--val-every", type=int, default=1000, help="validate every N steps (and at the last)")
    p.add_argument("--val-windows", type=int, default=8000, help="at most this many validation steps (a fixed random subset)")
    p.add_argument("--keep-every", type=int, default=0, help="also keep a copy every N steps under OUT/checkpoints/step-N")
    p.add_argument("--recorded-command", default=None, help=argparse.SUPPRESS)


def main(argv: list[str] | None = None) -> int:
    """``python -m openmoo.train ARGS`` (what torchrun launches) is ``moo train ARGS``, with the same errors (no tracebacks)."""
    p = argparse.ArgumentParser(prog="moo train", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(p)
    args = p.parse_args(argv)
    try:
        out = train(args)
    except (ValueError, RuntimeError) as e:  # bad input: say what was expected, as `moo train` does
        print(f"moo train: error: {e}", file=sys.stderr)
        return 2
    if int(os.environ.get("RANK", "0")) == 0:
        print(f"checkpoint: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
