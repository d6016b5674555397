"""The shared policy machinery: config, frame encoding, the behaviour-cloning loss, and inference
with a per-frame token cache. MOO, RT-1 and VIMA-like differ only in what they feed it.

Paper symbol -> name here
    o_t     obs["rgb"] at step t (uint8 H x W x 3), a history of ``history`` frames
    l       the language embedding: of the verb template (MOO, VIMA-like) or the full instruction (RT-1)
    mask    the object mask from the detector (H x W float: 1.0 first object, 0.5 second)
    a_t     7 action dims x 256 bins + a terminate token

Batch for ``forward`` (training), B windows of T frames:
    rgb (B, T, H, W, 3) uint8, mask (B, H, W) float, lang (B, 384), proprio (B, T, 8),
    action (B, T, 7) int64 tokens, terminate (B, T) int64, valid (B, T) bool (False = padding),
    and for a policy with ``box_tokens`` box_size (B, 2, 2) float (openmoo.mask.box_sizes).
    With action chunking (``chunk`` K > 1) each frame also predicts the K - 1 actions after its own:
    action (B, T, K, 7) and action_valid (B, T, K) bool (False past the episode's end).
"""

from __future__ import annotations

from collections import deque
from dataclasses import asdict, dataclass, field

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from openmoo.instruction import Instruction, parse
from openmoo.mask import VALUES as MASK_VALUES
from openmoo.policy.blocks import ActionHead, CropEncoder, FiLMEfficientNet, FrameTransformer, TokenLearner, TransformerSpec, coord_channels
from openmoo.policy.tokenizer import ACTION_DIMS, BINS, ActionTokenizer
from openmoo.text import DIM as LANG_DIM

CHECKPOINT_VERSION = 2


@dataclass
class PolicyConfig:
    """Everything that defines a policy's architecture; saved beside its weights."""

    kind: str = "moo"  # a key of openmoo.policy.POLICY_CLASSES (checked by make_policy)
    image_size: int = 128  # the camera images the policy takes
    downsample: int = 1  # the encoder sees image_size / downsample pixels (RGB averaged, mask max-pooled)
    history: int = 6
    width: float = 0.5  # EfficientNet width multiplier
    depth: float = 0.34  # EfficientNet depth multiplier
    stages: int = 6  # how many of EfficientNet's 7 stages
    max_stride: int = 16
    vision_channels: int = 128
    tokens: int = 8  # TokenLearner tokens per frame
    transformer: TransformerSpec = field(default_factory=lambda: TransformerSpec(width=128, layers=2, heads=4))
    use_proprio: bool = True  # a proprioception token per frame (not in RT-1; helps precise grasps)
    # > 0: the proprioception token also reads the TCP position and the jaw gap as sines and cosines
    # of wavelengths 64 cm / 2^k, k < proprio_bands (Fourier features), so millimetres of height
    # move the token as much as centimetres do; 0: the raw 8 numbers only (a linear map of metres)
    proprio_bands: int = 0
    # one more token per frame: the gripper projected into the image (the camera is fixed and known),
    # its offset to each mask dot, and the features pooled where it is (see gripper_readout)
    gripper_token: bool = False
    # > 0: one more token per frame, a small CNN over a gripper_crop x gripper_crop pixel crop of the
    # full-resolution frame (and mask) centred on the gripper's projected pixel: the encoder sees the
    # frame at image_size / downsample, where a centimetre is about a pixel (see crop_at)
    gripper_crop: int = 0
    # MOO: > 0: one more token per frame, the same kind of CNN over an object_crop x object_crop
    # pixel crop of the full-resolution frame (and mask) centred on the first object's mask dot: the
    # object's outline (which way it lies, where its jaw axis is) at twice the encoder's resolution
    # (needs mask_tokens' dots: the crop follows the detection, not the object, once it moves)
    object_crop: int = 0
    mask_dilation: int = 5  # the mask's dots are max-pooled to this size before the first conv
    # the encoder's last feature map gets pixel-coordinate channels before TokenLearner, so tokens
    # carry where they looked (all kinds)
    feature_coords: bool = True
    # MOO / VIMA-like: per mask dot (1.0, 0.5) one more token, read where the dot is: the features
    # pooled at its cell (MOO) plus its exact pixel position and presence (see mask_readout)
    mask_tokens: bool = True
    # MOO: each dot's token also reads its box's width and height (openmoo.mask.box_sizes): the dot
    # says where an object is centred in the image, not how tall it is, and a tall object's centre
    # is far above the table (needs mask_tokens; the boxes come from the same detection as the dots)
    box_tokens: bool = False
    # MOO: each dot's token also reads where its object stands, lifted from the detector's box
    # through the fixed camera onto the table (lift_objects: the object's centre and the height of
    # its top, metres); with gripper_token the gripper's token also reads them relative to the TCP.
    # The same pixel is a different grasp for an apple and a bottle: this says which, in the frame
    # of the proprioception (needs mask_tokens; the boxes come from the same detection as the dots)
    lift_tokens: bool = False
    prompt_tokens: int = 4  # VIMA-like: tokens the mask prompt is pooled into
    # action chunking (ACT, Diffusion Policy): each step predicts its own action and the next
    # chunk - 1; at run time the predictions made for the current step by the last ``chunk`` steps
    # are averaged with weights exp(-ensemble_decay * age), age 0 the newest (temporal ensembling;
    # ensemble_decay = inf acts on the newest prediction alone). 1 = RT-1's one-step head.
    chunk: int = 1
    ensemble_decay: float = 0.5
    # > 0: an auxiliary target in training, weighted by this: from each frame's summary, where the
    # hand will be when the jaw command next changes (the grasp point before a grasp, the release
    # point while carrying; the episode's last step after the last change), relative to the hand
    # now, in centimetres (Huber loss). A linear head that acting never runs (see goal_targets)
    aux_goal: float = 0.0
    bins: int = BINS
    version: int = CHECKPOINT_VERSION

    def __post_init__(self) -> None:
        if isinstance(self.transformer, dict):
            self.transformer = TransformerSpec(**self.transformer)
        if self.image_size % 16 or self.image_size < 32:
            raise ValueError(f"image_size must be a multiple of 16 and >= 32, got {self.image_size}")
        if self.downsample < 1 or self.image_size % (16 * self.downsample):
            raise ValueError(f"downsample must be >= 1 and leave a multiple of 16 pixels, got {self.downsample} for {self.image_size}")
        if self.history < 1 or self.tokens < 1 or not 1 <= self.stages <= 7:
            raise ValueError("history and tokens must be >= 1, stages in 1..7")
        if not self.aux_goal >= 0:
            raise ValueError(f"aux_goal must be >= 0 (a loss weight), got {self.aux_goal}")
        if self.chunk < 1 or not self.ensemble_decay >= 0:
            raise ValueError(f"chunk must be >= 1 and ensemble_decay >= 0, got {self.chunk} and {self.ensemble_decay}")
        for name in ("gripper_crop", "object_crop"):
            size = getattr(self, name)
            if size and (size < 8 or size % 8 or size > self.image_size):
                raise ValueError(f"{name} must be 0 or a multiple of 8 from 8 to image_size, got {size}")
        if self.object_crop and not self.mask_tokens:
            raise ValueError("object_crop is centred on the mask's first dot: it needs mask_tokens")
        if self.box_tokens and not self.mask_tokens:
            raise ValueError("box_tokens adds the box sizes to the mask's dot tokens: it needs mask_tokens")
        if self.lift_tokens and not self.mask_tokens:
            raise ValueError("lift_tokens adds where each dot's object stands to the mask's dot tokens: it needs mask_tokens")
        if self.transformer.width % self.transformer.heads:
            raise ValueError("transformer width must be divisible by heads")

    def to_dict(self) -> dict:
        return asdict(self)


def soft_labels(tokens: torch.Tensor, bins: int, sigma: float) -> torch.Tensor:
    """(...,) int64 bin indices -> (..., bins) Gaussian targets centred on each index, summing to 1."""
    j = torch.arange(bins, device=tokens.device, dtype=torch.float32)
    w = torch.exp(-0.5 * ((j - tokens[..., None].float()) / sigma) ** 2)
    return w / w.sum(-1, keepdim=True)


def mask_readout(mask: torch.Tensor, feats: torch.Tensor | None = None, dots: torch.Tensor | None = None,
                 cells: torch.Tensor | None = None) -> torch.Tensor:
    """Read the mask's dots: per value in MASK_VALUES, [features pooled at the dot's cell of
    ``feats`` (if given), the dot's x, y in [-1, 1], present (0/1)].

    mask (N, H, W), feats (N, C, h, w) -> (N, 2, C + 3). An absent dot (one-object skills) gives zeros.
    ``dots`` (:func:`dot_positions`) and ``cells`` (:func:`dot_cells`) may be given when already
    computed for this mask (an episode's mask does not change)."""
    dots = dot_positions(mask) if dots is None else dots
    if feats is None:
        return dots
    cells = dot_cells(mask, feats.shape[-2:]) if cells is None else cells
    pooled = torch.einsum("nkhw,nchw->nkc", cells.to(feats.dtype), feats)
    return torch.cat([pooled, dots.to(feats.dtype)], 2)


def _dot_pixels(mask: torch.Tensor) -> list[torch.Tensor]:
    return [((mask - value).abs() < 0.25).float() for value in MASK_VALUES]  # per value (N, H, W)


def dot_positions(mask: torch.Tensor) -> torch.Tensor:
    """mask (N, H, W) -> (N, 2, 3): per value in MASK_VALUES the dot's x, y in [-1, 1] over pixel
    centres and its presence (0/1); zeros for an absent dot."""
    _, hh, ww = mask.shape
    ys = torch.linspace(-1, 1, hh, device=mask.device)
    xs = torch.linspace(-1, 1, ww, device=mask.device)
    out = []
    for sel in _dot_pixels(mask):
        cnt = sel.sum((1, 2))
        x = (sel.sum(1) * xs).sum(1) / cnt.clamp(min=1)
        y = (sel.sum(2) * ys).sum(1) / cnt.clamp(min=1)
        out.append(torch.stack([x, y, (cnt > 0).float()], 1))
    return torch.stack(out, 1).to(mask.dtype)


def dot_cells(mask: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """mask (N, H, W) -> (N, 2, h, w): per value in MASK_VALUES the cells of an h x w feature map
    that hold the dot, as pooling weights summing to 1 (all zero for an absent dot)."""
    cells = []
    for sel in _dot_pixels(mask):
        g = F.adaptive_max_pool2d(sel[:, None], tuple(size))[:, 0]
        cells.append(g / g.sum((1, 2), keepdim=True).clamp(min=1))
    return torch.stack(cells, 1)


PROPRIO_WAVELENGTH = 0.64  # metres: the longest wavelength of the proprioception's Fourier features


def proprio_features(proprio: torch.Tensor, bands: int) -> torch.Tensor:
    """(N, 8) proprioception (TCP position, orientation quaternion, jaw gap) -> (N, 8 + 8 * bands):
    the raw numbers, then sin and cos of the TCP position and the jaw gap at wavelengths
    PROPRIO_WAVELENGTH / 2^k for k < bands (2 cm at k = 5: a millimetre turns the phase by 0.3 rad)."""
    if bands <= 0:
        return proprio
    freq = 2 * torch.pi / PROPRIO_WAVELENGTH * 2.0 ** torch.arange(bands, dtype=proprio.dtype, device=proprio.device)
    x = torch.cat([proprio[:, :3], proprio[:, 7:8]], 1)[:, :, None] * freq  # (N, 4, bands)
    return torch.cat([proprio, torch.sin(x).flatten(1), torch.cos(x).flatten(1)], 1)


def gripper_xy(proprio: torch.Tensor, image_size: int) -> torch.Tensor:
    """(N, 8) proprioception (TCP position first) -> (N, 2): the gripper's pixel through the fixed
    camera, as x, y in [-1, 1] over pixel centres (the coordinates of mask_readout and of
    ``grid_sample(..., align_corners=True)``), clamped to [-1.5, 1.5]."""
    from openmoo.camera import projection

    rot, pos, f = projection(image_size)
    rot_t = torch.as_tensor(rot, dtype=proprio.dtype, device=proprio.device)
    c = (proprio[:, :3] - torch.as_tensor(pos, dtype=proprio.dtype, device=proprio.device)) @ rot_t.T
    depth = c[:, 2].clamp(min=1e-3)
    u = image_size / 2 + f * c[:, 0] / depth
    v = image_size / 2 - f * c[:, 1] / depth
    xy = torch.stack([(u - 0.5) / (image_size - 1), (v - 0.5) / (image_size - 1)], 1) * 2 - 1
    return xy.clamp(-1.5, 1.5)


LIFT_SCALE = 10.0  # lifted positions enter the tokens in decimetres (a table is about 6 dm across)
# where the top edge of an object's box is seen, as a share of its depth behind its front: with 0.75
# the lifted centre is 0.6 cm (tall objects) and 0.8 cm (the others) from the scripted expert's grasp
# point, median, on the held-out demonstrations' ground-truth boxes (recipes/lift_check.py); 0.5 gives
# 0.7 / 0.8 cm, 1.0 gives 1.3 / 1.3 cm
LIFT_TOP_DEPTH = 0.75


def lift_objects(dots: torch.Tensor, box_size: torch.Tensor, image_size: int) -> torch.Tensor:
    """Where each mask dot's object stands, from its box through the fixed camera, the table top at z = 0.

    dots (N, 2, 3) (:func:`dot_positions`), box_size (N, 2, 2) (:func:`openmoo.mask.box_sizes`) ->
    (N, 2, 4): per mask value the object's centre x, y, z and the height of its top, in metres
    (zeros for an absent dot). The box's bottom edge meets the table at the object's front; the
    object is taken to be as deep as the box is wide and its top to be seen LIFT_TOP_DEPTH of that
    depth behind the front (a rounded top's silhouette is not at the very back), where the top edge's
    ray stands above it; its centre is on the box centre's ray at half that height. A tall object's
    box centre is far above the table, so its pixel means a grasp further away and higher up than
    an apple's at the same pixel; this puts both in the frame of the proprioception. A zero-size
    box (a click) stands on the table at its pixel."""
    with torch.autocast(dots.device.type, enabled=False):  # millimetres at 0.7 m: fp32 even under bf16 autocast
        return _lift(dots, box_size, image_size)


def dot_pixels(dots: torch.Tensor, image_size: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(..., 2+) x, y in [-1, 1] over pixel centres (:func:`dot_positions`) -> u, v (...) in continuous
    pixel coordinates (pixel k spans [k, k + 1], as :func:`openmoo.camera.project` gives them)."""
    d = dots.float()
    return (d[..., 0] + 1) / 2 * (image_size - 1) + 0.5, (d[..., 1] + 1) / 2 * (image_size - 1) + 0.5


def pixel_rays(u: torch.Tensor, v: torch.Tensor, image_size: int) -> torch.Tensor:
    """Continuous pixel coordinates (...) -> each pixel's world direction (..., 3) from the fixed camera
    (``openmoo.camera.projection``), scaled so that one unit along it is one unit of camera depth:
    ``camera position + depth * direction`` projects back onto the pixel (:func:`openmoo.camera.project`)."""
    from openmoo.camera import projection

    rot, _, f = projection(image_size)
    s = float(image_size)
    cam_dir = torch.stack([(u - s / 2) / f, -(v - s / 2) / f, torch.ones_like(u)], -1)
    return cam_dir @ torch.as_tensor(rot, dtype=torch.float32, device=u.device)


def _lift(dots: torch.Tensor, box_size: torch.Tensor, image_size: int) -> torch.Tensor:
    from openmoo.camera import projection

    _, pos, f = projection(image_size)
    cam = torch.as_tensor(pos, dtype=torch.float32, device=dots.device)
    d, b = dots.float(), box_size.float()
    u, v = dot_pixels(d, image_size)
    w, h = b[..., 0] * image_size / 2, b[..., 1] * image_size / 2

    down = pixel_rays(u, v + h / 2, image_size)
    t = -cam[2] / down[..., 2].clamp(max=-1e-3)  # the bottom edge's ray meets the table (it points down here)
    front = cam + t[..., None] * down
    ahead = F.normalize((front - cam)[..., :2], dim=-1)
    back = front[..., :2] + LIFT_TOP_DEPTH * (w * t / f)[..., None] * ahead
    up = pixel_rays(u, v - h / 2, image_size)
    along = ((back - cam[:2]) * up[..., :2]).sum(-1) / (up[..., :2] ** 2).sum(-1).clamp(min=1e-6)
    top = (cam[2] + along * up[..., 2]).clamp(0.0, 0.6)
    centre_ray = pixel_rays(u, v, image_size)
    tc = (top / 2 - cam[2]) / centre_ray[..., 2].clamp(max=-1e-3)
    centre = cam + tc[..., None] * centre_ray
    out = torch.cat([centre[..., :2], (top / 2)[..., None], top[..., None]], -1)
    return (out * d[..., 2:3]).to(dots.dtype)


def gripper_readout(proprio: torch.Tensor, mask: torch.Tensor | None, feats: torch.Tensor, image_size: int,
                    dots: torch.Tensor | None = None, lift: torch.Tensor | None = None) -> torch.Tensor:
    """Where the gripper is in the image, and where the mask's dots are from it.

    proprio (N, 8) (TCP position first), mask (N, H, W) or None, feats (N, C, h, w) ->
    (N, C + 2 + 3 * 2): features sampled at the gripper's pixel, its x, y in [-1, 1] (the mask
    readout's coordinates), and per dot its offset (dx, dy) from the gripper and its presence; with
    ``lift`` (N, 2, 4) (:func:`lift_objects`) also, per dot, its object's centre and top height
    relative to the TCP (+ 4 * 2 columns, decimetres). ``dots``: the mask's :func:`dot_positions`,
    when already computed."""
    xy = gripper_xy(proprio, image_size)
    at = F.grid_sample(feats, xy.to(feats.dtype)[:, None, None], align_corners=True)[:, :, 0, 0]  # (N, C)
    parts = [at, xy.to(feats.dtype)]
    if dots is None:
        dots = dot_positions(mask) if mask is not None else torch.zeros(len(proprio), len(MASK_VALUES), 3, device=proprio.device)
    for k in range(len(MASK_VALUES)):
        present = dots[:, k, 2:3].to(feats.dtype)
        parts += [(dots[:, k, :2].to(feats.dtype) - parts[1]) * present, present]
    if lift is not None:
        tcp = torch.cat([proprio[:, :3], proprio[:, 2:3]], 1)  # centre x, y, z against the TCP; the top against its height
        for k in range(len(MASK_VALUES)):
            present = dots[:, k, 2:3].to(feats.dtype)
            parts.append(((lift[:, k] - tcp) * LIFT_SCALE).to(feats.dtype) * present)
    return torch.cat(parts, 1)


def crop_at(image: torch.Tensor, xy: torch.Tensor, size: int) -> torch.Tensor:
    """image (N, C, H, W), xy (N, 2) centres in [-1, 1] over pixel centres -> (N, C, size, size):
    the image's own pixels around each centre, one output pixel per input pixel (bilinear at a
    fractional centre), zeros beyond the border."""
    n, _, h, w = image.shape
    steps = torch.arange(size, dtype=image.dtype, device=image.device) - (size - 1) / 2
    gy, gx = torch.meshgrid(steps * 2 / (h - 1), steps * 2 / (w - 1), indexing="ij")
    grid = xy.to(image.dtype)[:, None, None, :] + torch.stack([gx, gy], -1)[None]
    return F.grid_sample(image, grid, align_corners=True, padding_mode="zeros")


class TokenPolicy(nn.Module):
    """Image history (+ mask) + language -> discretised actions. Subclasses set what goes in."""

    uses_mask: bool = True  # the policy reads an object mask
    mask_in_image = True  # MOO: the mask is a 4th input channel of every frame
    cross_attention = False  # VIMA-like: state tokens cross-attend to prompt tokens

    def __init__(self, config: PolicyConfig):
        super().__init__()
        self.config = c = config
        d = c.transformer.width
        in_ch = 3 + 2 + (1 if self.uses_mask and self.mask_in_image else 0)
        self.encoder = FiLMEfficientNet(in_ch, LANG_DIM, c.width, c.depth, c.vision_channels, c.stages, c.max_stride)
        feat_ch = c.vision_channels + (2 if c.feature_coords else 0)
        self.token_learner = TokenLearner(feat_ch, c.tokens)
        self.proj = nn.Linear(feat_ch, d)
        self.frame_mask_tokens = c.mask_tokens and self.uses_mask and self.mask_in_image
        if c.box_tokens and not self.frame_mask_tokens:
            raise ValueError(f"box_tokens adds the box sizes to the mask's dot tokens, which a {c.kind} policy does not have (MOO only)")
        if c.lift_tokens and not self.frame_mask_tokens:
            raise ValueError(f"lift_tokens adds where each dot's object stands to the mask's dot tokens, which a {c.kind} policy "
                             "does not have (MOO only)")
        self.mask_proj = (nn.Linear(feat_ch + 3 + (2 if c.box_tokens else 0) + (4 if c.lift_tokens else 0), d)
                          if self.frame_mask_tokens else None)
        self.proprio = nn.Linear(8 + 8 * c.proprio_bands, d) if c.use_proprio else None
        lift_cols = 4 * len(MASK_VALUES) if c.lift_tokens else 0
        self.gripper_proj = nn.Linear(feat_ch + 2 + 3 * len(MASK_VALUES) + lift_cols, d) if c.gripper_token else None
        self.crop_encoder = CropEncoder(in_ch - 2, c.gripper_crop, d) if c.gripper_crop else None  # RGB (+ mask), no coords
        if c.object_crop and not self.frame_mask_tokens:
            raise ValueError(f"object_crop is centred on the mask's first dot, which a {c.kind} policy does not read in its frames "
                             "(MOO only)")
        self.object_crop_encoder = CropEncoder(in_ch - 2, c.object_crop, d) if c.object_crop else None
        self.frame_tokens = (c.tokens + (len(MASK_VALUES) if self.frame_mask_tokens else 0) + (1 if c.use_proprio else 0)
                             + (1 if c.gripper_token else 0) + (1 if c.gripper_crop else 0) + (1 if c.object_crop else 0))
        self.transformer = FrameTransformer(c.transformer, c.history, self.frame_tokens, cross_attention=self.cross_attention)
        self.head = ActionHead(d, ACTION_DIMS, c.bins, c.chunk)
        self.goal_head = nn.Linear(d, 3) if c.aux_goal > 0 else None  # training only: the auxiliary goal, cm
        self.tokenizer = ActionTokenizer(bins=c.bins)
        self.register_buffer("rgb_mean", torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("rgb_std", torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1), persistent=False)
        self._cache: deque = deque(maxlen=c.history)
        self._chunks: deque = deque(maxlen=c.chunk)  # the last steps' decoded chunks, newest last
        self._episode: dict | None = None

    # ---------------------------------------------------------------- what the policy is told
    @property
    def reads_boxes(self) -> bool:
        """Whether this policy reads its objects' box sizes beside the mask (``box_tokens``, ``lift_tokens``)."""
        return self.frame_mask_tokens and (self.config.box_tokens or self.config.lift_tokens)

    def language_text(self, instruction: Instruction) -> str:
        raise NotImplementedError

    def memory(self, mask: torch.Tensor | None, lang: torch.Tensor) -> torch.Tensor | None:
        """Tokens to cross-attend to (VIMA-like prompt); None for MOO and RT-1."""
        return None

    # ---------------------------------------------------------------- encoding
    def mask_inputs(self, mask: torch.Tensor | None, box_size: torch.Tensor | None = None) -> dict | None:
        """Everything the encoder reads from a mask alone, (N, H, W) -> the mask, its dilated
        full-resolution channel, that channel at the encoder's resolution, its dots' positions and
        (filled on first use, per feature-map size) their cells; with ``box_tokens`` or ``lift_tokens``
        also the boxes' sizes (N, 2, 2), and with ``lift_tokens`` where the objects stand
        (:func:`lift_objects`, (N, 2, 4)). An episode's mask does not change, so acting computes this once per
        episode; training, once per batch."""
        if mask is None:
            return None
        if self.reads_boxes and box_size is None:
            raise ValueError("this policy reads its objects' box sizes (box_tokens, lift_tokens) beside the mask: give box_size, "
                             "openmoo.mask.box_sizes of the boxes the mask's dots came from ((2, 2) to reset(), "
                             "(N, 2, 2) per frame to encode(), batch['box_size'] (B, 2, 2) in training)")
        dots = dot_positions(mask)
        box = box_size.to(mask.dtype) if self.reads_boxes else None
        prep = {"mask": mask, "dots": dots, "cells": {}, "full": None, "channel": None,
                "box": box if self.config.box_tokens else None,
                "lift": lift_objects(dots, box, self.config.image_size) if self.config.lift_tokens else None}  # reads_boxes
        if self.uses_mask and self.mask_in_image:
            full = self.dilate(mask)[:, None]
            k = self.config.downsample
            prep["full"], prep["channel"] = full, (F.max_pool2d(full, k) if k > 1 else full)  # a dot survives downsampling
        return prep

    def _image_input(self, rgb: torch.Tensor, prep: dict | None) -> tuple[torch.Tensor, torch.Tensor]:
        """rgb (N, H, W, 3) uint8, ``prep`` (:meth:`mask_inputs`) -> the encoder's input
        (N, C_in, H/k, W/k) (k = ``downsample``; RGB, pixel coordinates, mask) and, where the policy
        has a gripper or object crop, the full-resolution (N, 3 [+ 1], H, W) RGB (+ dilated mask) it reads (else None)."""
        n, h, w, _ = rgb.shape
        s = self.config.image_size
        if (h, w) != (s, s):
            raise ValueError(f"images must be {s}x{s} (this policy's image_size), got {h}x{w}")
        full = [(rgb.permute(0, 3, 1, 2).float() / 255.0 - self.rgb_mean) / self.rgb_std]
        if self.uses_mask and self.mask_in_image:
            if prep is None:
                raise ValueError(f"a {self.config.kind} policy needs an object mask")
            full.append(prep["full"].expand(n, -1, -1, -1))
        k = self.config.downsample
        x = full[0] if k == 1 else F.avg_pool2d(full[0], k)
        parts = [x, coord_channels(n, h // k, w // k, x.device, x.dtype)]
        if len(full) > 1:
            parts.append(prep["channel"].expand(n, -1, -1, -1))
        crops = self.crop_encoder is not None or self.object_crop_encoder is not None
        return torch.cat(parts, 1), torch.cat(full, 1) if crops else None

    def dilate(self, mask: torch.Tensor) -> torch.Tensor:
        k = self.config.mask_dilation
        return F.max_pool2d(mask[:, None], k, 1, k // 2)[:, 0] if k > 1 else mask

    def encode(self, rgb: torch.Tensor, mask: torch.Tensor | None, lang: torch.Tensor, proprio: torch.Tensor | None,
               prep: dict | None = None, film: list | None = None, box_size: torch.Tensor | None = None) -> torch.Tensor:
        """One token set per frame: (N, H, W, 3) -> (N, S', D). N frames, each with its mask and lang
        row (and box sizes, ``box_tokens``). ``prep`` (:meth:`mask_inputs` of ``mask``) and ``film``
        (the encoder's ``film_params`` of ``lang``), when already computed: at run time, once per episode."""
        prep = self.mask_inputs(mask, box_size) if prep is None else prep
        x, full = self._image_input(rgb, prep)
        feats = self.encoder(x, lang, film)
        n, _, h, w = feats.shape
        if self.config.feature_coords:
            feats = torch.cat([feats, coord_channels(n, h, w, feats.device, feats.dtype)], 1)
        tok = self.proj(self.token_learner(feats))
        if self.frame_mask_tokens:
            cells = prep["cells"].get((h, w))
            if cells is None:
                cells = prep["cells"][(h, w)] = dot_cells(prep["mask"], (h, w))
            readout = mask_readout(prep["mask"], feats, prep["dots"], cells)
            if prep["box"] is not None:
                readout = torch.cat([readout, prep["box"].to(readout.dtype).expand(n, -1, -1)], 2)
            if prep["lift"] is not None:
                readout = torch.cat([readout, (prep["lift"] * LIFT_SCALE).to(readout.dtype).expand(n, -1, -1)], 2)
            tok = torch.cat([tok, self.mask_proj(readout)], 1)
        if self.proprio is not None:
            tok = torch.cat([tok, self.proprio(proprio_features(proprio, self.config.proprio_bands))[:, None]], 1)
        if self.gripper_proj is not None:
            dots = prep["dots"] if prep is not None else None
            lift = prep["lift"].expand(n, -1, -1) if prep is not None and prep["lift"] is not None else None
            tok = torch.cat([tok, self.gripper_proj(gripper_readout(proprio, mask, feats, self.config.image_size, dots, lift))[:, None]], 1)
        if self.crop_encoder is not None:
            crop = crop_at(full, gripper_xy(proprio, self.config.image_size), self.config.gripper_crop)
            tok = torch.cat([tok, self.crop_encoder(crop)[:, None]], 1)
        if self.object_crop_encoder is not None:
            centre = prep["dots"][:, 0, :2].expand(n, -1)  # the first object's dot (an episode's mask is fixed)
            tok = torch.cat([tok, self.object_crop_encoder(crop_at(full, centre, self.config.object_crop))[:, None]], 1)
        return tok

    def logits(self, tokens: torch.Tensor, memory: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
        return self.head(self.transformer(tokens, memory))

    # ---------------------------------------------------------------- training
    def window_summary(self, batch: dict) -> torch.Tensor:
        """The Transformer's summary of every frame of a batch of windows (see the module
        docstring for its keys): (B, T, D), what the action head (and the auxiliary goal head) read."""
        rgb = batch["rgb"]
        b, t = rgb.shape[:2]
        mask = batch.get("mask")
        lang = batch["lang"]
        frames_mask = mask.repeat_interleave(t, 0) if mask is not None else None
        box = batch.get("box_size") if self.reads_boxes else None
        # each frame of the window is encoded once, batched over time
        tok = self.encode(rgb.flatten(0, 1), frames_mask, lang.repeat_interleave(t, 0), batch["proprio"].flatten(0, 1),
                          box_size=box.repeat_interleave(t, 0) if box is not None else None)
        return self.transformer(tok.reshape(b, t, *tok.shape[1:]), self.memory(mask, lang))

    def window_logits(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        """Teacher-forced logits for a batch of windows: action (B, T, K, 7, bins) (K = ``chunk``,
        index 0 the frame's own step) and terminate (B, T, 2), one prediction per frame of each window."""
        return self.head(self.window_summary(batch))

    def forward(self, batch: dict, label_sigma: float = 0.0) -> dict:
        """Behaviour-cloning loss. ``label_sigma`` > 0 spreads each action label over neighbouring
        bins (a Gaussian of that many bins, normalised): nearby bins are nearly right, and the soft
        target lets the heads learn the shape of the action distribution faster than one-hot labels."""
        h = self.window_summary(batch)
        a_logits, t_logits = self.head(h)
        b, t, k = a_logits.shape[:3]
        valid = batch["valid"].float()
        n = valid.sum().clamp(min=1)
        action = batch["action"]
        if action.dim() == 3:  # one label per frame: only the chunk's first prediction is trained
            action, a_logits = action[:, :, None], a_logits[:, :, :1]
            a_valid = torch.ones(b, t, 1, device=valid.device)
        else:
            if action.shape[2] != k:
                raise ValueError(f"the batch has chunks of {action.shape[2]} actions, this policy predicts {k}")
            a_valid = batch["action_valid"].float()
        if label_sigma > 0:
            target = soft_labels(action, self.config.bins, label_sigma)
            a_loss = -(target * a_logits.float().log_softmax(-1)).sum(-1).mean(-1)  # (B, T, K)
        else:
            a_loss = F.cross_entropy(a_logits.flatten(0, 3), action.flatten(), reduction="none").view(*action.shape).mean(-1)
        a_loss = (a_loss * a_valid).sum(-1) / a_valid.sum(-1).clamp(min=1)  # mean over the chunk's valid steps
        t_loss = F.cross_entropy(t_logits.flatten(0, 1), batch["terminate"].flatten(), reduction="none").view(b, t)
        loss = ((a_loss + t_loss) * valid).sum() / n
        acc = ((a_logits[:, :, 0].argmax(-1) == action[:, :, 0]).float().mean(-1) * valid).sum() / n
        out = {"action_loss": (a_loss * valid).sum() / n, "terminate_loss": (t_loss * valid).sum() / n, "token_accuracy": acc}
        if self.goal_head is not None:
            if "goal" not in batch:
                raise ValueError("this policy trains an auxiliary goal (aux_goal > 0): the batch needs 'goal' (B, T, 3), metres")
            g_loss = F.smooth_l1_loss(self.goal_head(h).float(), batch["goal"].float() * 100, reduction="none").mean(-1)  # (B, T), cm
            out["goal_loss"] = (g_loss * valid).sum() / n
            loss = loss + self.config.aux_goal * out["goal_loss"]
        return {"loss": loss, **out}

    # ---------------------------------------------------------------- inference
    @torch.no_grad()
    def reset(self, instruction: Instruction | str, mask: np.ndarray | None = None, lang: np.ndarray | None = None,
              box_size: np.ndarray | None = None) -> None:
        """Start an episode. ``lang`` (384,) may be given to skip the text encoder (cached embeddings).
        ``box_size`` (2, 2): the mask's objects' box sizes (:func:`openmoo.mask.box_sizes`), for a
        policy that reads them (``box_tokens``); ignored by the others."""
        ins = parse(instruction) if isinstance(instruction, str) else instruction
        if self.uses_mask and mask is None:
            raise ValueError(f"a {self.config.kind} policy needs an object mask: call reset(instruction, mask)")
        if not self.uses_mask and mask is not None:
            raise ValueError(f"a {self.config.kind} policy takes no mask (it reads the full instruction)")
        if lang is None:
            from openmoo.text import TextEncoder

            lang = TextEncoder.shared().embed([self.language_text(ins)])[0]
        dev = next(self.parameters()).device
        m = None
        if mask is not None:
            s = self.config.image_size
            if mask.shape != (s, s):
                raise ValueError(f"mask must be {s}x{s}, got {mask.shape}")
            m = torch.as_tensor(mask, dtype=torch.float32, device=dev)[None]
        l_t = torch.as_tensor(lang, dtype=torch.float32, device=dev)[None]
        box = None
        if self.reads_boxes and box_size is not None:
            box = torch.as_tensor(np.asarray(box_size, np.float32), device=dev)
            if box.shape != (len(MASK_VALUES), 2):
                raise ValueError(f"box_size must be ({len(MASK_VALUES)}, 2) (openmoo.mask.box_sizes), got {tuple(box.shape)}")
            box = box[None]
        # what does not change over the episode is computed once: the mask's inputs, FiLM's gammas and betas
        self._episode = {"mask": m, "lang": l_t, "memory": self.memory(m, l_t), "prep": self.mask_inputs(m, box),
                         "film": self.encoder.film_params(l_t)}
        self._cache.clear()
        self._chunks.clear()

    @torch.no_grad()
    def act(self, obs: dict) -> tuple[np.ndarray, bool]:
        """One control step: encode only the new frame, reuse the cached tokens of the others."""
        return self.decide(*self.step_logits(obs))

    @torch.no_grad()
    def step_logits(self, obs: dict) -> tuple[torch.Tensor, torch.Tensor]:
        """The new frame encoded (the others' tokens cached) and this step's logits: action
        (chunk, 7, bins) and terminate (2,). ``act`` is ``decide(*step_logits(obs))``; a
        :class:`~openmoo.policy.ensemble.PolicyEnsemble` averages several policies' in between."""
        if self._episode is None:
            raise RuntimeError("call reset(instruction, mask) before act()")
        self._cache.append(self._encode_obs(obs))
        return self._frame_logits(list(self._cache))

    @torch.no_grad()
    def act_uncached(self, history: list[dict]) -> tuple[np.ndarray, bool]:
        """The same decision re-encoding every frame of ``history`` (for testing the cache; like
        ``act`` it is called once per step, since the chunks it predicts are ensembled)."""
        return self.decide(*self._frame_logits([self._encode_obs(o) for o in history[-self.config.history :]]))

    def _encode_obs(self, obs: dict) -> torch.Tensor:
        dev = next(self.parameters()).device
        rgb = torch.as_tensor(np.ascontiguousarray(obs["rgb"]), device=dev)[None]
        proprio = torch.as_tensor(obs["proprio"], dtype=torch.float32, device=dev)[None]
        ep = self._episode
        return self.encode(rgb, ep["mask"], ep["lang"], proprio, ep["prep"], ep["film"])[0]

    def _frame_logits(self, frames: list[torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        frames = [frames[0]] * (self.config.history - len(frames)) + frames  # pad like training windows
        a_logits, t_logits = self.logits(torch.stack(frames)[None], self._episode["memory"])
        return a_logits[0, -1], t_logits[0, -1]

    def decide(self, a_scores: torch.Tensor, t_scores: torch.Tensor) -> tuple[np.ndarray, bool]:
        """This step's action and terminate from its action (chunk, 7, bins) and terminate (2,)
        scores (logits, or any scores whose argmax is the choice): each dimension's best bin,
        decoded, its chunk temporally ensembled with the last steps' (see ``ensemble``)."""
        chunk = self.tokenizer.decode(a_scores.argmax(-1).cpu().numpy())  # (K, 7): this step and the next K - 1
        self._chunks.append(chunk)
        return self.ensemble(list(self._chunks), self.config.ensemble_decay), bool(t_scores.argmax().item())

    @staticmethod
    def ensemble(chunks: list[np.ndarray], decay: float) -> np.ndarray:
        """Temporal ensembling: ``chunks`` are the (K, 7) predictions of the last steps, oldest
        first; the one made ``age`` steps ago predicted the current step in its row ``age``. Their
        average weighted by exp(-decay * age) (decay = inf: the newest prediction alone)."""
        if len(chunks) == 1 or decay == float("inf"):
            return chunks[-1][0]
        rows = [c[age] for age, c in enumerate(reversed(chunks)) if age < len(c)]
        w = np.exp(-decay * np.arange(len(rows)))
        return (np.stack(rows) * w[:, None]).sum(0).astype(np.float32) / w.sum()

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())
