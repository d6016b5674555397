"""The oracle backend: ground-truth boxes from a segmentation image (an upper bound on any
detector, and what a GUI click resolves to). It takes a segmentation image and object indices,
not the env."""

from __future__ import annotations

import numpy as np

NAME = "oracle"
VERSION = "1"


def boxes_from_segmentation(seg: np.ndarray, indices: list[int]) -> list[tuple[float, float, float, float] | None]:
    """Pixel box (x0, y0, x1, y1) of each object index in ``seg`` (int, -1 background); None if absent."""
    out = []
    for i in indices:
        ys, xs = np.nonzero(seg == i)
        out.append(None if len(xs) == 0 else (float(xs.min()), float(ys.min()), float(xs.max() + 1), float(ys.max() + 1)))
    return out
