"""Privileged view of a compiled scene: object poses, the hand, contacts. Used by the success
predicates and the scripted expert (never by a policy)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from openmoo.catalog.shapes import Shape
from openmoo.sim.geometry import quat_to_mat
from openmoo.sim.scene import FINGER_OPEN, PlacedObject

UPRIGHT_COS = np.cos(np.deg2rad(20))  # within 20 degrees of vertical counts as upright
ON_SIDE_COS = np.cos(np.deg2rad(60))  # tilted more than 60 degrees counts as on its side


@dataclass
class ObjectState:
    pos: np.ndarray
    quat: np.ndarray
    rot: np.ndarray  # 3x3
    shape: Shape

    def to_world(self, p_local) -> np.ndarray:
        return self.pos + self.rot @ np.asarray(p_local, dtype=float)

    @property
    def up(self) -> np.ndarray:
        return self.rot @ np.asarray(self.shape.upright_axis)

    @property
    def up_cos(self) -> float:
        return float(self.up[2])

    def corners(self) -> np.ndarray:
        return self.pos + self.shape.corners() @ self.rot.T

    @property
    def bottom_z(self) -> float:
        return float(self.corners()[:, 2].min())

    @property
    def top_z(self) -> float:
        return float(self.corners()[:, 2].max())


class World:
    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, objects: list[PlacedObject]):
        self.model, self.data, self.objects = model, data, objects
        self._qadr = [model.jnt_qposadr[model.joint(f"obj{i}").id] for i in range(len(objects))]
        self._obj_bodies = [model.body(f"obj{i}").id for i in range(len(objects))]
        self._finger_geoms = (model.geom("finger_l").id, model.geom("finger_r").id)
        self._hand_geoms = {model.geom(n).id for n in ("palm", "finger_l", "finger_r")}
        self._table = model.geom("table").id
        self.geom_object = np.full(model.ngeom, -1, dtype=np.int32)  # geom id -> object index
        for i, b in enumerate(self._obj_bodies):
            self.geom_object[model.geom_bodyid == b] = i
        self._tcp = model.site("tcp").id
        self._finger_q = model.jnt_qposadr[model.joint("finger_l").id]

    def obj(self, i: int) -> ObjectState:
        a = self._qadr[i]
        q = self.data.qpos[a + 3 : a + 7].copy()
        return ObjectState(self.data.qpos[a : a + 3].copy(), q, quat_to_mat(q), self.objects[i].spec.shape)

    @property
    def tcp_pos(self) -> np.ndarray:
        return self.data.site_xpos[self._tcp].copy()

    @property
    def tcp_rot(self) -> np.ndarray:
        return self.data.site_xmat[self._tcp].reshape(3, 3).copy()

    @property
    def gripper_gap(self) -> float:
        """Distance between the finger pads (m), 0 closed, 0.10 fully open."""
        return float(2 * self.data.qpos[self._finger_q])

    def contacts(self, i: int) -> set[str]:
        """Which of 'finger_l', 'finger_r', 'palm', 'table', 'other' object i touches."""
        out = set()
        names = {self._finger_geoms[0]: "finger_l", self._finger_geoms[1]: "finger_r"}
        for c in self.data.contact[: self.data.ncon]:
            g1, g2 = c.geom1, c.geom2
            for a, b in ((g1, g2), (g2, g1)):
                if self.geom_object[a] != i:
                    continue
                if b in names:
                    out.add(names[b])
                elif b in self._hand_geoms:
                    out.add("palm")
                elif b == self._table:
                    out.add("table")
                elif self.geom_object[b] >= 0 and self.geom_object[b] != i:
                    out.add("other")
        return out

    def is_grasped(self, i: int) -> bool:
        c = self.contacts(i)
        return "finger_l" in c and "finger_r" in c and 0.002 < self.gripper_gap < 2 * FINGER_OPEN - 0.004

    def hand_touches(self, i: int) -> bool:
        return bool(self.contacts(i) & {"finger_l", "finger_r", "palm"})

    def resting(self, i: int, tol: float = 0.02) -> bool:
        """On the table (or on another object) and not in the hand."""
        return not self.hand_touches(i) and float(np.linalg.norm(self.obj_velocity(i))) < 0.05

    def obj_velocity(self, i: int) -> np.ndarray:
        a = self.model.jnt_dofadr[self.model.joint(f"obj{i}").id]
        return self.data.qvel[a : a + 3].copy()

    # -- constructing states (tests, analysis): set poses directly, then recompute contacts
    def set_obj_pose(self, i: int, pos, quat=None) -> None:
        a = self._qadr[i]
        self.data.qpos[a : a + 3] = pos
        if quat is not None:
            self.data.qpos[a + 3 : a + 7] = np.asarray(quat) / np.linalg.norm(quat)
        dof = self.model.jnt_dofadr[self.model.joint(f"obj{i}").id]
        self.data.qvel[dof : dof + 6] = 0
        mujoco.mj_forward(self.model, self.data)

    def set_hand(self, pos, quat=(1.0, 0.0, 0.0, 0.0), gap: float = 2 * FINGER_OPEN) -> None:
        a = self.model.jnt_qposadr[self.model.joint("hand_free").id]
        self.data.qpos[a : a + 3], self.data.qpos[a + 3 : a + 7] = pos, quat
        self.data.mocap_pos[0], self.data.mocap_quat[0] = pos, quat
        for j in ("finger_l", "finger_r"):
            self.data.qpos[self.model.jnt_qposadr[self.model.joint(j).id]] = gap / 2
        mujoco.mj_forward(self.model, self.data)

    def physics_ok(self) -> str | None:
        """None when the simulation is sane, else the reason it is not."""
        if not np.all(np.isfinite(self.data.qpos)) or not np.all(np.isfinite(self.data.qvel)):
            return "physics blow-up (NaN in state)"
        # MuJoCo resets the state itself when it meets NaN/huge values; its warning counters remember.
        for kind in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQACC):
            if self.data.warning[kind].number > 0:
                return "physics blow-up (NaN or huge value in state; MuJoCo reset the simulation)"
        for i in range(len(self.objects)):
            p = self.obj(i).pos
            if abs(p[0]) > 0.6 or abs(p[1]) > 0.5 or p[2] < -0.15 or p[2] > 1.0:
                return f"object {self.objects[i].spec.name!r} left the workspace at {np.round(p, 3).tolist()}"
        return None
