"""What this machine's CPU does fast, read once.

bf16 autocast pays only where the CPU computes in bf16 (AMX or AVX-512 BF16): miniowl's image tower
runs 1.5-2x faster with it there, and about 90x slower where torch has to emulate it (measured on a
2-core AVX2 machine: 1,018 ms per 128x128 image against 11.5 ms in fp32). So the detectors default to
bf16 only where it is native.
"""

from __future__ import annotations

import functools
import os

_BF16_FLAGS = ("amx_bf16", "avx512_bf16")


@functools.cache
def fast_bf16() -> bool:
    """True where the CPU has bf16 instructions (Linux /proc/cpuinfo flags; elsewhere False, the
    safe default: fp32 is never slow). ``OPENMOO_BF16=1`` / ``0`` overrides the reading."""
    forced = os.environ.get("OPENMOO_BF16")
    if forced in ("0", "1"):
        return forced == "1"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("flags"):
                    return any(flag in line.split() for flag in _BF16_FLAGS)
    except OSError:
        pass
    return False
