"""miniowl: a compact OWL-ViT-style open-vocabulary detector, trained here on simulator renders of
the catalog (standing in for a VLM's internet-scale knowledge), shipped in the repo.

Like OWL-ViT: the image becomes a grid of patch embeddings (16 x 16 at 128 x 128), each with a box
and a class embedding; a text query is embedded by a frozen sentence encoder (all-MiniLM-L6-v2, or the one or two
config.json names as "text_encoder"; openmoo.text) through a learned projection; a patch's logit for a query is its cosine similarity times a learned
temperature, plus a per-patch learned shift, times a per-patch learned scale. An image query is
the mean class embedding of the exemplar crop's central patches, from the same image tower.

    det = MiniOwlDetector.load()                              # the shipped weights
    det.detect(rgb, ["An image of a red soda can", ImageQuery(crop)])
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from openmoo.hardware import fast_bf16
from openmoo.detect.base import Detection, DetectorError, Query, QueryResult, check_image, check_queries, strip_prompt

NAME = "miniowl"
FORMAT_VERSION = 1
SHIPPED = "weights/miniowl"  # inside openmoo/detect/
SHIPPED_V2 = "weights/miniowl-v2"  # the previous shipped version, whose masks the shipped MOO policy learnt from
SHIPPED_V5 = "weights/miniowl-v5"  # the next version (recoloured catalog shapes), beside the default; the shipped MOO's masks


def shipped_folder(name: str = SHIPPED) -> Path:
    """The folder of weights shipped inside the package (``SHIPPED``, ``SHIPPED_V2`` or ``SHIPPED_V5``)."""
    return Path(str(resources.files("openmoo.detect").joinpath(name)))


def _digest(files: str, threshold: float) -> str:
    import hashlib

    return hashlib.sha256(f"{files} {float(threshold)!r}".encode()).hexdigest()[:8]


def _block(cin: int, cout: int, stride: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.GELU())


class Residual(nn.Module):
    def __init__(self, c: int, dilation: int = 1):
        super().__init__()
        self.body = nn.Sequential(nn.Conv2d(c, c, 3, 1, dilation, dilation, bias=False), nn.BatchNorm2d(c), nn.GELU(),
                                  nn.Conv2d(c, c, 3, 1, 1, bias=False), nn.BatchNorm2d(c))

    def forward(self, x):
        return F.gelu(x + self.body(x))


class MiniOwl(nn.Module):
    """(N, 3, H, W) uint8-range float -> per-patch class embeddings (N, P, E), boxes (N, P, 4) in
    [0, 1] image coordinates (cx, cy, w, h), logit shift (N, P) and scale (N, P)."""

    def __init__(self, width: int = 128, embed: int = 128, text_dim: int = 384):
        super().__init__()
        self.backbone = nn.Sequential(
            _block(5, 32, 2), _block(32, 48, 1), _block(48, 64, 2), Residual(64), _block(64, width, 2),
            Residual(width), Residual(width, 2), Residual(width, 4),
        )
        self.class_head = nn.Conv2d(width, embed, 1)
        self.box_head = nn.Sequential(nn.Conv2d(width, width, 1), nn.GELU(), nn.Conv2d(width, 4, 1))
        self.shift_scale = nn.Conv2d(width, 2, 1)
        self.text_proj = nn.Sequential(nn.Linear(text_dim, 256), nn.GELU(), nn.Linear(256, embed))
        self.log_temp = nn.Parameter(torch.tensor(np.log(10.0), dtype=torch.float32))
        self.register_buffer("mean", torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1) * 255, persistent=False)
        self.register_buffer("std", torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1) * 255, persistent=False)

    def image_features(self, rgb: torch.Tensor) -> dict:
        n, _, h, w = rgb.shape
        x = (rgb - self.mean) / self.std
        ys, xs = torch.linspace(-1, 1, h, device=x.device), torch.linspace(-1, 1, w, device=x.device)
        yy, xx = torch.meshgrid(ys, xs, indexing="ij")
        x = torch.cat([x, torch.stack([xx, yy])[None].expand(n, 2, h, w).to(x.dtype)], 1)
        f = self.backbone(x)
        gh, gw = f.shape[2:]
        emb = F.normalize(self.class_head(f).flatten(2).transpose(1, 2).float(), dim=-1)
        raw = self.box_head(f).flatten(2).transpose(1, 2).float()
        gy, gx = torch.meshgrid((torch.arange(gh, device=x.device) + 0.5) / gh, (torch.arange(gw, device=x.device) + 0.5) / gw, indexing="ij")
        centre = torch.stack([gx.flatten(), gy.flatten()], -1)[None]
        cxcy = centre + torch.tanh(raw[..., :2]) * (2.0 / gh)
        wh = torch.sigmoid(raw[..., 2:] - 2.0)
        ss = self.shift_scale(f).flatten(2).transpose(1, 2).float()
        return {"emb": emb, "box": torch.cat([cxcy, wh], -1), "shift": ss[..., 0], "scale": F.elu(ss[..., 1]) + 1, "grid": (gh, gw)}

    def embed_text(self, text_emb: torch.Tensor) -> torch.Tensor:
        return F.normalize(self.text_proj(text_emb), dim=-1)

    def logits(self, feats: dict, q: torch.Tensor) -> torch.Tensor:
        """q (N, Q, E) unit query embeddings -> (N, Q, P) logits."""
        sim = torch.einsum("nqe,npe->nqp", q, feats["emb"]) * self.log_temp.exp()
        return (sim + feats["shift"][:, None]) * feats["scale"][:, None]


def fold_batchnorm(model: MiniOwl) -> MiniOwl:
    """A copy of an eval-mode network with every convolution followed by a BatchNorm folded into
    one convolution (the same function, fewer passes over the feature maps) and its weights in
    channels-last order (which oneDNN's bf16 convolutions run faster); for inference only: the
    folded copy has no BatchNorm statistics left to train."""
    import copy

    from torch.nn.utils.fusion import fuse_conv_bn_eval

    folded = copy.deepcopy(model).eval()
    for seq in folded.modules():
        if isinstance(seq, nn.Sequential):
            for i in range(len(seq) - 1):
                if isinstance(seq[i], nn.Conv2d) and isinstance(seq[i + 1], nn.BatchNorm2d):
                    seq[i], seq[i + 1] = fuse_conv_bn_eval(seq[i], seq[i + 1]), nn.Identity()
    return folded.to(memory_format=torch.channels_last)


def exemplar_canvas(crop: np.ndarray, image_size: int = 128, grid: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """The exemplar pasted at its own scale (shrunk only if larger than half the image) at the
    centre of a neutral grey canvas, and the fraction of each patch it covers (grid x grid, flat)."""
    from PIL import Image

    h, w = crop.shape[:2]
    scale = min(1.0, (image_size / 2) / max(h, w))
    if scale < 1.0:
        crop = np.asarray(Image.fromarray(crop).resize((max(1, round(w * scale)), max(1, round(h * scale))), Image.BILINEAR))
        h, w = crop.shape[:2]
    canvas = np.full((image_size, image_size, 3), 128, np.uint8)
    y0, x0 = (image_size - h) // 2, (image_size - w) // 2
    canvas[y0 : y0 + h, x0 : x0 + w] = crop
    cover = np.zeros((image_size, image_size), np.float32)
    cover[y0 : y0 + h, x0 : x0 + w] = 1
    p = image_size // grid
    weight = cover.reshape(grid, p, grid, p).mean((1, 3)).reshape(-1)
    return canvas, weight.astype(np.float32)


def image_query_vector(emb: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """(N, P, E) patch embeddings, (N, P) coverage -> (N, E) unit query vectors."""
    v = (emb * weight[..., None]).sum(1) / weight.sum(1, keepdim=True).clamp(min=1e-6)
    return F.normalize(v, dim=-1)


def cxcywh_to_xyxy(b: torch.Tensor) -> torch.Tensor:
    cx, cy, w, h = b.unbind(-1)
    return torch.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], -1)


class MiniOwlDetector:
    """The inference wrapper: weights + config + a cache of text embeddings.

    Found / not found: a query's best patch logit above ``threshold`` (universal, 0 as shipped).
    Optional per-query calibration (off as shipped; it did not reach 98 % rejection without costing
    hits, model card): after :meth:`set_reference` with images of scenes, a query's logits are
    z-scored against its own best logit on each reference image, ``(logit - median) / std``, and
    ``threshold`` and the scores (sigmoid) apply to that z-score."""

    name = NAME

    def __init__(self, model: MiniOwl, config: dict, threshold: float = 0.0, bf16: bool | None = None, fold: bool = True):
        self.model = model.eval()
        # what inference runs: the same weights with each BatchNorm folded into its convolution, channels-last
        # (``model`` stays as loaded, e.g. for a trainer's --init to read its state_dict);
        # fold=False runs ``model`` itself (the baseline of recipes/detector_latency.py)
        self._net = fold_batchnorm(self.model) if fold else self.model
        # bf16 autocast for the image tower where the CPU has bf16 (default; see openmoo.hardware); heads and logits stay fp32
        self.bf16 = fast_bf16() if bf16 is None else bf16
        self.config = config
        # name-version keys caches of detections (detector_tag); runs of one trainer version differ in
        # their weights, so the weights' digest is part of it where it is known
        self.version = str(config.get("version", "1")) + (f"+{digest}" if (digest := config.get("weights_digest")) else "")
        self.threshold = threshold
        # how a text query is put to the text encoder: "{}" is the description; several templates are
        # a prompt ensemble (config.json "text_templates"; default the description alone)
        templates = config.get("text_templates") or ["{}"]
        if not (isinstance(templates, list) and all(isinstance(t, str) and t.count("{}") == 1 for t in templates)):
            raise DetectorError(f"miniowl config.json: text_templates must be a list of strings with one {{}} each (where the "
                                f"description goes), e.g. [\"{{}}\", \"a photo of a {{}}\"]; got {templates!r}")
        self.text_templates = tuple(templates)
        # the frozen sentence encoder its text projection was trained on (config.json "text_encoder"; versions 1-5: MiniLM-L6)
        from openmoo.text import DEFAULT, check_name

        try:
            self.text_encoder = check_name(config.get("text_encoder", DEFAULT))
        except ValueError as e:
            raise DetectorError(f"miniowl config.json: text_encoder {config['text_encoder']!r}: {e}; "
                                "a newer openmoo may read these weights") from None
        from openmoo.text import NAMES, dim

        if (width := self.model.text_proj[0].in_features) != dim(self.text_encoder):
            fits = ", ".join(n for n in NAMES if dim(n) == width)
            raise DetectorError(f"miniowl config.json: its network reads {width}-d text embeddings and its text_encoder "
                                f"{self.text_encoder!r} gives {dim(self.text_encoder)}-d ones; set \"text_encoder\" to the one "
                                f"these weights were trained with ({width}-d: {fits})")
        self._text: dict[str, torch.Tensor] = {}
        self._reference: dict | None = None  # patch features of the reference images (per-query calibration)

    @torch.no_grad()
    def set_reference(self, images: list[np.ndarray] | None) -> None:
        """Calibrate every query against these scene images (uint8 H x W x 3, e.g. 100 random
        scenes without the objects you will ask for), or turn calibration off (None)."""
        if images is None:
            self._reference = None
            return
        if not images:
            raise DetectorError("set_reference needs at least one image (or None to turn calibration off)")
        feats = [self._features(check_image(im, what=f"reference image {k}")) for k, im in enumerate(images)]
        self._reference = {key: torch.cat([f[key] for f in feats]) for key in ("emb", "shift", "scale")}

    def _features(self, image: np.ndarray) -> dict:
        size = int(self.config.get("image_size", 128))
        x = image
        if image.shape[:2] != (size, size):  # the detector works at its training resolution
            from PIL import Image

            x = np.array(Image.fromarray(image).resize((size, size), Image.BILINEAR))
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.bf16):
            return self._net.image_features(torch.from_numpy(np.array(x, copy=True)).permute(2, 0, 1)[None].float())

    def _calibrate(self, logits: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
        """(Q, P) logits -> the same z-scored by each query's best logit on the reference images."""
        ref = self._reference
        ref_max = self._net.logits(ref, q[None].expand(len(ref["emb"]), -1, -1)).amax(-1)  # (R, Q)
        med, sd = ref_max.median(0).values, ref_max.std(0) if len(ref_max) > 1 else torch.ones(len(q))
        return (logits - med[:, None]) / (sd[:, None] + 1e-3)

    @classmethod
    def load(cls, path: str | Path | None = None, threshold: float | None = None) -> "MiniOwlDetector":
        from openmoo.checkpoint import load_into, read_folder

        folder = Path(path) if path else shipped_folder()
        cfg, state, files = read_folder(folder, FORMAT_VERSION, DetectorError, "miniowl weights",
                                        " (train them with `moo train-detector`)", digest=True)
        model = MiniOwl(**cfg["model"])
        load_into(model, state, folder, DetectorError)
        threshold = cfg.get("threshold", 0.0) if threshold is None else threshold
        cfg["weights_digest"] = _digest(files, threshold)
        return cls(model, cfg, threshold)

    def _query_vectors(self, image_size: int, queries: list[Query]) -> torch.Tensor:
        from openmoo.text import TextEncoder

        texts = [strip_prompt(q) for q in queries if isinstance(q, str)]
        new = [t for t in dict.fromkeys(texts) if t not in self._text]
        if new:
            templates = self.text_templates
            emb = torch.from_numpy(TextEncoder.shared(self.text_encoder).embed([tpl.replace("{}", t) for t in new for tpl in templates]))
            with torch.no_grad():  # a prompt ensemble: the mean of the templates' query embeddings
                vecs = self._net.embed_text(emb).view(len(new), len(templates), -1)
                vecs = vecs[:, 0] if len(templates) == 1 else F.normalize(vecs.mean(1), dim=-1)
                for t, v in zip(new, vecs):
                    self._text[t] = v
        vecs = []
        for q in queries:
            vecs.append(self._text[strip_prompt(q)] if isinstance(q, str) else self.embed_image_query(q.image, image_size))
        return torch.stack(vecs)

    @torch.no_grad()
    def embed_image_query(self, crop: np.ndarray, image_size: int = 128) -> torch.Tensor:
        """Mean class embedding of the patches the exemplar covers (see :func:`exemplar_canvas`)."""
        canvas, weight = exemplar_canvas(crop, image_size, self.model_grid(image_size))
        feats = self._net.image_features(torch.from_numpy(canvas).permute(2, 0, 1)[None].float())
        return image_query_vector(feats["emb"], torch.from_numpy(weight)[None])[0]

    def model_grid(self, image_size: int) -> int:
        return image_size // 8

    @torch.no_grad()
    def detect(self, image: np.ndarray, queries: list[Query], top_k: int = 5, threshold: float | None = None) -> list[QueryResult]:
        """Up to ``top_k`` boxes per query above ``threshold`` (a logit; None: this detector's own)."""
        image, queries = check_image(image), check_queries(queries)
        threshold = self.threshold if threshold is None else threshold
        h, w = image.shape[:2]
        feats = self._features(image)  # at the training resolution; boxes come back in the input's pixels
        q = self._query_vectors(int(self.config.get("image_size", 128)), queries)
        logits = self._net.logits(feats, q[None])[0]  # (Q, P)
        if self._reference is not None:
            logits = self._calibrate(logits, q)
        # boxes in the image's pixels, clipped to it (a box head may reach a little past an edge)
        size = torch.tensor([w, h, w, h], dtype=torch.float32)
        boxes = torch.clamp(cxcywh_to_xyxy(feats["box"][0]) * size, min=torch.zeros(4), max=size)
        out = []
        for k in range(len(queries)):
            r = QueryResult(k)
            order = torch.argsort(logits[k], descending=True)[:top_k]
            for p in order.tolist():
                if logits[k, p] > threshold:
                    r.detections.append(Detection(tuple(float(v) for v in boxes[p].tolist()), float(torch.sigmoid(logits[k, p]))))
            out.append(r)
        return out
