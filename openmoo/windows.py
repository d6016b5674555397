"""What behaviour cloning reads from a dataset: masks from the detector, training windows, and the
teacher-forced validation on held-out episodes.

    masks = episode_masks(ds, "miniowl", size=128)         # one mask per episode, None if not found
    val = ValidationSet("data/val", policy, "miniowl")      # every step of every usable episode
    metrics = val.measure(policy)                           # {"trans_cm": ..., "pick/trans_cm": ..., ...}

Validation is teacher-forced: the policy sees the expert's own frames and is compared with the
expert's label at every step of episodes it never trained on. Per skill and over all steps:

    trans_cm     mean |predicted - labelled| translation per step, centimetres
    trans_rel    that error relative to the labels' mean translation (0 exact, 1 as far off as the move)
    rot_deg      mean rotation error per step, degrees
    grip_acc     share of steps whose jaw command (open / closed) matches the label's
    term_acc     share of steps whose terminate token matches the label's
    term_recall  share of the labels' terminate steps the policy also ends on
    yaw_turn_acc share of the steps whose label turns the wrist (yaw) by more than 2 degrees on which
                 the policy turns it the same way
    goal_cm      (policies with the auxiliary goal head) mean distance between its predicted and the
                 labelled goal (goal_targets), centimetres
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import torch

from openmoo.data.dataset import Dataset, window_indices
from openmoo.instruction import parse
from openmoo.mask import NO_MASK, VALUES, ObjectNotFound, box_sizes, render_mask

METRICS = ("trans_cm", "trans_rel", "rot_deg", "grip_acc", "term_acc", "term_recall", "yaw_turn_acc")
YAW_TURN_MIN = np.radians(2.0)  # yaw_turn_acc counts the steps whose label turns the wrist by more than this


# ------------------------------------------------------------------------------ masks
def episode_masks(ds: Dataset, detector: str, size: int) -> list[np.ndarray | None]:
    """One mask per episode from the detector on frame 0, cached on disk; None when not found.

    A cached entry is used only if it was made from this very file (its ``episode`` key is the
    episode file's content fingerprint) with these queries; otherwise the detector runs again."""
    return episode_groundings(ds, detector, size)[0]


def episode_groundings(ds: Dataset, detector: str, size: int, progress: bool = True) -> tuple[list[np.ndarray | None], list[np.ndarray]]:
    """:func:`episode_masks` and, from the same detections, each episode's box sizes
    (:func:`openmoo.mask.box_sizes`, (2, 2); zeros where the mask is None). ``progress`` shows a bar
    over the episodes the detector has to run on (none when every one is cached)."""
    from tqdm import tqdm

    from openmoo.detect import detector_tag, first_frame_boxes

    tag = detector_tag(detector)
    cache_dir = ds.root / "detections" / tag
    cache_dir.mkdir(parents=True, exist_ok=True)
    recs = []
    for i, path in enumerate(ds.paths):
        rec, ep = _cached(cache_dir / f"{path.stem}.json"), ds.episode(i)
        fresh = rec is not None and rec.get("episode") == ep.fingerprint and rec.get("queries") == ep.meta["target_names"]
        recs.append(rec if fresh else None)
    todo = [i for i, rec in enumerate(recs) if rec is None]
    for i in tqdm(todo, desc=f"masks {tag} ({ds.root.name})", unit="ep", disable=not progress or not todo, mininterval=2):
        ep, f = ds.episode(i), cache_dir / f"{ds.paths[i].stem}.json"
        rgb0 = ep.rgb(0)
        boxes = first_frame_boxes(detector, rgb0, ep.meta["target_names"], seg=ep.seg0() if detector == "oracle" else None)
        recs[i] = {"detector": tag, "episode": ep.fingerprint, "queries": ep.meta["target_names"], "boxes": boxes,
                   "image_size": int(rgb0.shape[0])}
        tmp = f.with_suffix(f".tmp{os.getpid()}")  # DDP ranks may write the same entry: each its own tmp
        tmp.write_text(json.dumps(recs[i]))
        os.replace(tmp, f)
    out, sizes = [], []
    for rec in recs:
        try:
            out.append(render_mask(rec["boxes"], size, rec["image_size"]))
            sizes.append(box_sizes(rec["boxes"], rec["image_size"]))
        except ObjectNotFound:
            out.append(None)
            sizes.append(np.zeros((len(VALUES), 2), np.float32))
    return out, sizes


def _cached(f: Path) -> dict | None:
    try:
        rec = json.loads(f.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None  # absent or damaged: detect again
    return rec if isinstance(rec, dict) and {"boxes", "image_size"} <= rec.keys() else None


def dataset_masks(ds: Dataset, policy, detector: str) -> list[np.ndarray | None]:
    """The masks a policy trains on: the detector's for policies that read one; zeros for RT-1 (the
    loader still yields a mask so every policy gets the same batch) and for ``detector="none"``."""
    return dataset_groundings(ds, policy, detector)[0]


def dataset_groundings(ds: Dataset, policy, detector: str, progress: bool = True) -> tuple[list[np.ndarray | None], list[np.ndarray]]:
    """:func:`dataset_masks` and the box sizes that go with them (zeros where there is no detection)."""
    size = policy.config.image_size
    if policy.uses_mask and detector != NO_MASK:
        return episode_groundings(ds, detector, size, progress)
    return [np.zeros((size, size), np.float32)] * len(ds), [np.zeros((len(VALUES), 2), np.float32)] * len(ds)


def dataset_langs(ds: Dataset, policy) -> np.ndarray:
    """(episodes, 384) embeddings of what each episode's instruction tells this policy."""
    from openmoo.text import TextEncoder

    return TextEncoder.shared().embed([policy.language_text(parse(m["instruction"])) for m in ds.metas])


def episode_labels(ds: Dataset) -> dict[str, np.ndarray]:
    """Every step's proprio, action (float), terminate and goal (goal_targets), concatenated in
    frame-store order."""
    labels = {k: np.concatenate([ds.episode(i).array(k) for i in range(len(ds))]) for k in ("proprio", "action", "terminate")}
    lengths = [ds.episode(i).steps for i in range(len(ds))]
    labels["goal"] = goal_targets(labels["proprio"], labels["action"], np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64))
    return labels


def goal_targets(proprio: np.ndarray, action: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """The auxiliary goal of every step (``PolicyConfig.aux_goal``): where the hand is at the next
    step whose jaw command (open / closed) differs from this step's (the grasp before a grasp, the
    release while carrying), or at the episode's last step after its last change, minus where it
    is now. proprio (N, 8), action (N, 7) float, offsets (episodes + 1,) -> (N, 3) float32, metres."""
    n = len(proprio)
    steps = np.arange(n)
    closed = action[:, 6] > 0.5
    last = np.zeros(n, bool)
    last[np.asarray(offsets[1:]) - 1] = True  # each episode's last step
    change = np.zeros(n, bool)
    change[1:] = closed[1:] != closed[:-1]
    change[np.asarray(offsets[:-1])] = False  # an episode's first step changes nothing
    # the first change or episode end at or after each step; an episode's own last step bounds it
    after = np.minimum.accumulate(np.where(change | last, steps, n)[::-1])[::-1]
    target = np.where(last, steps, np.append(after[1:], n - 1))
    return (proprio[target, :3] - proprio[:, :3]).astype(np.float32)


# ------------------------------------------------------------------------------ training windows
class WindowSource(torch.utils.data.IterableDataset):
    """Endless random training windows over one or more datasets (e.g. demonstrations and DAgger
    rounds): a dataset by ``shares`` (default: in proportion to its steps), then (episode, step)
    uniform over the steps of its usable episodes.

    Frames come from each dataset's decoded frame store (``Dataset.frame_store``), labels from
    arrays held in memory, so a window costs an index, not six PNG decodes. ``masks`` and ``langs``
    are per episode, the datasets' episodes in order. With ``chunk`` K > 1 every frame's label is
    its own action and the K - 1 after it, (T, K, 7), with ``action_valid`` (T, K) False past the
    episode's end.

    ``failed_steps`` N cuts the tails of failed DAgger rollouts: an episode whose meta says the
    policy failed (``policy_success`` False) gives windows from its first N steps only, and weighs
    by those steps. Demonstrations and successful rollouts are read whole.

    ``weights`` (per episode, the datasets' episodes in order; e.g. ``--tall-weight``) multiply
    each episode's chance within its dataset: an episode of weight 3 gives three times the windows
    per step. The shares between datasets stay by their unweighted steps."""

    def __init__(self, roots: list[str], history: int, masks: list, langs: np.ndarray, seed: int, augment: bool,
                 shares: list[float] | None = None, chunk: int = 1, failed_steps: int | None = None,
                 box_sizes: list | None = None, weights: np.ndarray | None = None, colour_jitter: float = 0.0):
        self.roots = [roots] if isinstance(roots, str) else list(roots)
        self.history, self.masks, self.langs = history, masks, langs
        self.box_sizes = box_sizes  # per episode (2, 2), for a policy with box_tokens (None: not in the batch)
        self.seed, self.augment, self.shares, self.chunk = seed, augment, shares, chunk
        self.failed_steps = failed_steps
        if not 0 <= colour_jitter < 1:
            raise ValueError(f"WindowSource colour_jitter must be in [0, 1), got {colour_jitter}")
        self.colour_jitter = colour_jitter
        if weights is not None:
            weights = np.asarray(weights, dtype=float)
            if weights.shape != (len(masks),):
                raise ValueError(f"WindowSource weights: one per episode ({len(masks)}), got shape {weights.shape}")
            if not np.all(np.isfinite(weights) & (weights > 0)):
                raise ValueError(f"WindowSource weights must be finite and above 0, got {weights[~(np.isfinite(weights) & (weights > 0))][:5]}")
        self.weights = weights

    def __iter__(self):
        from openmoo.policy.tokenizer import ActionTokenizer

        tok = ActionTokenizer()
        sets, first = [], 0  # per dataset: frames, offsets, labels, usable episodes (global index), p over them
        for root in self.roots:
            ds = Dataset(root)
            frames, offsets = ds.frame_store(progress=False)
            labels = episode_labels(ds)
            labels["action"] = tok.encode(labels["action"])
            labels["terminate"] = labels["terminate"].astype(np.int64)
            usable = np.array([i for i in range(len(ds)) if self.masks[first + i] is not None], dtype=np.int64)
            lengths = np.diff(offsets)[usable].astype(float) if len(usable) else np.zeros(0)
            if self.failed_steps is not None and len(usable):
                failed = np.array([ds.metas[i].get("policy_success") is False for i in usable])
                lengths = np.where(failed, np.minimum(lengths, self.failed_steps), lengths)
            chance = lengths / lengths.sum() if len(usable) else lengths  # per usable episode
            if self.weights is not None and len(usable):
                chance = lengths * self.weights[first + usable]
                chance /= chance.sum()
            sets.append((frames, offsets, labels, usable, first, lengths, chance))
            first += len(ds)
        steps = np.array([s[5].sum() for s in sets])
        share = np.asarray(self.shares if self.shares else steps, dtype=float) * (steps > 0)
        share /= share.sum()
        info = torch.utils.data.get_worker_info()
        rng = np.random.default_rng([self.seed, info.id if info else 0])
        jitter_rng = np.random.default_rng([self.seed, info.id if info else 0, 1])  # its own stream: the same windows either way
        while True:
            frames, offsets, labels, usable, first, lengths, chance = sets[int(rng.choice(len(sets), p=share))]
            j = int(rng.choice(len(usable), p=chance))
            i = int(usable[j])
            t = int(rng.integers(int(lengths[j])))  # the episode's steps, or a failed rollout's first failed_steps
            idx, pad = window_indices(t, self.history)
            rows = offsets[i] + idx
            rgb, mask = frames[rows], self.masks[first + i]
            if self.augment:
                rgb, mask = augment(rgb, mask, rng)
            if self.colour_jitter > 0:
                rgb = colour_jitter(rgb, jitter_rng, self.colour_jitter)
            item = {
                "rgb": torch.from_numpy(np.ascontiguousarray(rgb)),
                "mask": torch.from_numpy(mask),
                "lang": torch.from_numpy(self.langs[first + i]),
                "proprio": torch.from_numpy(labels["proprio"][rows]),
                "terminate": torch.from_numpy(labels["terminate"][rows]),
                "goal": torch.from_numpy(labels["goal"][rows]),
                "valid": torch.from_numpy(~pad),
            }
            if self.box_sizes is not None:  # a box's size does not move with the augmentation's shift
                item["box_size"] = torch.from_numpy(self.box_sizes[first + i])
            if self.chunk > 1:
                ahead = idx[:, None] + np.arange(self.chunk)  # (T, K) steps of this episode
                length = int(offsets[i + 1] - offsets[i])
                item["action"] = torch.from_numpy(labels["action"][offsets[i] + np.minimum(ahead, length - 1)])
                item["action_valid"] = torch.from_numpy((ahead < length) & ~pad[:, None])
            else:
                item["action"] = torch.from_numpy(labels["action"][rows])
            yield item


def augment(rgb: np.ndarray, mask: np.ndarray, rng: np.random.Generator, shift: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """The same random shift for all frames and the mask; brightness/contrast jitter."""
    dy, dx = rng.integers(-shift, shift + 1, 2)
    rgb = np.roll(rgb, (dy, dx), axis=(1, 2))
    mask = np.roll(mask, (dy, dx), axis=(0, 1))
    gain, bias = rng.uniform(0.85, 1.15), rng.uniform(-0.08, 0.08) * 255
    rgb = np.clip(rgb.astype(np.float32) * gain + bias, 0, 255).astype(np.uint8)
    return rgb, mask


def colour_jitter(rgb: np.ndarray, rng: np.random.Generator, strength: float) -> np.ndarray:
    """The same random light for every frame of a window: brightness times [1 - s, 1 + s], each
    colour channel times [1 - s/2, 1 + s/2] (a warmer or cooler light), plus an offset of up to
    s/4 of full scale; uint8 in, uint8 out. Nothing moves, so the mask, the boxes and the lifted
    object positions stay true (unlike ``augment``'s shift)."""
    s = strength
    gain = rng.uniform(1 - s, 1 + s) * rng.uniform(1 - s / 2, 1 + s / 2, 3)
    bias = rng.uniform(-s / 4, s / 4) * 255
    return np.clip(rgb.astype(np.float32) * gain.astype(np.float32) + np.float32(bias), 0, 255).astype(np.uint8)


# ------------------------------------------------------------------------------ validation
class ValidationSet:
    """Held-out episodes, every step a window, measured teacher-forced (see the module docstring).

    ``max_windows`` caps the cost: a fixed random subset of steps (seeded) when there are more."""

    def __init__(self, root: str | Path, policy, detector: str, max_windows: int = 8000, seed: int = 0):
        self.ds = ds = Dataset(root)
        if len(ds) == 0:
            raise ValueError(f"validation data {root} has no episodes")
        self.frames, offsets = ds.frame_store(progress=False)
        self.masks, sizes = dataset_groundings(ds, policy, detector)
        self.box_sizes = sizes if getattr(policy, "reads_boxes", False) else None
        self.langs = dataset_langs(ds, policy)
        self.labels = episode_labels(ds)
        self.history = policy.config.history
        self.skills = [m["skill"] for m in ds.metas]
        usable = [i for i in range(len(ds)) if self.masks[i] is not None]
        if not usable:
            raise ValueError(f"the {detector} detector found the objects of none of the {len(ds)} validation episodes in {root}")
        self.left_out = len(ds) - len(usable)
        pairs = [(i, t) for i in usable for t in range(int(offsets[i + 1] - offsets[i]))]
        if len(pairs) > max_windows:
            keep = np.sort(np.random.default_rng(seed).choice(len(pairs), max_windows, replace=False))
            pairs = [pairs[k] for k in keep]
        self.pairs, self.offsets = pairs, offsets

    def __len__(self) -> int:
        return len(self.pairs)

    def _batch(self, pairs: list[tuple[int, int]], device) -> dict:
        rows, valid = [], []
        for i, t in pairs:
            idx, pad = window_indices(t, self.history)
            rows.append(self.offsets[i] + idx)
            valid.append(~pad)
        rows = np.stack(rows)
        eps = [i for i, _ in pairs]
        return {
            "rgb": torch.from_numpy(np.ascontiguousarray(self.frames[rows])).to(device),
            "mask": torch.from_numpy(np.stack([self.masks[i] for i in eps])).to(device),
            "lang": torch.from_numpy(self.langs[eps]).to(device),
            "proprio": torch.from_numpy(self.labels["proprio"][rows]).to(device),
            "valid": torch.from_numpy(np.stack(valid)).to(device),
        } | ({"box_size": torch.from_numpy(np.stack([self.box_sizes[i] for i in eps])).to(device)} if self.box_sizes is not None else {})

    @torch.no_grad()
    def measure(self, policy, batch_size: int = 256) -> dict[str, float]:
        """Teacher-forced metrics over all steps (``trans_cm``, ...) and per skill (``pick/trans_cm``, ...)."""
        was_training = policy.training
        policy.eval()
        device = next(policy.parameters()).device
        goal_head = getattr(policy, "goal_head", None)
        pred, term, goal = [], [], []
        for k in range(0, len(self.pairs), batch_size):
            batch = self._batch(self.pairs[k : k + batch_size], device)
            if not policy.uses_mask:
                batch.pop("mask")
            h = policy.window_summary(batch)
            a_logits, t_logits = policy.head(h)
            pred.append(policy.tokenizer.decode(a_logits[:, -1, 0].argmax(-1).cpu().numpy()))  # the step's own action
            term.append(t_logits[:, -1].argmax(-1).cpu().numpy())
            if goal_head is not None:
                goal.append(goal_head(h[:, -1]).float().cpu().numpy() / 100)
        policy.train(was_training)
        rows = np.array([self.offsets[i] + t for i, t in self.pairs])
        skills = [self.skills[i] for i, _ in self.pairs]
        out = step_metrics(np.concatenate(pred), np.concatenate(term), self.labels["action"][rows], self.labels["terminate"][rows], skills)
        if goal:
            err = np.linalg.norm(np.concatenate(goal) - self.labels["goal"][rows], axis=1) * 100
            sk = np.asarray(skills)
            out["goal_cm"] = float(err.mean())
            out |= {f"{s}/goal_cm": float(err[sk == s].mean()) for s in sorted(set(skills))}
        return out


def step_metrics(pred: np.ndarray, pred_term: np.ndarray, label: np.ndarray, label_term: np.ndarray, skills: list[str]) -> dict[str, float]:
    """pred / label (N, 7) float actions, terminate (N,) 0/1, a skill per step -> the metrics above."""
    out: dict[str, float] = {}
    skills = np.asarray(skills)
    trans = np.linalg.norm(pred[:, :3] - label[:, :3], axis=1) * 100
    label_trans = np.linalg.norm(label[:, :3], axis=1) * 100
    rot = np.degrees(np.linalg.norm(pred[:, 3:6] - label[:, 3:6], axis=1))
    grip = (pred[:, 6] > 0.5) == (label[:, 6] > 0.5)
    term_ok = pred_term.astype(bool) == label_term.astype(bool)
    ends = label_term.astype(bool)
    turning = np.abs(label[:, 5]) > YAW_TURN_MIN
    same_turn = np.sign(pred[:, 5]) == np.sign(label[:, 5])
    for name in ["all", *sorted(set(skills.tolist()))]:
        sel = np.ones(len(skills), bool) if name == "all" else skills == name
        prefix = "" if name == "all" else f"{name}/"
        out[prefix + "trans_cm"] = float(trans[sel].mean())
        out[prefix + "trans_rel"] = float(trans[sel].mean() / max(label_trans[sel].mean(), 1e-9))
        out[prefix + "rot_deg"] = float(rot[sel].mean())
        out[prefix + "grip_acc"] = float(grip[sel].mean())
        out[prefix + "term_acc"] = float(term_ok[sel].mean())
        out[prefix + "term_recall"] = float(pred_term[sel & ends].astype(bool).mean()) if (sel & ends).any() else float("nan")
        out[prefix + "yaw_turn_acc"] = float(same_turn[sel & turning].mean()) if (sel & turning).any() else float("nan")
    return out
