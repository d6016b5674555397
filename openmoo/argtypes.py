"""argparse types for the command lines: a bad value is an error that names the flag and what it
expects (argparse adds the flag's name), never a traceback from deep inside."""

from __future__ import annotations

import argparse
import math


def _int_at_least(text: str, low: int, expected: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or value < low:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
    return value


def non_negative_int(text: str) -> int:
    """--seed and the like: numpy and gymnasium take only seeds >= 0."""
    return _int_at_least(text, 0, "a non-negative integer (0, 1, 2, ...)")


def positive_int(text: str) -> int:
    """Counts that must be at least 1 (--history, ...)."""
    return _int_at_least(text, 1, "a whole number >= 1")


def _float_above(text: str, low: float, strict: bool, expected: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = None
    if value is None or not math.isfinite(value) or value < low or (strict and value == low):
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
    return value


def non_negative_float(text: str) -> float:
    """Weights that may be 0 but not negative (--aux-goal, ...)."""
    return _float_above(text, 0.0, False, "a finite number >= 0")


def positive_float(text: str) -> float:
    """Weights that must be above 0 (--tall-weight, ...)."""
    return _float_above(text, 0.0, True, "a finite number > 0")


def name_weight(text: str) -> tuple[str, float]:
    """``NAME=W`` (--skill-weight): a name and a weight above 0 (the caller checks the name)."""
    name, sep, weight = text.partition("=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(f"expected SKILL=W such as place_upright=2, got {text!r}")
    return name.strip(), _float_above(weight, 0.0, True, f"a finite number > 0 after {name.strip()}=")


def non_empty(example: str):
    """A text argument that must say something, e.g. a detector query."""

    def check(text: str) -> str:
        if not text.strip():
            raise argparse.ArgumentTypeError(f"empty; give one such as {example!r}")
        return text

    return check


def pixel_point(text: str) -> tuple[float, float]:
    """--click X,Y: a pixel of the first frame, x to the right and y down from its top-left corner
    (whether it lies inside the image is checked where the image size is known)."""
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        x = y = math.nan
    if not (math.isfinite(x) and math.isfinite(y) and x >= 0 and y >= 0):
        raise argparse.ArgumentTypeError(f"expected a pixel X,Y (two numbers >= 0, x right and y down from the top-left corner, "
                                         f"e.g. 64,80), got {text!r}")
    return x, y
