"""Several trained policies of one architecture acting as one.

At every control step each member encodes the frame and scores the action bins and the terminate
token; the ensemble averages the members' probabilities and acts on the average (each action
dimension's most probable bin, terminate if its averaged probability is over one half). Members
trained from different seeds err in different places, so their average errs less often: the
usual cure for the spread between training runs of one recipe.

    from openmoo.policy import load_policy
    from openmoo.policy.ensemble import PolicyEnsemble, save_ensemble
    save_ensemble([load_policy("runs/a"), load_policy("runs/b")], "runs/a+b")   # or: moo ensemble
    policy = load_policy("runs/a+b")                  # a PolicyEnsemble; reset / act as any policy

An ensemble is saved as one weights folder (``model.safetensors`` holds ``members.<i>.<name>``;
``config.json`` the shared architecture under ``config`` and each member's training record under
``members``), so evaluation, its weights digest and the model card treat it as one policy.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch import nn

from openmoo.instruction import Instruction, parse
from openmoo.policy.base import TokenPolicy

# a member's training record copied to the ensemble's own meta when every member has the same value
SHARED_META = ("dataset", "detector", "steps", "command")


class PolicyEnsemble(nn.Module):
    """Members (TokenPolicy, identical configs) whose per-step probabilities are averaged."""

    def __init__(self, members: list[TokenPolicy]):
        super().__init__()
        if len(members) < 2:
            raise ValueError(f"an ensemble needs at least 2 policies, got {len(members)}")
        first = members[0].config.to_dict()
        for i, m in enumerate(members[1:], 1):
            other = m.config.to_dict()
            if other != first:
                diff = sorted(k for k in first if first[k] != other.get(k))
                raise ValueError(f"ensemble member {i} has another architecture than member 0 (differs in {', '.join(diff)}); "
                                 "ensemble policies trained with the same preset and options")
        self.members = nn.ModuleList(members)
        self.meta: dict = {}

    # the interface evaluation, the episode runner and the web app use
    @property
    def config(self):
        return self.members[0].config

    @property
    def uses_mask(self) -> bool:
        return self.members[0].uses_mask

    @property
    def reads_boxes(self) -> bool:
        return any(m.reads_boxes for m in self.members)

    def language_text(self, instruction: Instruction) -> str:
        return self.members[0].language_text(instruction)

    def num_parameters(self) -> int:
        return sum(m.num_parameters() for m in self.members)

    @torch.no_grad()
    def reset(self, instruction: Instruction | str, mask: np.ndarray | None = None, lang: np.ndarray | None = None,
              box_size: np.ndarray | None = None) -> None:
        ins = parse(instruction) if isinstance(instruction, str) else instruction
        if lang is None and (mask is not None or not self.uses_mask):  # embed once for every member
            from openmoo.text import TextEncoder

            lang = TextEncoder.shared().embed([self.language_text(ins)])[0]
        for m in self.members:
            m.reset(ins, mask, lang, box_size)

    @torch.no_grad()
    def step_logits(self, obs: dict) -> tuple[torch.Tensor, torch.Tensor]:
        """Log of the members' averaged probabilities: action (chunk, 7, bins), terminate (2,)."""
        a, t = zip(*(m.step_logits(obs) for m in self.members))
        return (torch.stack([x.float().softmax(-1) for x in a]).mean(0).log(),
                torch.stack([x.float().softmax(-1) for x in t]).mean(0).log())

    @torch.no_grad()
    def act(self, obs: dict) -> tuple[np.ndarray, bool]:
        # member 0 decodes (and temporally ensembles chunks): its chunk history holds the ensemble's choices
        return self.members[0].decide(*self.step_logits(obs))


def save_ensemble(members: list[TokenPolicy], folder: str | Path, sources: list[str] | None = None, extra: dict | None = None) -> Path:
    """Write ``members`` as one ensemble weights folder (see the module doc); ``sources`` names
    where each member came from (recorded in ``config.json``)."""
    from openmoo.policy import save_policy

    ens = PolicyEnsemble(members)
    records = []
    for i, m in enumerate(members):
        rec = {k: v for k, v in getattr(m, "meta", {}).items() if k not in ("members", "format_version")}
        if sources:
            rec["source"] = str(sources[i])
        records.append(rec)
    from openmoo.policy import train_seconds

    shared = {k: records[0][k] for k in SHARED_META if k in records[0] and all(r.get(k) == records[0][k] for r in records)}
    spent = sum(train_seconds(r) for r in records)  # the ensemble's training time is its members' together
    return save_policy(ens, folder, extra={**shared, "train_seconds": spent, "members": records, **(extra or {})})


__all__ = ["PolicyEnsemble", "save_ensemble"]
