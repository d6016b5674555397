"""RT-1's action tokenizer: 256 uniform bins per action dimension within the action space's bounds (``openmoo.action``), plus a
terminate token.

Bin ``i`` of a dimension with bounds [lo, hi] stands for ``lo + i * (hi - lo) / 255``, so the bounds
themselves (and 0 for the symmetric translation/rotation ranges, up to half a bin) are exact:
``decode(encode(a))`` is within half a bin of ``a``, and ``encode(decode(t)) == t`` exactly.
"""

from __future__ import annotations

import numpy as np

from openmoo.action import ACTION_DIMS, ACTION_HIGH, ACTION_LOW

BINS = 256
TERMINATE_CLASSES = 2


class ActionTokenizer:
    def __init__(self, low=ACTION_LOW, high=ACTION_HIGH, bins: int = BINS):
        self.low = np.asarray(low, dtype=np.float64)
        self.high = np.asarray(high, dtype=np.float64)
        if self.low.shape != (ACTION_DIMS,) or np.any(self.high <= self.low):
            raise ValueError("bounds must be 7 values each with high > low")
        self.bins = bins
        self.step = (self.high - self.low) / (bins - 1)

    def encode(self, action: np.ndarray) -> np.ndarray:
        """float (..., 7) -> int64 (..., 7) in [0, bins)."""
        a = np.clip(np.asarray(action, dtype=np.float64), self.low, self.high)
        return np.rint((a - self.low) / self.step).astype(np.int64)

    def decode(self, tokens: np.ndarray) -> np.ndarray:
        """int (..., 7) -> float32 (..., 7)."""
        t = np.asarray(tokens)
        if t.min(initial=0) < 0 or t.max(initial=0) >= self.bins:
            raise ValueError(f"action tokens must lie in [0, {self.bins})")
        return (self.low + t * self.step).astype(np.float32)
