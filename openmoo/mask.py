"""Object masks: the policy's only view of *which* objects the instruction means.

The paper's representation: one channel at the policy's image size, 1.0 at the centre pixel of
the first object's best box, 0.5 at the second's, 0 elsewhere.

    mask = render_mask([box_a, box_b], size=128, image_size=128)
"""

from __future__ import annotations

import numpy as np

VALUES = (1.0, 0.5)  # first object, second object


class ObjectNotFound(ValueError):
    """A queried object has no detection: the mask would silently lose it, so we refuse."""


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
