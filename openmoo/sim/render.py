"""Offscreen rendering with one GL context per process.

``mujoco.Renderer`` creates a new GL context for every model, which costs ~60 ms on llvmpipe; a
fresh model is compiled for every scene here, so the context is made once and only the (cheap,
~3 ms) MuJoCo render context is made per model.

``rgb(..., decorate=f)`` calls ``f(scene)`` after the model's geoms are in the ``mujoco.MjvScene``
and before drawing, so a caller can append geoms that are not in the model (the pointing person's
arm, :mod:`openmoo.pointing`); without it a frame is drawn exactly as always.
"""

from __future__ import annotations

import os
from collections.abc import Callable

import mujoco
import numpy as np

Decorate = Callable[[mujoco.MjvScene], None]  # appends geoms (mjv_initGeom, scene.ngeom += 1) to a frame's scene
_GL = None
_GL_PID = None


def _gl_context():
    global _GL, _GL_PID
    if _GL is not None and _GL_PID != os.getpid():
        # an EGL context does not survive fork: the child would hang on its first render
        raise RuntimeError("this process was forked from one that had already rendered, and an OpenGL context does not survive "
                           "fork: start worker processes with the spawn method (multiprocessing.get_context('spawn'), or "
                           "gymnasium.make_vec(..., vectorization_mode='async', vector_kwargs={'context': 'spawn'}))")
    if _GL is None:
        from mujoco.rendering.classic import gl_context

        if gl_context.GLContext is None:
            raise RuntimeError("no OpenGL backend: set MUJOCO_GL=egl (or osmesa) before importing mujoco")
        _GL, _GL_PID = gl_context.GLContext(64, 64), os.getpid()
    _GL.make_current()
    return _GL


class FrameRenderer:
    """RGB and per-geom segmentation from a named camera (or an MjvCamera)."""

    def __init__(self, model: mujoco.MjModel, size: int):
        _gl_context()
        self.model, self.size = model, size
        self.scene = mujoco.MjvScene(model, maxgeom=4 * model.ngeom + 100)
        self.option = mujoco.MjvOption()
        self.ctx = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_50.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self.ctx)
        self.rect = mujoco.MjrRect(0, 0, size, size)
        self._cams: dict = {}

    def _camera(self, camera) -> mujoco.MjvCamera:
        if isinstance(camera, mujoco.MjvCamera):
            return camera
        if camera not in self._cams:
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
            cam.fixedcamid = self.model.camera(camera).id
            self._cams[camera] = cam
        return self._cams[camera]

    def _draw(self, data: mujoco.MjData, camera, shadows: bool, segment: bool, decorate: Decorate | None = None) -> np.ndarray:
        _gl_context()
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self.ctx)  # several contexts share the GL context
        mujoco.mjv_updateScene(self.model, data, self.option, None, self._camera(camera), mujoco.mjtCatBit.mjCAT_ALL.value, self.scene)
        if decorate is not None:  # the next mjv_updateScene starts the scene afresh: nothing added here outlives this frame
            decorate(self.scene)
        self.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
        self.scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = segment
        self.scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = segment
        mujoco.mjr_render(self.rect, self.scene, self.ctx)
        buf = np.empty((self.size, self.size, 3), np.uint8)
        mujoco.mjr_readPixels(buf, None, self.rect, self.ctx)
        return buf[::-1]

    def rgb(self, data: mujoco.MjData, camera="head", shadows: bool = False, decorate: Decorate | None = None) -> np.ndarray:
        return np.ascontiguousarray(self._draw(data, camera, shadows, False, decorate))

    def geom_ids(self, data: mujoco.MjData, camera="head") -> np.ndarray:
        """int32 (H, W): the model geom id seen at each pixel, -1 for none."""
        img = self._draw(data, camera, False, True).astype(np.uint32)
        segid = img[..., 0] + (img[..., 1] << 8) + (img[..., 2] << 16)  # 0 = background, else scene geom index + 1
        lut = np.full(self.scene.ngeom + 1, -1, np.int32)
        for k in range(self.scene.ngeom):
            g = self.scene.geoms[k]
            if g.segid >= 0 and g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                lut[g.segid + 1] = g.objid
        return lut[np.minimum(segid, self.scene.ngeom)]

    def close(self) -> None:
        if self.ctx is not None:
            _gl_context()
            self.ctx.free()
            self.ctx = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
