"""Vision and sequence blocks written for openmoo (no torchvision/timm): FiLM-conditioned
EfficientNet (MBConv + squeeze-excite), TokenLearner, a block-causal Transformer over frame
tokens, and the discretised action head.

Shapes: B batch, T frames of history, C channels, H x W image, S tokens per frame, D model width,
L language embedding width (384).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

# EfficientNet-B0 stages: (expand ratio, kernel, stride, out channels, repeats)
B0_STAGES = [(1, 3, 1, 16, 1), (6, 3, 2, 24, 2), (6, 5, 2, 40, 2), (6, 3, 2, 80, 3), (6, 5, 1, 112, 3), (6, 5, 2, 192, 4), (6, 3, 1, 320, 1)]


def _round_channels(c: float, divisor: int = 8) -> int:
    return max(divisor, int(c + divisor / 2) // divisor * divisor)


class FiLM(nn.Module):
    """x * (1 + gamma(l)) + beta(l): starts as the identity, so FiLM does not disturb early training."""

    def __init__(self, lang_dim: int, channels: int):
        super().__init__()
        self.proj = nn.Linear(lang_dim, 2 * channels)
        nn.init.zeros_(self.proj.weight)
        nn.init.zeros_(self.proj.bias)

    def forward(self, x: torch.Tensor, lang: torch.Tensor | None = None, gb: tuple | None = None) -> torch.Tensor:
        """x (N, C, H, W), lang (N, L); or ``gb``, this layer's :meth:`params` of the language
        already computed (an episode's instruction does not change)."""
        g, b = self.params(lang) if gb is None else gb
        return x * (1 + g[:, :, None, None]) + b[:, :, None, None]

    def params(self, lang: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """lang (N, L) -> (gamma, beta), each (N, C)."""
        return self.proj(lang).chunk(2, dim=-1)


class SqueezeExcite(nn.Module):
    def __init__(self, channels: int, reduced: int):
        super().__init__()
        self.fc1 = nn.Conv2d(channels, reduced, 1)
        self.fc2 = nn.Conv2d(reduced, channels, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        s = x.mean((2, 3), keepdim=True)
        return x * torch.sigmoid(self.fc2(F.silu(self.fc1(s))))


class MBConv(nn.Module):
    """Inverted residual: 1x1 expand, depthwise kxk, squeeze-excite, 1x1 project (+ skip)."""

    def __init__(self, cin: int, cout: int, expand: int, kernel: int, stride: int, se_ratio: float = 0.25):
        super().__init__()
        mid = cin * expand
        layers: list[nn.Module] = []
        if expand != 1:
            layers += [nn.Conv2d(cin, mid, 1, bias=False), nn.BatchNorm2d(mid), nn.SiLU()]
        layers += [nn.Conv2d(mid, mid, kernel, stride, kernel // 2, groups=mid, bias=False), nn.BatchNorm2d(mid), nn.SiLU()]
        layers += [SqueezeExcite(mid, max(1, int(cin * se_ratio)))]
        layers += [nn.Conv2d(mid, cout, 1, bias=False), nn.BatchNorm2d(cout)]
        self.body = nn.Sequential(*layers)
        self.skip = stride == 1 and cin == cout

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.body(x)
        return x + y if self.skip else y


class FiLMEfficientNet(nn.Module):
    """EfficientNet with FiLM after every MBConv block (RT-1's image encoder).

    in (N, C_in, H, W) float, lang (N, L) -> feature map (N, out_channels, H/stride, W/stride)."""

    def __init__(
        self,
        in_channels: int,
        lang_dim: int,
        width: float = 1.0,
        depth: float = 1.0,
        out_channels: int = 512,
        stages: int = 7,
        max_stride: int = 16,
    ):
        super().__init__()
        stem = _round_channels(32 * width)
        self.stem = nn.Sequential(nn.Conv2d(in_channels, stem, 3, 2, 1, bias=False), nn.BatchNorm2d(stem), nn.SiLU())
        blocks, films = [], []
        cin, total_stride = stem, 2
        for expand, k, s, c, n in B0_STAGES[:stages]:
            cout = _round_channels(c * width)
            for r in range(int(math.ceil(n * depth))):
                stride = s if r == 0 else 1
                if stride == 2 and total_stride >= max_stride:
                    stride = 1  # keep a finer grid for small objects at 128 x 128
                total_stride *= stride
                blocks.append(MBConv(cin, cout, expand, k, stride))
                films.append(FiLM(lang_dim, cout))
                cin = cout
        self.blocks = nn.ModuleList(blocks)
        self.films = nn.ModuleList(films)
        self.head = nn.Sequential(nn.Conv2d(cin, out_channels, 1, bias=False), nn.BatchNorm2d(out_channels), nn.SiLU())
        self.stride = total_stride

    def forward(self, x: torch.Tensor, lang: torch.Tensor, film: list | None = None) -> torch.Tensor:
        """``film``: :meth:`film_params` of ``lang``, when already computed."""
        film = self.film_params(lang) if film is None else film
        x = self.stem(x)
        for block, layer, gb in zip(self.blocks, self.films, film):
            x = layer(block(x), gb=gb)
        return self.head(x)

    def film_params(self, lang: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """Every FiLM layer's (gamma, beta) for lang (N, L)."""
        return [layer.params(lang) for layer in self.films]


class TokenLearner(nn.Module):
    """S learned spatial attention maps pool a feature map into S tokens (RT-1: S = 8).

    (N, C, H, W) -> (N, S, C)."""

    def __init__(self, channels: int, tokens: int = 8, hidden: int = 64):
        super().__init__()
        self.norm = nn.GroupNorm(1, channels)
        self.attn = nn.Sequential(nn.Conv2d(channels, hidden, 1), nn.GELU(), nn.Conv2d(hidden, tokens, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        w = self.attn(self.norm(x)).flatten(2).softmax(-1)  # (N, S, HW)
        return torch.einsum("nsp,ncp->nsc", w, x.flatten(2))


class CropEncoder(nn.Module):
    """A small CNN over a crop (the gripper's surroundings at full resolution): one stride-1 and
    three stride-2 convolutions, the S/8 x S/8 grid flattened so the token keeps where in the crop
    each feature is. (N, C, S, S) -> (N, D)."""

    def __init__(self, in_channels: int, size: int, out: int, width: int = 32):
        super().__init__()
        layers: list[nn.Module] = []
        cin = in_channels
        for cout, stride in ((width, 1), (width, 2), (2 * width, 2), (2 * width, 2)):
            layers += [nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.SiLU()]
            cin = cout
        self.body = nn.Sequential(*layers)
        self.out = nn.Linear(cin * (size // 8) ** 2, out)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.out(self.body(x).flatten(1))


def coord_channels(n: int, h: int, w: int, device, dtype) -> torch.Tensor:
    """Pixel-coordinate channels in [-1, 1] (CoordConv), (n, 2, h, w)."""
    ys = torch.linspace(-1, 1, h, device=device, dtype=dtype)
    xs = torch.linspace(-1, 1, w, device=device, dtype=dtype)
    yy, xx = torch.meshgrid(ys, xs, indexing="ij")
    return torch.stack([xx, yy])[None].expand(n, 2, h, w)


def block_causal_mask(frames: int, tokens: int, device) -> torch.Tensor:
    """Boolean (frames*tokens, frames*tokens); True = may not attend. Tokens of frame t see frames <= t."""
    f = torch.arange(frames, device=device).repeat_interleave(tokens)
    return f[None, :] > f[:, None]


@dataclass
class TransformerSpec:
    width: int = 128
    layers: int = 2
    heads: int = 4
    ff_mult: int = 4
    dropout: float = 0.0


class FrameTransformer(nn.Module):
    """Causal Transformer over T frames of S tokens: (B, T, S, D) -> (B, T, D) (one summary per frame)."""

    def __init__(self, spec: TransformerSpec, frames: int, tokens: int, cross_attention: bool = False):
        super().__init__()
        d = spec.width
        self.frame_pos = nn.Parameter(torch.zeros(frames, 1, d))
        self.token_pos = nn.Parameter(torch.zeros(1, tokens, d))
        nn.init.normal_(self.frame_pos, std=0.02)
        nn.init.normal_(self.token_pos, std=0.02)
        if cross_attention:
            layer = nn.TransformerDecoderLayer(d, spec.heads, d * spec.ff_mult, spec.dropout, activation="gelu", batch_first=True, norm_first=True)
            self.net = nn.TransformerDecoder(layer, spec.layers)
        else:
            layer = nn.TransformerEncoderLayer(d, spec.heads, d * spec.ff_mult, spec.dropout, activation="gelu", batch_first=True, norm_first=True)
            self.net = nn.TransformerEncoder(layer, spec.layers, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(d)
        self.cross = cross_attention
        self.tokens = tokens

    def forward(self, x: torch.Tensor, memory: torch.Tensor | None = None) -> torch.Tensor:
        b, t, s, d = x.shape
        x = (x + self.frame_pos[-t:] + self.token_pos).reshape(b, t * s, d)
        mask = block_causal_mask(t, s, x.device)
        x = self.net(x, memory, tgt_mask=mask) if self.cross else self.net(x, mask=mask)
        return self.norm(x.reshape(b, t, s, d).mean(2))


class ActionHead(nn.Module):
    """Per-frame summary (B, T, D) -> action logits (B, T, chunk, 7, bins) (the frame's own step
    and the chunk - 1 after it) and terminate logits (B, T, 2)."""

    def __init__(self, width: int, dims: int = 7, bins: int = 256, chunk: int = 1):
        super().__init__()
        self.dims, self.bins, self.chunk = dims, bins, chunk
        self.action = nn.Linear(width, chunk * dims * bins)
        self.terminate = nn.Linear(width, 2)

    def forward(self, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        b, t, _ = h.shape
        return self.action(h).reshape(b, t, self.chunk, self.dims, self.bins), self.terminate(h)
