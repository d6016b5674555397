"""Pretraining a policy's image encoder on simulator renders: `moo pretrain-encoder`.

The paper's FiLM-EfficientNet starts from ImageNet weights; ours would start from random ones. This
gives it a start on what a manipulation policy has to see, from privileged labels the simulator has
at every frame and a camera image does not say outright:

    moo pretrain-encoder --renders data/renders --episodes 3000 --workers 2 --steps 4000 --out runs/encoder
    moo train --data data/paper10k ... --init-encoder runs/encoder --out runs/moo-pre

Renders (resumable, one file per shard of ``SHARD`` episodes): scripted-expert episodes of the paper
mix on the training splits only (the evaluation's unseen objects and categories are never shown),
every ``--every``-th frame with its segmentation, the hand's proprioception, where the instruction's
objects are and which way object 0's top points, whether the jaw holds it, and the first frame's
ground-truth boxes (the mask's dots, fixed for the episode as in training).

Targets, from the encoder's last feature map (the heads are dropped after pretraining):
    seg     per pixel of a 16 x 16 grid: background / the first masked object / the second / another object
    pos     where each masked object stands (its body origin, at the base of the catalog's shapes)
            relative to the TCP (decimetres; Huber loss)
    up      object 0's top direction (unit vector; the side a lying can's top is on)
    held    whether both fingers hold object 0

The encoder is built from the policy preset and flags it will be fine-tuned with (``--preset``,
``--policy``), sees the same input (RGB, pixel coordinates and the dilated mask channel, at the
preset's resolution) and no language: FiLM's language weights get no gradient and stay zero, its
biases are trained with the rest of the encoder.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

SHARD = 50  # episodes per render file
SEG_GRID = 16  # the segmentation target's grid
SEG_CLASSES = 4  # background, first masked object, second masked object, any other object
HELD_OUT_SHARDS = 1  # the last shard(s) of the render folder are validation, never trained on
STATE = "pretrain_state.pt"


class PretrainError(ValueError):
    pass


# ------------------------------------------------------------------------------ renders
def render_shard(job: tuple[str, int, int, int, int, float]) -> dict:
    """Episodes ``shard * size ...`` of the plan, every ``every``-th frame, into ``root/shard-NNNN.npz``
    (written to a temporary name, then renamed: a killed worker leaves no half shard)."""
    from openmoo.data.collect import make_plan
    from openmoo.detect import boxes_from_segmentation
    from openmoo.episode import ExpertAgent, run_episode
    from openmoo.sim.env import TabletopEnv
    from openmoo.sim.skills import get_skill

    root, shard, size, seed, every, noise = job
    plan = make_plan(None, "train", "paper", seed=seed, noise=noise)
    rows: dict[str, list] = {k: [] for k in ("rgb", "seg", "proprio", "pos", "up", "held", "boxes", "two")}
    envs: dict = {}
    for k in range(shard * size, (shard + 1) * size):
        skill, split = plan.slot(k)
        if (skill, split) not in envs:
            envs[skill, split] = TabletopEnv(skill=skill, split=split, segmentation=False)
        env = envs[skill, split]
        roles = len(get_skill(skill).roles)
        first: dict = {}

        def keep(env, obs, step, roles=roles, first=first) -> None:
            if step is None:
                return
            seg = env.render_seg()
            if not first:  # the mask's boxes, from the first frame; NaN for an unseen object or a one-object skill
                first["boxes"] = np.full((2, 4), np.nan, np.float32)
                for k, box in enumerate(boxes_from_segmentation(seg, list(range(roles)))):
                    if box is not None:
                        first["boxes"][k] = box
                first["t"] = 0
            t = first["t"]
            first["t"] += 1
            if t % every:
                return
            w = env.world
            tcp = w.tcp_pos
            pos = np.full((2, 3), np.nan, np.float32)
            for i in range(roles):
                pos[i] = w.obj(i).pos - tcp
            rows["rgb"].append(obs["rgb"])
            rows["seg"].append(seg.astype(np.int8))
            rows["proprio"].append(obs["proprio"])
            rows["pos"].append(pos)
            rows["up"].append(w.obj(0).up.astype(np.float32))
            rows["held"].append(w.is_grasped(0))
            rows["boxes"].append(first["boxes"])
            rows["two"].append(roles > 1)

        ep_seed = plan.episode_seed(k, 0)
        run_episode(env, ExpertAgent(noise=noise, seed=ep_seed), ep_seed, on_step=keep)
    for env in envs.values():
        env.close()
    arrays = {k: np.asarray(v) for k, v in rows.items()}
    path = Path(root) / f"shard-{shard:04d}.npz"
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)
    return {"shard": shard, "frames": len(arrays["rgb"])}


def render(root: str | Path, episodes: int, workers: int = 2, seed: int = 0, every: int = 2, noise: float = 0.01,
           progress: bool = True, shard_size: int = SHARD) -> int:
    """Render the shards of ``root`` that are missing; returns how many frames the folder holds."""
    from tqdm import tqdm

    from openmoo.parallel import each

    if episodes % shard_size or episodes < shard_size * (HELD_OUT_SHARDS + 1):
        raise PretrainError(f"--episodes must be a multiple of {shard_size} (episodes per render shard) and at least "
                            f"{shard_size * (HELD_OUT_SHARDS + 1)} (a training and a held-out shard), got {episodes}")
    root = Path(root)
    if root.exists() and not root.is_dir():
        raise PretrainError(f"--renders {root} is a file; give a folder (made if missing)")
    if root.is_dir() and any(root.iterdir()) and not (root / "renders.json").exists():
        raise PretrainError(f"--renders {root} holds other files and no renders.json: it is not a render folder; "
                            "give a new or an existing render folder")
    root.mkdir(parents=True, exist_ok=True)
    from openmoo.sim.env import SIM_VERSION

    header = {"format": "openmoo-renders", "episodes_per_shard": shard_size, "shards": episodes // shard_size, "seed": seed,
              "every": every, "noise": noise, "mix": "paper", "split": "train", "simulator": SIM_VERSION}
    head = root / "renders.json"
    if head.exists():
        old = json.loads(head.read_text())
        if {k: old.get(k) for k in header} != header:
            raise PretrainError(f"{root} holds renders made with other settings ({old}); choose another --renders folder")
    else:
        head.write_text(json.dumps(header, indent=1))
    for stale in root.glob("*.tmp.npz"):
        stale.unlink()
    todo = [s for s in range(header["shards"]) if not (root / f"shard-{s:04d}.npz").exists()]
    jobs = [(str(root), s, shard_size, seed, every, noise) for s in todo]
    bar = tqdm(total=header["shards"], initial=header["shards"] - len(todo), desc="render", unit="shard", disable=not progress)
    for _ in each(render_shard, jobs, workers, initializer=_worker_init, label=lambda job: f"shard {job[1]}"):
        bar.update()
    bar.close()
    return sum(len(np.load(p)["held"]) for p in sorted(root.glob("shard-*.npz")))


def _worker_init() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")  # rendering workers: no thread pools fighting for the cores


def load_renders(root: str | Path, held_out: bool) -> dict[str, np.ndarray]:
    """The training shards (all but the last HELD_OUT_SHARDS) or the held-out ones, concatenated;
    frames whose episode's first frame did not show a masked object (no dot to draw) are left out."""
    root = Path(root)
    shards = sorted(root.glob("shard-*.npz"))
    if len(shards) <= HELD_OUT_SHARDS:
        raise PretrainError(f"{root} holds {len(shards)} render shard(s); pretraining needs more than {HELD_OUT_SHARDS} "
                            "(render them with --episodes)")
    pick = shards[-HELD_OUT_SHARDS:] if held_out else shards[:-HELD_OUT_SHARDS]
    parts = []
    for p in pick:
        r = dict(np.load(p))
        seen = ~np.isnan(r["boxes"]).any(2)  # (N, 2)
        keep = seen[:, 0] & (seen[:, 1] | ~r["two"])
        parts.append(r if keep.all() else {k: v[keep] for k, v in r.items()})
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


# ------------------------------------------------------------------------------ the model
def seg_targets(seg: np.ndarray, two: np.ndarray) -> np.ndarray:
    """(N, H, W) object indices (-1 none) -> (N, SEG_GRID, SEG_GRID) classes: 0 background, 1 object 0,
    2 object 1 where the skill marks a second object, 3 any other object (each cell's centre pixel)."""
    n, h, _ = seg.shape
    step = h // SEG_GRID
    s = seg[:, step // 2 :: step, step // 2 :: step].astype(np.int64)
    out = np.where(s < 0, 0, 3)
    out[s == 0] = 1
    out[(s == 1) & two[:, None, None]] = 2
    return out


class EncoderPretrainer(nn.Module):
    """A policy's encoder with the pretraining heads on its last feature map."""

    def __init__(self, policy):
        super().__init__()
        self.policy = policy
        c = policy.config.vision_channels + (2 if policy.config.feature_coords else 0)
        self.seg = nn.Conv2d(c, SEG_CLASSES * 16, 1)  # each cell predicts its own 4 x 4 block of the grid (pixel shuffle)
        self.state = nn.Sequential(nn.Linear(3 * c, 256), nn.SiLU(), nn.Linear(256, 3 + 3 + 3 + 1))

    def features(self, rgb: torch.Tensor, mask: torch.Tensor, box: torch.Tensor) -> tuple[torch.Tensor, dict]:
        from openmoo.policy.blocks import coord_channels
        from openmoo.text import DIM as LANG_DIM

        p = self.policy
        prep = p.mask_inputs(mask, box)
        x, _ = p._image_input(rgb, prep)
        feats = p.encoder(x, torch.zeros(len(rgb), LANG_DIM, device=rgb.device))  # no language: FiLM applies its biases alone
        if p.config.feature_coords:
            n, _, h, w = feats.shape
            feats = torch.cat([feats, coord_channels(n, h, w, feats.device, feats.dtype)], 1)
        return feats, prep

    def forward(self, batch: dict) -> dict:
        from openmoo.policy.base import gripper_readout, mask_readout

        feats, prep = self.features(batch["rgb"], batch["mask"], batch["box"])
        n, _, h, w = feats.shape
        seg = F.pixel_shuffle(self.seg(feats), 4)  # (N, SEG_CLASSES, 4h, 4w)
        if seg.shape[-1] != SEG_GRID:
            seg = F.interpolate(seg, size=(SEG_GRID, SEG_GRID), mode="bilinear", align_corners=False)
        c = feats.shape[1]
        dot = mask_readout(prep["mask"], feats, prep["dots"])[:, 0, :c]  # the features at the first dot
        at = gripper_readout(batch["proprio"], None, feats, self.policy.config.image_size, dots=prep["dots"])[:, :c]  # ... at the gripper
        out = self.state(torch.cat([feats.mean((2, 3)), dot, at], 1))
        pos, up, held = out[:, :6].reshape(n, 2, 3), F.normalize(out[:, 6:9], dim=1), out[:, 9]
        losses = {
            "seg": F.cross_entropy(seg, batch["seg"]),
            "pos": (F.smooth_l1_loss(pos, batch["pos"], reduction="none").mean(2) * batch["pos_valid"]).sum()
                   / batch["pos_valid"].sum().clamp(min=1),
            "up": (1 - (up * batch["up"]).sum(1)).mean(),
            "held": F.binary_cross_entropy_with_logits(held, batch["held"]),
        }
        losses["loss"] = sum(losses.values())
        return losses | {"seg_pred": seg.argmax(1), "pos_pred": pos, "up_pred": up, "held_pred": held > 0}


def make_batch(r: dict, idx: np.ndarray, image_size: int, device: str = "cpu") -> dict:
    """Rows ``idx`` of the renders as a batch: the first frame's boxes become the mask (as in training)."""
    from openmoo.mask import VALUES, box_sizes, render_mask

    camera = r["rgb"].shape[1]  # the boxes are in the renders' pixels
    mask = np.zeros((len(idx), image_size, image_size), np.float32)
    sizes = np.zeros((len(idx), len(VALUES), 2), np.float32)
    for j, (bb, two) in enumerate(zip(r["boxes"][idx], r["two"][idx])):
        boxes = list(bb[: 2 if two else 1])  # load_renders kept only frames whose masked objects have boxes
        mask[j] = render_mask(boxes, image_size, camera)
        sizes[j] = box_sizes(boxes, camera)
    pos = r["pos"][idx]
    valid = ~np.isnan(pos).any(2)
    return {k: torch.as_tensor(v).to(device) for k, v in {
        "rgb": r["rgb"][idx], "mask": mask, "box": sizes, "proprio": r["proprio"][idx].astype(np.float32),
        "seg": seg_targets(r["seg"][idx], r["two"][idx]), "pos": np.nan_to_num(pos) * 10.0, "pos_valid": valid.astype(np.float32),
        "up": r["up"][idx], "held": r["held"][idx].astype(np.float32)}.items()}


@torch.no_grad()
def measure(model: EncoderPretrainer, r: dict, batch_size: int = 128) -> dict[str, float]:
    """Held-out figures: IoU of the first masked object's cells, position error (cm), the angle of
    object 0's top direction (degrees), held accuracy."""
    model.eval()
    inter = union = 0
    pos_err, ang, held_ok, n_pos = 0.0, 0.0, 0, 0
    n = len(r["held"])
    for s in range(0, n, batch_size):
        idx = np.arange(s, min(n, s + batch_size))
        b = make_batch(r, idx, model.policy.config.image_size)
        o = model(b)
        p1, t1 = o["seg_pred"] == 1, b["seg"] == 1
        inter += int((p1 & t1).sum())
        union += int((p1 | t1).sum())
        d = (o["pos_pred"] - b["pos"]).norm(dim=2) * 10 * b["pos_valid"]  # cm
        pos_err += float(d.sum())
        n_pos += int(b["pos_valid"].sum())
        ang += float(torch.rad2deg(torch.arccos((o["up_pred"] * b["up"]).sum(1).clamp(-1, 1))).sum())
        held_ok += int((o["held_pred"] == (b["held"] > 0.5)).sum())
    model.train()
    return {"seg_iou": inter / max(union, 1), "pos_cm": pos_err / max(n_pos, 1), "up_deg": ang / n, "held_acc": held_ok / n}


# ------------------------------------------------------------------------------ training
COLUMNS = ["step", "loss", "seg", "pos", "up", "held", "lr", "elapsed_s", "val_seg_iou", "val_pos_cm", "val_up_deg", "val_held_acc"]


def pretrain(args: argparse.Namespace) -> Path:
    from safetensors.torch import save_file

    from openmoo.checkpoint import finish, member, write_folder
    from openmoo.policy import ENCODER_CONFIG, ENCODER_FORMAT, ENCODER_WEIGHTS, make_policy, preset
    from openmoo.train import MetricsLog, lr_at

    if args.threads:
        torch.set_num_threads(args.threads)
    out, renders = Path(args.out), Path(args.renders)
    cfg = preset(args.preset, args.policy)
    settings = {"config": cfg.to_dict(), "renders": str(renders.resolve()), "steps_total": args.steps, "batch": args.batch,
                "lr": args.lr, "seed": args.seed}
    if out.exists() and not out.is_dir():
        raise PretrainError(f"--out {out} is a file; give a folder")
    if out.is_dir():
        finish(out)  # a save killed after it committed is completed, one killed before is discarded
    st = None
    if member(out, STATE).exists():  # checked before rendering, which can take long
        if not args.resume:
            raise PretrainError(f"{out} already holds a pretraining run: add --resume to continue it, or choose another --out")
        st = torch.load(member(out, STATE), weights_only=False)
        wrong = [k for k in settings if st.get(k) != settings[k]]
        if wrong:
            raise PretrainError(f"{out} was pretrained with other {', '.join(wrong)} ({', '.join(f'{k}={st.get(k)!r}' for k in wrong)}); "
                                "--resume continues it as it was made: leave those flags as they were, or choose another --out")
    frames = render(renders, args.episodes, args.workers, args.seed, args.every, shard_size=getattr(args, "shard_size", SHARD))
    torch.manual_seed(args.seed)
    policy = make_policy(cfg)
    model = EncoderPretrainer(policy)
    # FiLM reads no language here, so its language weights get no gradient and stay zero; its biases
    # (the language-free part of each FiLM layer) are trained with the rest of the encoder
    params = [p for n, p in model.named_parameters() if n.startswith(("policy.encoder.", "seg.", "state."))]
    opt = torch.optim.AdamW(params, lr=args.lr, weight_decay=0.01)
    rng = np.random.default_rng([args.seed, 0])  # the order of training frames, saved with the run
    step, seconds = 0, 0.0
    if st is not None:
        model.load_state_dict(st["model"])
        opt.load_state_dict(st["optimizer"])
        rng.bit_generator.state = st["rng"]
        step, seconds = st["step"], st["seconds"]
    train = load_renders(renders, held_out=False)
    val = load_renders(renders, held_out=True)
    print(f"renders: {frames} frames, {len(train['held'])} for training, {len(val['held'])} held out", file=sys.stderr)
    log = MetricsLog(out / "metrics.csv", COLUMNS, resumed_step=step)  # rows after the last save are dropped

    def save() -> None:
        enc = {k: v.detach().cpu().contiguous() for k, v in policy.encoder.state_dict().items()}
        meta = {"format": ENCODER_FORMAT, "config": cfg.to_dict(), "renders": str(renders), "frames": frames,
                "steps": step, "batch": args.batch, "lr": args.lr, "train_seconds": round(seconds, 1),
                "command": "moo pretrain-encoder " + " ".join(sys.argv[2:] if sys.argv[1:2] == ["pretrain-encoder"] else sys.argv[1:]),
                "validation": last_val}
        state = {"model": model.state_dict(), "optimizer": opt.state_dict(), "step": step, "seconds": seconds,
                 "rng": rng.bit_generator.state, **settings}
        write_folder(out, {ENCODER_WEIGHTS: lambda p: save_file(enc, str(p)),
                           ENCODER_CONFIG: lambda p: p.write_text(json.dumps(meta, indent=1)),
                           STATE: lambda p: torch.save(state, p)})

    from tqdm import tqdm

    last_val: dict = {}
    bar = tqdm(total=args.steps, initial=step, desc="pretrain", unit="step")
    t0 = time.perf_counter() - seconds
    model.train()
    while step < args.steps:
        idx = rng.integers(0, len(train["held"]), args.batch)
        for g in opt.param_groups:
            g["lr"] = lr_at(step, args.steps, args.lr)
        res = model(make_batch(train, idx, cfg.image_size))
        opt.zero_grad(set_to_none=True)
        res["loss"].backward()
        torch.nn.utils.clip_grad_norm_(params, 1.0)
        opt.step()
        step += 1
        seconds = time.perf_counter() - t0
        bar.update()
        bar.set_postfix(loss=f"{res['loss'].item():.3f}")
        if step % args.log_every == 0 or step % args.save_every == 0 or step == args.steps:
            row = {"step": step, **{k: round(res[k].item(), 5) for k in ("loss", "seg", "pos", "up", "held")},
                   "lr": opt.param_groups[0]["lr"], "elapsed_s": round(seconds, 1)}
            if step % args.save_every == 0 or step == args.steps:
                last_val = {k: round(v, 4) for k, v in measure(model, val).items()}
                row |= {f"val_{k}": v for k, v in last_val.items()}
                bar.write(f"step {step}: held-out object IoU {last_val['seg_iou']:.2f}, position {last_val['pos_cm']:.2f} cm, "
                          f"top direction {last_val['up_deg']:.1f} deg, held {100 * last_val['held_acc']:.1f} %")
                save()
            log.write(row)
    bar.close()
    log.close()
    return out


def add_arguments(p: argparse.ArgumentParser) -> None:
    from openmoo.argtypes import positive_int

    p.add_argument("--renders", required=True, metavar="DIR", help="render folder: made here if missing, completed if partial")
    p.add_argument("--episodes", type=positive_int, default=3000, help=f"expert episodes to render (multiple of {SHARD}; default 3000)")
    p.add_argument("--every", type=positive_int, default=2, help="keep every N-th frame of an episode (default 2)")
    p.add_argument("--workers", type=positive_int, default=2)
    p.add_argument("--policy", default="moo", help="the policy kind the encoder is for (default moo)")
    p.add_argument("--preset", default="moo-cpu", help="the preset the encoder is for (default moo-cpu)")
    p.add_argument("--steps", type=positive_int, default=4000)
    p.add_argument("--batch", type=positive_int, default=64)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--threads", type=int, default=0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--log-every", type=positive_int, default=20)
    p.add_argument("--save-every", type=positive_int, default=250)
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last save")
