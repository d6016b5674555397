"""MJCF generation: table, parallel-jaw gripper on a mocap body, head camera, and the objects of
one scene. A fresh model is compiled per scene (1-2 ms for these primitive scenes), so unused
catalog objects never slow the physics.

Frames and units: metres, table top at z = 0, +x to the right of the camera, +y away from it.
The gripper's frame origin is its tool centre point (TCP), midway between the fingertip pads; with
the identity orientation the fingers point down (-z) and the jaw closes along x.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from openmoo.camera import CAMERA_FOVY, CAMERA_LOOKAT, CAMERA_POS, camera_axes
from openmoo.catalog import ObjectSpec
from openmoo.catalog.shapes import rgba
from openmoo.sim.variants import Variant

TIMESTEP = 0.002
TABLE_HALF = (0.45, 0.35)
WORKSPACE_LO = np.array([-0.22, -0.14, 0.0])  # where objects are placed (x, y)
WORKSPACE_HI = np.array([0.22, 0.16, 0.0])

FINGER_OPEN = 0.05  # each finger's travel from the centre: jaw gap up to 2 * 0.05 = 0.10 m
FINGER_HALF = (0.006, 0.011, 0.0325)  # finger box half sizes (thickness, width, length)
FINGER_Z = 0.0125  # finger centre above the TCP (tips 2 cm below the TCP)
PALM_Z = 0.057  # palm centre above the TCP (palm underside 4.5 cm above the TCP)
GRIPPER_KP = 300.0


@dataclass
class PlacedObject:
    spec: ObjectSpec
    pos: np.ndarray  # body origin, world
    quat: np.ndarray  # w, x, y, z


def _f(v) -> str:
    return " ".join(f"{float(x):.6g}" for x in np.atleast_1d(v))


def _camera_axes(pos: np.ndarray, lookat: np.ndarray) -> str:
    right, up, _ = camera_axes(pos, lookat)
    return _f(np.concatenate([right, up]))


def _gripper_xml(pos, quat) -> str:
    fx, fy, fz = FINGER_HALF
    finger_geom = (
        'type="box" size="{fx} {fy} {fz}" pos="{x} 0 {z}" rgba="0.2 0.2 0.22 1" '
        'friction="2 0.03 0.001" condim="4" mass="0.05"'
    )
    left = finger_geom.format(fx=fx, fy=fy, fz=fz, x=fx, z=FINGER_Z)
    right = finger_geom.format(fx=fx, fy=fy, fz=fz, x=-fx, z=FINGER_Z)
    return f"""
    <body name="hand_target" mocap="true" pos="{_f(pos)}" quat="{_f(quat)}"/>
    <body name="hand" pos="{_f(pos)}" quat="{_f(quat)}" gravcomp="1">
      <freejoint name="hand_free"/>
      <site name="tcp" pos="0 0 0" size="0.004" rgba="1 0 0 0"/>
      <geom name="palm" type="box" size="0.064 0.022 0.012" pos="0 0 {PALM_Z}" rgba="0.3 0.3 0.33 1" mass="0.3"/>
      <geom name="wrist" type="cylinder" size="0.022 0.05" pos="0 0 {PALM_Z + 0.06}" rgba="0.85 0.85 0.87 1"
            contype="0" conaffinity="0" mass="0.05"/>
      <geom name="forearm" type="cylinder" size="0.028 0.12" pos="0 0 {PALM_Z + 0.23}" rgba="0.92 0.92 0.94 1"
            contype="0" conaffinity="0" mass="0.05"/>
      <body name="finger_l" gravcomp="1">
        <joint name="finger_l" type="slide" axis="1 0 0" range="0 {FINGER_OPEN}" damping="8" armature="0.01"/>
        <geom name="finger_l" {left}/>
      </body>
      <body name="finger_r" gravcomp="1">
        <joint name="finger_r" type="slide" axis="-1 0 0" range="0 {FINGER_OPEN}" damping="8" armature="0.01"/>
        <geom name="finger_r" {right}/>
      </body>
    </body>"""


def _object_xml(i: int, obj: PlacedObject) -> str:
    shape = obj.spec.shape
    # Uniform density over the colliding geoms, so the centre of mass is where the shape says.
    density = obj.spec.mass / sum(g.volume for g in shape.geoms if g.collide)
    lines = [f'    <body name="obj{i}" pos="{_f(obj.pos)}" quat="{_f(obj.quat)}">', f'      <freejoint name="obj{i}"/>']
    for k, g in enumerate(shape.geoms):
        attrs = f'name="obj{i}_g{k}" type="{g.type}" size="{_f(g.size)}" pos="{_f(g.pos)}" euler="{_f(g.euler)}" rgba="{_f(rgba(g.color))}"'
        if g.collide and g.type == "sphere":  # rolling friction, so balls and fruit do not roll off the table
            attrs += f' density="{density:.6g}" friction="{obj.spec.friction} 0.02 0.003" condim="6"'
        elif g.collide:
            attrs += f' density="{density:.6g}" friction="{obj.spec.friction} 0.02 0.001" condim="4"'
        else:
            attrs += ' contype="0" conaffinity="0" mass="0"'
        lines.append(f"      <geom {attrs}/>")
    lines.append("    </body>")
    return "\n".join(lines)


def build_mjcf(
    objects: list[PlacedObject], variant: Variant, hand_pos, hand_quat, image_size: int = 128, shadowsize: int = 256
) -> str:
    """The whole scene as an MJCF string."""
    t = variant.table
    tx, ty = TABLE_HALF
    bg, fl = variant.background, variant.floor
    objects_xml = "\n".join(_object_xml(i, o) for i, o in enumerate(objects))
    return f"""<mujoco model="openmoo_tabletop">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{TIMESTEP}" cone="elliptic" impratio="10" integrator="implicitfast"/>
  <visual>
    <global offwidth="{image_size}" offheight="{image_size}"/>
    <quality shadowsize="{shadowsize}" offsamples="0"/>
    <headlight ambient="{_f(variant.ambient)}" diffuse="0.25 0.25 0.25" specular="0 0 0"/>
    <map znear="0.01" zfar="10"/>
  </visual>
  <asset>
    <texture name="table" type="2d" builtin="{t.builtin}" rgb1="{_f(t.rgb1)}" rgb2="{_f(t.rgb2)}" mark="{t.mark}"
             markrgb="{_f(t.markrgb)}" random="{t.random}" width="{t.size}" height="{t.size}"/>
    <material name="table" texture="table" texrepeat="{_f(t.repeat)}" specular="0.1" shininess="0.1"/>
  </asset>
  <default>
    <geom condim="4" friction="1.0 0.02 0.001" solref="0.01 1"/>
  </default>
  <worldbody>
    <light name="key" directional="true" dir="{_f(variant.light_dir)}" diffuse="{_f(variant.light_diffuse)}"
           specular="0.1 0.1 0.1" castshadow="true"/>
    <camera name="head" pos="{_f(CAMERA_POS)}" xyaxes="{_camera_axes(CAMERA_POS, CAMERA_LOOKAT)}" fovy="{CAMERA_FOVY}"/>
    <geom name="table" type="box" size="{tx} {ty} 0.025" pos="0 0 -0.025" material="table" friction="1.0 0.02 0.001"/>
    <geom name="floor" type="plane" size="3 3 0.1" pos="0 0 -0.75" rgba="{_f(fl)} 1" contype="0" conaffinity="0"/>
    <geom name="wall" type="box" size="3 0.01 1.5" pos="0 0.9 0" rgba="{_f(bg)} 1" contype="0" conaffinity="0"/>
{_gripper_xml(hand_pos, hand_quat)}
{objects_xml}
  </worldbody>
  <equality>
    <weld body1="hand_target" body2="hand" solref="0.01 1"/>
    <joint joint1="finger_r" joint2="finger_l" polycoef="0 1 0 0 0" solref="0.005 1"/>
  </equality>
  <actuator>
    <position name="gripper" joint="finger_l" kp="{GRIPPER_KP}" ctrlrange="0 {FINGER_OPEN}" forcerange="-20 20"/>
  </actuator>
</mujoco>
"""
