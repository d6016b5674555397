"""Object masks: the policy's only view of *which* objects the instruction means.

The paper's representation: one channel at the policy's image size, 1.0 at the centre pixel of
the first object's best box, 0.5 at the second's, 0 elsewhere.

    mask = render_mask([box_a, box_b], size=128, image_size=128)
    mask = render_mask([Click(40, 52).box], size=128, image_size=128)   # mask[52, 40] == 1.0
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

VALUES = (1.0, 0.5)  # first object, second object
# the no-grounding control: a policy that reads a mask is given (and trained on) an all-zero one
NO_MASK = "none"


class ObjectNotFound(ValueError):
    """A queried object has no detection: the mask would silently lose it, so we refuse."""


@dataclass(frozen=True)
class Click:
    """A pixel (x, y) of the first frame given by a person (the paper's GUI click): the mask's dot
    itself, no detector. A zero-size box at the point, so it goes wherever a detection's box goes."""

    x: float
    y: float

    @property
    def box(self) -> tuple[float, float, float, float]:
        return (self.x, self.y, self.x, self.y)


def box_centre(box_xyxy) -> tuple[float, float]:
    x0, y0, x1, y1 = box_xyxy
    return (x0 + x1) / 2, (y0 + y1) / 2


def render_mask(boxes: list, size: int = 128, image_size: int = 128, names: list[str] | None = None) -> np.ndarray:
    """float32 (size, size): a dot at each box centre (boxes in pixels of an image_size image).

    A ``None`` box (object not found) raises :class:`ObjectNotFound` naming the object."""
    if len(boxes) > len(VALUES):
        raise ValueError(f"at most {len(VALUES)} objects per mask, got {len(boxes)}")
    mask = np.zeros((size, size), np.float32)
    scale = size / image_size
    for k in reversed(range(len(boxes))):  # the first object wins if two dots coincide
        if boxes[k] is None:
            who = names[k] if names else f"object {k}"
            raise ObjectNotFound(f"{who} was not found in the image; no mask can be made")
        cx, cy = box_centre(boxes[k])
        c = min(max(int(cx * scale), 0), size - 1)
        r = min(max(int(cy * scale), 0), size - 1)
        mask[r, c] = VALUES[k]
    return mask


def box_sizes(boxes: list, image_size: int) -> np.ndarray:
    """float32 (len(VALUES), 2): per mask value (first object, second) its box's width and height,
    as twice their share of the image (the units of the dot's position in [-1, 1]); zeros for an
    object that is not there (one-object skills, a not-found box, a click's zero-size box).

    The dot says where an object's box is centred, not how big it is, and the box centre of a tall
    object is far above the table: the size is what lets a policy (``PolicyConfig.box_tokens``)
    tell a soda can's grasp height from an apple's."""
    if len(boxes) > len(VALUES):
        raise ValueError(f"at most {len(VALUES)} objects per mask, got {len(boxes)}")
    out = np.zeros((len(VALUES), 2), np.float32)
    for k, b in enumerate(boxes):
        if b is not None:
            x0, y0, x1, y1 = b
            out[k] = (2 * max(x1 - x0, 0.0) / image_size, 2 * max(y1 - y0, 0.0) / image_size)
    return out


# ------------------------------------------------------------------ the paper's alternatives (ablations)
def render_box_mask(boxes: list, size: int = 128, image_size: int = 128) -> np.ndarray:
    """Filled boxes (value per object as for dots)."""
    mask = np.zeros((size, size), np.float32)
    s = size / image_size
    for k in reversed(range(len(boxes))):
        if boxes[k] is None:
            raise ObjectNotFound(f"object {k} was not found in the image; no mask can be made")
        x0, y0, x1, y1 = (int(round(v * s)) for v in boxes[k])
        mask[max(y0, 0) : max(y1, y0 + 1), max(x0, 0) : max(x1, x0 + 1)] = VALUES[k]
    return mask


def render_segmentation_mask(seg: np.ndarray, indices: list[int]) -> np.ndarray:
    """The objects' own pixels (from a segmentation image, e.g. the oracle's)."""
    mask = np.zeros(seg.shape, np.float32)
    for k in reversed(range(len(indices))):
        hit = seg == indices[k]
        if not hit.any():
            raise ObjectNotFound(f"object {indices[k]} is not visible; no mask can be made")
        mask[hit] = VALUES[k]
    return mask


def render_gaussian_mask(boxes: list, size: int = 128, image_size: int = 128, sigma: float = 3.0) -> np.ndarray:
    """A Gaussian blob (peak = the object's value) at each box centre."""
    mask = np.zeros((size, size), np.float32)
    yy, xx = np.mgrid[0:size, 0:size]
    s = size / image_size
    for k in reversed(range(len(boxes))):
        if boxes[k] is None:
            raise ObjectNotFound(f"object {k} was not found in the image; no mask can be made")
        cx, cy = (v * s for v in box_centre(boxes[k]))
        blob = VALUES[k] * np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * sigma**2))
        mask = np.maximum(mask, blob.astype(np.float32))
    return mask


def displace_box(box, seg_hit: np.ndarray | None, mode: str, rng: np.random.Generator, px_per_cm: float = 3.0):
    """The paper's mask-sensitivity study: move the dot.

    on_object: to a random pixel of the object (needs its segmentation pixels ``seg_hit``);
    near: off the object by less than 5 cm; far: off the object by more than 5 cm.
    Returns a zero-size box at the new point."""
    cx, cy = box_centre(box)
    if mode == "on_object":
        if seg_hit is None or not seg_hit.any():
            raise ValueError("on_object displacement needs the object's segmentation pixels")
        ys, xs = np.nonzero(seg_hit)
        j = rng.integers(len(xs))
        x, y = float(xs[j]) + 0.5, float(ys[j]) + 0.5
    elif mode in ("near", "far"):
        half = max(box[2] - box[0], box[3] - box[1]) / 2
        lo, hi = (half + 1, half + 5 * px_per_cm) if mode == "near" else (half + 5 * px_per_cm, half + 12 * px_per_cm)
        r, a = rng.uniform(lo, hi), rng.uniform(0, 2 * np.pi)
        x, y = cx + r * np.cos(a), cy + r * np.sin(a)
    else:
        raise ValueError(f"unknown displacement {mode!r}; valid: on_object, near, far")
    return (x, y, x, y)


MASK_KINDS = ("dot", "box", "gaussian", "segmentation")
