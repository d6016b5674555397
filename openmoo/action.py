"""The action space, below both the simulator and the policies: per-step bounds and the control rate.

    action = [dx, dy, dz, droll, dpitch, dyaw, gripper]   float32 (7,), plus a terminate flag

A change of the commanded gripper pose per control step (metres; a world-frame rotation vector in
radians) and the absolute jaw command (0 open, 1 closed). The simulator clips to these bounds; the
policies' tokenizer spreads its 256 bins over them.
"""

from __future__ import annotations

import numpy as np

CONTROL_HZ = 10
ACTION_DIMS = 7
ACTION_LOW = np.array([-0.03, -0.03, -0.03, -0.2, -0.2, -0.2, 0.0], dtype=np.float32)
ACTION_HIGH = np.array([0.03, 0.03, 0.03, 0.2, 0.2, 0.2, 1.0], dtype=np.float32)
ACTION_NAMES = ("dx", "dy", "dz", "droll", "dpitch", "dyaw", "gripper")
