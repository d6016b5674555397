"""Policies: MOO and its RT-1 and VIMA-like baselines, one interface, presets as data.

    from openmoo.policy import make_policy, save_policy, load_policy
    policy = make_policy("moo-cpu")                     # or a PolicyConfig
    policy.reset("pick purple eggplant", mask)          # mask: (128, 128) float from openmoo.mask
    policy.reset("pick purple eggplant", mask, box_size=box_sizes(boxes, 128))  # box_tokens / lift_tokens (the shipped MOO):
                                                        # openmoo.mask.box_sizes of the detector's boxes
    action, terminate = policy.act(obs)                 # one control step
    loss = policy(batch)["loss"]                        # behaviour cloning (see openmoo.policy.base)
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from openmoo.policy.base import CHECKPOINT_VERSION, PolicyConfig, TokenPolicy
from openmoo.policy.blocks import TransformerSpec
from openmoo.policy.moo import MOOPolicy
from openmoo.policy.rt1 import RT1Policy
from openmoo.policy.vima_like import VIMALikePolicy

POLICY_CLASSES: dict[str, type[TokenPolicy]] = {"moo": MOOPolicy, "rt1": RT1Policy, "vima_like": VIMALikePolicy}

# The paper's three sizes (2.37M / 10.2M / 111M parameters) and a small default for 2 CPU cores.
PRESETS: dict[str, PolicyConfig] = {
    # the CPU default: the encoder sees 64 x 64 (2x downsampled), 3.3x more frames/s in training than at 128
    "moo-cpu": PolicyConfig(downsample=2),
    # for tests and smoke runs only: trains in seconds, learns little
    "moo-tiny": PolicyConfig(image_size=128, width=0.25, depth=0.2, stages=3, vision_channels=32, tokens=4,
                             transformer=TransformerSpec(width=32, layers=1, heads=2)),
    "moo-2m": PolicyConfig(width=0.5, depth=0.5, stages=7, vision_channels=192, transformer=TransformerSpec(width=160, layers=3, heads=4)),
    "moo-10m": PolicyConfig(width=1.0, depth=1.0, stages=7, vision_channels=512, transformer=TransformerSpec(width=256, layers=6, heads=8)),
    "moo-111m": PolicyConfig(width=1.6, depth=2.2, stages=7, vision_channels=1024, transformer=TransformerSpec(width=768, layers=11, heads=12)),
}


class CheckpointError(ValueError):
    pass


# policies trained here and shipped in the package, one folder each (with a README.md model card)
WEIGHTS = Path(__file__).resolve().parent / "weights"


def shipped_policies() -> list[str]:
    """Names of the policies shipped in this installation (folders under ``weights/``)."""
    return sorted(p.name for p in WEIGHTS.iterdir() if (p / "config.json").exists()) if WEIGHTS.is_dir() else []


def preset(name: str, kind: str | None = None, **overrides) -> PolicyConfig:
    """A preset config, optionally for another policy kind (rt1, vima_like) of the same size."""
    try:
        cfg = PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown policy preset {name!r}; valid: {', '.join(PRESETS)}") from None
    if kind is not None:
        _policy_class(kind)
    return dataclasses.replace(cfg, **({"kind": kind} if kind else {}), **overrides)


def _policy_class(kind: str) -> type[TokenPolicy]:
    try:
        return POLICY_CLASSES[kind]
    except KeyError:
        raise ValueError(f"unknown policy kind {kind!r}; valid: {', '.join(POLICY_CLASSES)}") from None


def register_policy(kind: str, cls: type[TokenPolicy]) -> None:
    """Add a policy kind (a TokenPolicy subclass); presets and the trainer then build it by name."""
    if kind in POLICY_CLASSES:
        raise ValueError(f"policy kind {kind!r} already registered")
    POLICY_CLASSES[kind] = cls


def make_policy(config: PolicyConfig | str, kind: str | None = None) -> TokenPolicy:
    cfg = preset(config, kind) if isinstance(config, str) else config
    return _policy_class(cfg.kind)(cfg)


def save_policy(policy: TokenPolicy, folder: str | Path, extra: dict | None = None,
                more: dict | None = None) -> Path:
    """safetensors weights + config.json (format version, architecture, and whatever ``extra`` says),
    written as one unit (``openmoo.checkpoint.write_folder``); ``more`` adds files {name: write(path)}
    to the same unit (the trainer's optimiser state)."""
    from safetensors.torch import save_file

    from openmoo.checkpoint import CONFIG, WEIGHTS, write_folder

    state = {k: v.detach().cpu().contiguous() for k, v in policy.state_dict().items()}
    meta = {"format_version": CHECKPOINT_VERSION, "config": policy.config.to_dict(), **(extra or {})}
    return write_folder(folder, {WEIGHTS: lambda path: save_file(state, str(path)),
                                 CONFIG: lambda path: path.write_text(json.dumps(meta, indent=1)),
                                 **(more or {})})


def train_seconds(meta: dict) -> float:
    """Wall-clock training time of a checkpoint over every run that led to it (checkpoints written
    before resumed runs were summed carry only ``train_seconds_this_run``)."""
    return float(meta.get("train_seconds", meta.get("train_seconds_this_run", 0.0)))


def load_policy(folder: str | Path, device: str = "cpu") -> TokenPolicy:
    """A policy checkpoint folder (``save_policy``; an ensemble's, ``save_ensemble``, loads as a
    PolicyEnsemble, which acts like a TokenPolicy but does not train)."""
    from openmoo.checkpoint import CONFIG, load_into, read_folder

    folder = Path(folder)
    meta, state = read_folder(folder, CHECKPOINT_VERSION, CheckpointError, "policy checkpoint")
    try:
        cfg = PolicyConfig(**meta["config"])
    except (KeyError, TypeError, ValueError) as e:
        raise CheckpointError(f"{folder / CONFIG}: no architecture this openmoo's PolicyConfig can build ({type(e).__name__}: {e})") from None
    if "members" in meta:  # an ensemble (openmoo.policy.ensemble): one such policy per member
        from openmoo.policy.ensemble import PolicyEnsemble

        if not isinstance(meta["members"], list) or len(meta["members"]) < 2:
            raise CheckpointError(f"{folder / CONFIG}: 'members' must list the ensemble's 2 or more members")
        policy = PolicyEnsemble([make_policy(cfg) for _ in meta["members"]])
    else:
        policy = make_policy(cfg)
    policy.meta = {k: v for k, v in meta.items() if k != "config"}  # how it was trained: command, dataset, detector...
    load_into(policy, state, folder, CheckpointError)
    return policy.to(device).eval()


# a pretrained image encoder (`moo pretrain-encoder`, openmoo.pretrain): its weights and what it was made with
ENCODER_WEIGHTS, ENCODER_CONFIG = "encoder.safetensors", "pretrain.json"
ENCODER_FORMAT = "openmoo-pretrained-encoder"  # pretrain.json's "format"
# the PolicyConfig fields that shape the encoder's weights and input: a pretrained encoder fits a policy
# whose fields all match
ENCODER_FIELDS = ("kind", "image_size", "downsample", "width", "depth", "stages", "max_stride", "vision_channels",
                  "mask_dilation", "feature_coords")


def load_encoder(policy: TokenPolicy, folder: str | Path) -> dict:
    """Put a pretrained encoder (``moo pretrain-encoder --out FOLDER``) into ``policy``; returns what
    its pretrain.json says. Refused, naming the fields that differ, when the architectures do not match."""
    from safetensors.torch import load_file

    from openmoo.checkpoint import member

    folder = Path(folder)
    weights, config = member(folder, ENCODER_WEIGHTS), member(folder, ENCODER_CONFIG)  # read only: a save may be under way
    if not weights.exists() or not config.exists():
        raise CheckpointError(f"{folder}: no pretrained encoder there ({ENCODER_WEIGHTS} and {ENCODER_CONFIG}, written by "
                              "`moo pretrain-encoder --out`)")
    try:
        meta = json.loads(config.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise CheckpointError(f"{config}: unreadable ({e}); pretrain the encoder again") from None
    if not isinstance(meta, dict) or meta.get("format") != ENCODER_FORMAT:
        raise CheckpointError(f"{config}: not a pretrained encoder's record (no format {ENCODER_FORMAT!r})")
    theirs, ours = meta.get("config", {}), policy.config.to_dict()
    wrong = [f"{f} {theirs.get(f)!r} (the policy has {ours[f]!r})" for f in ENCODER_FIELDS if theirs.get(f) != ours[f]]
    if wrong:
        raise CheckpointError(f"{folder}: the encoder was pretrained for another architecture: " + "; ".join(wrong)
                              + ". Pretrain one with the same --preset and --policy")
    policy.encoder.load_state_dict(load_file(str(weights)))
    return meta


def policy_folder(ref: str | Path) -> Path:
    """The weights folder of a shipped policy by name (moo, rt1, vima_like), or ``ref`` itself."""
    return WEIGHTS / str(ref) if str(ref) in shipped_policies() else Path(ref)


# the mask source of a new run that names no --detector, and of a checkpoint that records none (it
# reads no mask, or predates the record): the shipped miniowl's default version
DEFAULT_DETECTOR = "miniowl"


def trained_detector(record: dict) -> str:
    """The detector whose masks a policy trained on, from its training record (``policy.meta`` or
    :func:`policy_record`), else :data:`DEFAULT_DETECTOR`."""
    return record.get("detector") or DEFAULT_DETECTOR


def policy_record(ref: str | Path) -> dict:
    """How a shipped policy or checkpoint folder was trained (its config.json less the architecture:
    command, dataset, detector, ...), read without loading the weights; {} where there is none."""
    from openmoo.checkpoint import CONFIG

    try:
        meta = json.loads((policy_folder(ref) / CONFIG).read_text())
    except (OSError, ValueError):
        return {}
    return {k: v for k, v in meta.items() if k != "config"} if isinstance(meta, dict) else {}


def load_named(ref: str | Path, device: str = "cpu") -> TokenPolicy:
    """A shipped policy by name (moo, rt1, vima_like) or a checkpoint folder."""
    ref = str(ref)
    folder = policy_folder(ref)
    if ref in shipped_policies():
        if not (folder / "model.safetensors").exists():
            raise CheckpointError(f"the shipped {ref} policy is not in this installation ({folder} is missing); train one with `moo train`")
        return load_policy(folder, device)
    if folder.is_dir():
        return load_policy(folder, device)
    raise CheckpointError(f"{ref!r} is neither a shipped policy ({', '.join(shipped_policies())}, or expert where allowed) nor a checkpoint folder")


__all__ = [
    "POLICY_CLASSES",
    "PRESETS",
    "CheckpointError",
    "DEFAULT_DETECTOR",
    "PolicyConfig",
    "TokenPolicy",
    "load_encoder",
    "load_named",
    "load_policy",
    "make_policy",
    "policy_folder",
    "policy_record",
    "preset",
    "register_policy",
    "save_policy",
    "trained_detector",
    "shipped_policies",
    "train_seconds",
]
