"""Behaviour cloning: `moo train`. One plain loop; the same script runs under torchrun (DDP).

    moo train --data data/paper --policy moo --preset moo-cpu --steps 3000 --out runs/moo
    torchrun --nproc_per_node 2 -m openmoo.train --data data/paper --policy moo --steps 3000 --out runs/moo

Masks come from a detector run once on each episode's first frame and cached beside the dataset
(``DIR/detections/<detector>-<version>/<episode>.json``), so the policy trains with the detector's
errors in the loop (default: the shipped miniowl). ``--detector oracle`` uses the simulator's
segmentation instead; episodes whose objects the detector does not find are left out.

Augmentation (``--augment``): a random shift of up to 6 px (the same for every frame of a window and
for its mask) and brightness/contrast jitter of +-15 %.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time
from collections import OrderedDict
from pathlib import Path

import numpy as np
import torch

from openmoo.data.dataset import Dataset, window_indices
from openmoo.instruction import parse
from openmoo.mask import ObjectNotFound, render_mask
from openmoo.policy import load_policy, make_policy, preset, save_policy, train_seconds


# ------------------------------------------------------------------------------ masks
def episode_masks(ds: Dataset, detector: str, size: int) -> list[np.ndarray | None]:
    """One mask per episode from the detector on frame 0, cached on disk; None when not found."""
    from openmoo.detect import detector_tag, first_frame_boxes

    cache_dir = ds.root / "detections" / detector_tag(detector)
    cache_dir.mkdir(parents=True, exist_ok=True)
    out = []
    for i, path in enumerate(ds.paths):
        f = cache_dir / f"{path.stem}.json"
        if f.exists():
            rec = json.loads(f.read_text())
        else:
            ep = ds.episode(i)
            rgb0 = ep.rgb(0)
            boxes = first_frame_boxes(detector, rgb0, ep.meta["target_names"], seg=ep.seg0() if detector == "oracle" else None)
            rec = {"detector": detector_tag(detector), "queries": ep.meta["target_names"], "boxes": boxes, "image_size": int(rgb0.shape[0])}
            tmp = f.with_suffix(f".tmp{os.getpid()}")  # DDP ranks may write the same entry: each its own tmp
            tmp.write_text(json.dumps(rec))
            os.replace(tmp, f)
        try:
            out.append(render_mask(rec["boxes"], size, rec["image_size"]))
        except ObjectNotFound:
            out.append(None)
    return out


# ------------------------------------------------------------------------------ windows
class WindowSource(torch.utils.data.IterableDataset):
    """Endless random training windows: (episode, step) uniform over steps of usable episodes.

    Frames come from the dataset's decoded frame store (``Dataset.frame_store``), labels from
    arrays held in memory, so a window costs an index, not six PNG decodes."""

    def __init__(self, root: str, history: int, masks: list, langs: np.ndarray, seed: int, augment: bool):
        self.root, self.history, self.masks, self.langs = root, history, masks, langs
        self.seed, self.augment = seed, augment

    def __iter__(self):
        from openmoo.policy.tokenizer import ActionTokenizer

        ds = Dataset(self.root)
        frames, offsets = ds.frame_store(progress=False)
        tok = ActionTokenizer()
        labels = {k: np.concatenate([ds.episode(i).array(k) for i in range(len(ds))]) for k in ("proprio", "action", "terminate")}
        labels["action"] = tok.encode(labels["action"])
        labels["terminate"] = labels["terminate"].astype(np.int64)
        info = torch.utils.data.get_worker_info()
        rng = np.random.default_rng([self.seed, info.id if info else 0])
        usable = np.array([i for i in range(len(ds)) if self.masks[i] is not None])
        lengths = np.diff(offsets)[usable].astype(float)
        p = lengths / lengths.sum()
        while True:
            i = int(usable[rng.choice(len(usable), p=p)])
            t = int(rng.integers(offsets[i + 1] - offsets[i]))
            idx, pad = window_indices(t, self.history)
            rows = offsets[i] + idx
            rgb, mask = frames[rows], self.masks[i]
            if self.augment:
                rgb, mask = augment(rgb, mask, rng)
            yield {
                "rgb": torch.from_numpy(np.ascontiguousarray(rgb)),
                "mask": torch.from_numpy(mask),
                "lang": torch.from_numpy(self.langs[i]),
                "proprio": torch.from_numpy(labels["proprio"][rows]),
                "action": torch.from_numpy(labels["action"][rows]),
                "terminate": torch.from_numpy(labels["terminate"][rows]),
                "valid": torch.from_numpy(~pad),
            }


def augment(rgb: np.ndarray, mask: np.ndarray, rng: np.random.Generator, shift: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """The same random shift for all frames and the mask; brightness/contrast jitter."""
    dy, dx = rng.integers(-shift, shift + 1, 2)
    rgb = np.roll(rgb, (dy, dx), axis=(1, 2))
    mask = np.roll(mask, (dy, dx), axis=(0, 1))
    gain, bias = rng.uniform(0.85, 1.15), rng.uniform(-0.08, 0.08) * 255
    rgb = np.clip(rgb.astype(np.float32) * gain + bias, 0, 255).astype(np.uint8)
    return rgb, mask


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

    if args.resume and (out / "config.json").exists():
        policy = load_policy(out, device).train()
    else:
        policy = make_policy(preset(args.preset, args.policy, history=args.history)).to(device)
    cfg = policy.config
    ds = Dataset(args.data)
    if len(ds) == 0:
        raise ValueError(f"{args.data} has no episodes")
    if policy.uses_mask:
        masks = episode_masks(ds, args.detector, cfg.image_size)
        missed = sum(m is None for m in masks)
        if missed == len(masks):
            raise ValueError(f"the {args.detector} detector found the instruction's objects in none of the {len(masks)} episodes")
        if missed and rank == 0:
            print(f"{args.detector}: objects not found in {missed}/{len(masks)} first frames; those episodes are left out", file=sys.stderr)
    else:  # RT-1 reads no mask; the loader still yields one so every policy gets the same batch
        masks = [np.zeros((cfg.image_size, cfg.image_size), np.float32)] * len(ds)
    from openmoo.text import TextEncoder

    texts = [policy.language_text(parse(m["instruction"])) for m in ds.metas]
    langs = TextEncoder.shared().embed(texts)

    model = policy
    if world > 1:
        model = torch.nn.parallel.DistributedDataParallel(policy)
    opt = torch.optim.AdamW(policy.parameters(), lr=args.lr, weight_decay=0.01)
    step = 0
    state_path = out / "train_state.pt"
    if args.resume and state_path.exists():
        st = torch.load(state_path, weights_only=False)
        opt.load_state_dict(st["optimizer"])
        step = st["step"]

    if rank == 0:
        ds.frame_store()  # decode once, before the loader workers start reading it
    if world > 1:
        import torch.distributed as dist

        dist.barrier()
    source = WindowSource(str(ds.root), cfg.history, masks, langs, args.seed + 1000 * rank + step, args.augment)
    loader = torch.utils.data.DataLoader(source, batch_size=args.batch, num_workers=args.loader_workers)
    metrics_path = out / "metrics.csv"
    if rank == 0 and metrics_path.exists() and metrics_path.stat().st_size:  # rows logged after the checkpoint we resume from (or all, when starting over) go
        with open(metrics_path, newline="") as f:
            rows = list(csv.reader(f))
        keep = [r for r in rows[1:] if step and int(r[0]) <= step]
        with open(metrics_path, "w", newline="") as f:
            csv.writer(f).writerows(rows[:1] + keep)
    writer = _tensorboard(out) if rank == 0 else None
    out.mkdir(parents=True, exist_ok=True)
    new_file = not metrics_path.exists()
    csv_f = open(metrics_path, "a", newline="") if rank == 0 else None
    log = csv.writer(csv_f) if csv_f else None
    if log and new_file:
        log.writerow(["step", "loss", "action_loss", "terminate_loss", "token_accuracy", "lr", "samples_per_s", "elapsed_s"])

    from tqdm import tqdm

    bar = tqdm(total=args.steps, initial=step, desc="train", unit="step", disable=rank != 0)
    t0 = time.perf_counter()
    seen = 0
    it = iter(loader)
    policy.train()
    while step < args.steps:
        batch = {k: v.to(device) for k, v in next(it).items()}
        for g in opt.param_groups:
            g["lr"] = lr_at(step, args.steps, args.lr)
        if not policy.uses_mask:
            batch.pop("mask")
        with torch.autocast(device_type=device, dtype=torch.bfloat16, enabled=args.bf16):
            res = model(batch, label_sigma=args.label_sigma)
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
            if step % args.log_every == 0 or step == args.steps:
                row = [step, *(round(res[k].item(), 5) for k in ("loss", "action_loss", "terminate_loss", "token_accuracy")),
                       opt.param_groups[0]["lr"], round(rate, 1), round(time.perf_counter() - t0, 1)]
                log.writerow(row)
                csv_f.flush()
                if writer:
                    for k in ("loss", "token_accuracy"):
                        writer.add_scalar(k, res[k].item(), step)
            if step % args.save_every == 0 or step == args.steps:
                _save(policy, opt, step, out, args, ds, time.perf_counter() - t0)
            if args.keep_every and step % args.keep_every == 0:  # for learning curves (moo learning-curve)
                save_policy(policy, out / "checkpoints" / f"step-{step}", _meta(policy, step, args, ds, time.perf_counter() - t0))
    bar.close()
    if csv_f:
        csv_f.close()
    if world > 1:
        import torch.distributed as dist

        dist.destroy_process_group()
    return out


def _meta(policy, step: int, args, ds: Dataset, seconds: float) -> dict:
    """What a checkpoint's config.json says about how it was made."""
    return {
        "command": args.recorded_command or _command_line(),
        "dataset": str(ds.root),
        "dataset_episodes": len(ds),
        "detector": args.detector if policy.uses_mask else None,
        "steps": step,
        "batch": args.batch,
        "label_sigma": args.label_sigma,
        "augment": args.augment,
        "train_seconds_this_run": round(seconds, 1),
        # wall-clock training time over every run that led here (--resume adds to the checkpoint's)
        "train_seconds": round(_prior_seconds(policy) + seconds, 1),
    }


def _prior_seconds(policy) -> float:
    return train_seconds(getattr(policy, "meta", {}))  # meta is set when the policy was loaded from a checkpoint (--resume)


def _save(policy, opt, step: int, out: Path, args, ds: Dataset, seconds: float) -> None:
    save_policy(policy, out, _meta(policy, step, args, ds, seconds))
    tmp = out / "train_state.tmp"
    torch.save({"optimizer": opt.state_dict(), "step": step}, tmp)
    os.replace(tmp, out / "train_state.pt")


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
    p.add_argument("--data", required=True, metavar="DIR")
    p.add_argument("--policy", default="moo", choices=["moo", "rt1", "vima_like"])
    p.add_argument("--preset", default="moo-cpu", help="size preset: moo-cpu, moo-2m, moo-10m, moo-111m")
    p.add_argument("--history", type=int, default=6)
    p.add_argument("--detector", default="miniowl", help="masks from this detector on each first frame (miniowl, oracle, owlvit)")
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--batch", type=int, default=32)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--augment", action="store_true")
    p.add_argument("--label-sigma", type=float, default=2.0, help="Gaussian soft action labels, in bins (0: one-hot cross-entropy)")
    p.add_argument("--bf16", action="store_true", help="bfloat16 autocast")
    p.add_argument("--threads", type=int, default=0, help="torch intra-op threads (0: torch's default)")
    p.add_argument("--loader-workers", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--resume", action="store_true")
    p.add_argument("--cpu", action="store_true", help="train on the CPU even if a GPU is present")
    p.add_argument("--log-every", type=int, default=10)
    p.add_argument("--save-every", type=int, default=500)
    p.add_argument("--keep-every", type=int, default=0, help="also keep a copy every N steps under OUT/checkpoints/step-N")
    p.add_argument("--recorded-command", default=None, help=argparse.SUPPRESS)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="moo train", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(p)
    train(p.parse_args(argv))
    return 0


if __name__ == "__main__":
    sys.exit(main())
