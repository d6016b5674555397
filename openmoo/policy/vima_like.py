"""VIMA-like baseline (the paper's modification of VIMA): the mask image becomes prompt tokens,
the current images are state tokens, and the two are joined by cross-attention; language is the
verb template, as for MOO."""

import torch
from torch import nn

from openmoo.instruction import Instruction
from openmoo.policy.base import PolicyConfig, TokenPolicy, mask_readout
from openmoo.policy.blocks import TokenLearner, coord_channels


class VIMALikePolicy(TokenPolicy):
    uses_mask = True
    mask_in_image = False  # the mask is a prompt, not an image channel
    cross_attention = True

    def __init__(self, config: PolicyConfig):
        super().__init__(config)
        d = config.transformer.width
        # prompt encoder: mask + pixel coordinates -> a small conv stack -> P tokens
        self.prompt_encoder = nn.Sequential(
            nn.Conv2d(3, 32, 5, 2, 2), nn.GELU(), nn.Conv2d(32, 64, 3, 2, 1), nn.GELU(), nn.Conv2d(64, d, 3, 2, 1), nn.GELU()
        )
        self.prompt_tokens = TokenLearner(d, config.prompt_tokens)
        self.dot_proj = nn.Linear(3, d) if config.mask_tokens else None  # each dot's x, y, present as a prompt token

    def language_text(self, instruction: Instruction) -> str:
        return instruction.verb

    def memory(self, mask: torch.Tensor | None, lang: torch.Tensor) -> torch.Tensor:
        if mask is None:
            raise ValueError("a vima_like policy needs an object mask")
        n, h, w = mask.shape
        x = torch.cat([self.dilate(mask)[:, None], coord_channels(n, h, w, mask.device, mask.dtype)], 1)
        tokens = self.prompt_tokens(self.prompt_encoder(x))  # (N, P, D)
        if self.dot_proj is not None:
            tokens = torch.cat([tokens, self.dot_proj(mask_readout(mask))], 1)
        return tokens
