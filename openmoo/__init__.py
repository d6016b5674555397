"""openmoo: open-world object manipulation with a detector-made object mask (MOO, Stone et al. 2023)."""

import os

# Headless rendering by default; must be set before mujoco is first imported.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
