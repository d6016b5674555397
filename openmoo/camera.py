"""The fixed head camera, below both the simulator (which places it) and the policies (which may
project the gripper into the image, since the camera never moves).

    u, v = project(np.array([[0.0, 0.03, 0.0]]), image_size=128)[0]    # pixel (column, row)

Frames: metres, table top at z = 0, +x to the right of the camera, +y away from it. Pixels: u to
the right, v down, (0, 0) the top-left corner of the image, as in the rendered frames.
"""

from __future__ import annotations

import math

import numpy as np

CAMERA_POS = np.array([0.0, -0.42, 0.62])
CAMERA_LOOKAT = np.array([0.0, 0.03, 0.0])
CAMERA_FOVY = 45.0  # vertical field of view, degrees


def camera_axes(pos: np.ndarray = CAMERA_POS, lookat: np.ndarray = CAMERA_LOOKAT) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit vectors (right, up, forward) of a camera at ``pos`` looking at ``lookat`` with no roll."""
    fwd = lookat - pos
    fwd = fwd / np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right = right / np.linalg.norm(right)
    up = np.cross(right, fwd)
    return right, up, fwd


def projection(image_size: int) -> tuple[np.ndarray, np.ndarray, float]:
    """(3 x 3 rows right/up/forward, camera position, focal length in pixels) of the head camera."""
    right, up, fwd = camera_axes()
    return np.stack([right, up, fwd]), CAMERA_POS.copy(), (image_size / 2) / math.tan(math.radians(CAMERA_FOVY) / 2)


def project(points: np.ndarray, image_size: int = 128) -> np.ndarray:
    """World points (N, 3) -> pixel coordinates (N, 2) = (u, v) in an image_size x image_size frame."""
    rot, pos, f = projection(image_size)
    c = (np.asarray(points, dtype=np.float64) - pos) @ rot.T  # (N, 3): right, up, depth
    return np.stack([image_size / 2 + f * c[:, 0] / c[:, 2], image_size / 2 - f * c[:, 1] / c[:, 2]], 1)
