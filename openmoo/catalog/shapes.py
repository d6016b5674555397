"""Procedural object builders: primitives and composites with colours and simple patterns.

Every builder returns a :class:`Shape` in the object's own frame, with the table under it at
``z = 0`` when the object stands in its natural pose (local +z up). A shape knows:

- its geoms (MuJoCo primitives; bands, stripes and labels are visual-only geoms so they do not
  change contact),
- its bounding box, from which the scene builder places it and the expert plans grasp heights,
- where a parallel-jaw gripper should close on it (``grasp_point`` and ``grasp_axis`` in the object
  frame; ``None`` axis means "any horizontal direction", e.g. spheres and upright cylinders),
- for containers, the interior (``container``: inner half extents or radius, floor and rim heights).

Builders are registered in :data:`BUILDERS` by name; the catalog file names a builder per category
and gives its parameters. Users add a builder with :func:`register_builder`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from openmoo.catalog.colours import PALETTE, hex_rgb

# Named colours (RGB in [0, 1], as MuJoCo takes them); the catalog refers to colours by these names.
# The first 19 are the catalog's own; the rest come from the measured palette (colours.PALETTE).
CATALOG_COLORS: dict[str, tuple[float, float, float]] = {
    "red": (0.85, 0.08, 0.08),
    "dark_red": (0.5, 0.04, 0.06),
    "orange": (1.0, 0.48, 0.05),
    "yellow": (0.98, 0.86, 0.1),
    "green": (0.12, 0.68, 0.18),
    "dark_green": (0.05, 0.35, 0.1),
    "lime": (0.6, 0.9, 0.15),
    "blue": (0.1, 0.28, 0.9),
    "light_blue": (0.45, 0.75, 0.98),
    "purple": (0.5, 0.15, 0.72),
    "pink": (0.98, 0.45, 0.7),
    "brown": (0.45, 0.26, 0.1),
    "tan": (0.82, 0.66, 0.42),
    "black": (0.06, 0.06, 0.07),
    "gray": (0.5, 0.5, 0.52),
    "silver": (0.78, 0.79, 0.82),
    "white": (0.95, 0.95, 0.93),
    "gold": (0.9, 0.7, 0.15),
    "cream": (0.96, 0.9, 0.75),
}
COLORS: dict[str, tuple[float, float, float]] = CATALOG_COLORS | {n: hex_rgb(h) for n, (h, _) in PALETTE.items() if n not in CATALOG_COLORS}


def rgba(color: str, alpha: float = 1.0) -> tuple[float, float, float, float]:
    try:
        r, g, b = COLORS[color]
    except KeyError:
        raise ValueError(f"unknown colour {color!r}; known colours: {', '.join(sorted(COLORS))}") from None
    return (r, g, b, alpha)


@dataclass(frozen=True)
class Geom:
    """One MuJoCo primitive in the object frame. ``size`` follows MJCF conventions."""

    type: str  # box | sphere | cylinder | capsule | ellipsoid
    size: tuple[float, ...]
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    euler: tuple[float, float, float] = (0.0, 0.0, 0.0)  # radians, MuJoCo's default "xyz" sequence
    color: str = "gray"
    collide: bool = True

    @property
    def volume(self) -> float:
        s = self.size
        if self.type == "box":
            return 8 * s[0] * s[1] * s[2]
        if self.type == "sphere":
            return 4 / 3 * math.pi * s[0] ** 3
        if self.type == "cylinder":
            return math.pi * s[0] ** 2 * 2 * s[1]
        if self.type == "capsule":
            return math.pi * s[0] ** 2 * 2 * s[1] + 4 / 3 * math.pi * s[0] ** 3
        if self.type == "ellipsoid":
            return 4 / 3 * math.pi * s[0] * s[1] * s[2]
        raise ValueError(f"unknown geom type {self.type!r}")

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """Conservative axis-aligned bounding box (lo, hi) in the object frame."""
        s = self.size
        if self.type == "box" or self.type == "ellipsoid":
            half = np.array(s[:3])
        elif self.type == "sphere":
            half = np.array([s[0]] * 3)
        elif self.type == "cylinder":
            half = np.array([s[0], s[0], s[1]])
        elif self.type == "capsule":
            half = np.array([s[0], s[0], s[1] + s[0]])
        else:
            raise ValueError(f"unknown geom type {self.type!r}")
        rot = euler_to_matrix(self.euler)
        ext = np.abs(rot) @ half
        if self.type in ("sphere",):
            ext = half
        p = np.array(self.pos)
        return p - ext, p + ext


@dataclass(frozen=True)
class Container:
    """Interior of a receptacle, in the object frame: a disc (radius) or a box (half_xy)."""

    floor: float
    rim: float
    radius: float | None = None
    half_xy: tuple[float, float] | None = None


def collision_proxies(geoms: list[Geom]) -> list[Geom]:
    """Replace colliding ellipsoids by a visual ellipsoid plus a capsule or box that collides.

    MuJoCo's general convex collider jitters for ellipsoids resting on a box (objects creep and get
    launched); capsule and box contacts are analytic and stable."""
    out = []
    for g in geoms:
        if g.type != "ellipsoid" or not g.collide:
            out.append(g)
            continue
        out.append(Geom("ellipsoid", g.size, g.pos, g.euler, g.color, collide=False))
        r = np.array(g.size)
        axis = int(np.argmax(r))
        small = np.delete(r, axis)
        if small.min() / small.max() > 0.75:  # round cross-section: a capsule along the long axis
            rad = float(small.mean())
            euler = {0: ALONG_X, 1: ALONG_Y, 2: (0.0, 0.0, 0.0)}[axis]
            rot = euler_to_matrix(g.euler) @ euler_to_matrix(euler)
            out.append(Geom("capsule", (rad, max(float(r[axis]) - rad, 1e-4)), g.pos, _matrix_to_euler(rot), g.color))
        else:  # flat: a box, full height so the object rests at the same level
            out.append(Geom("box", (r[0] * 0.8, r[1] * 0.8, r[2]), g.pos, g.euler, g.color))
    return out


def _matrix_to_euler(m: np.ndarray) -> tuple[float, float, float]:
    """Inverse of euler_to_matrix (intrinsic x-y-z)."""
    ay = math.asin(max(-1.0, min(1.0, m[0, 2])))
    ax = math.atan2(-m[1, 2], m[2, 2])
    az = math.atan2(-m[0, 1], m[0, 0])
    return (ax, ay, az)


@dataclass
class Shape:
    geoms: list[Geom]
    grasp_point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    grasp_axis: tuple[float, float, float] | None = None  # object-frame direction the jaw closes along
    container: Container | None = None
    upright_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    lo: np.ndarray = field(init=False)
    hi: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.geoms = collision_proxies(self.geoms)
        boxes = [g.aabb() for g in self.geoms if g.collide] or [g.aabb() for g in self.geoms]
        self.lo = np.min([b[0] for b in boxes], axis=0)
        self.hi = np.max([b[1] for b in boxes], axis=0)

    def corners(self) -> np.ndarray:
        """The 8 corners of the bounding box, object frame, (8, 3)."""
        lo, hi = self.lo, self.hi
        return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])

    @property
    def half_extents(self) -> np.ndarray:
        return (self.hi - self.lo) / 2

    @property
    def footprint_radius(self) -> float:
        """Radius of the smallest origin-centred disc holding the xy footprint."""
        return float(np.hypot(max(abs(self.lo[0]), abs(self.hi[0])), max(abs(self.lo[1]), abs(self.hi[1]))))

    @property
    def height(self) -> float:
        return float(self.hi[2] - self.lo[2])


def euler_to_matrix(euler: tuple[float, float, float]) -> np.ndarray:
    """Rotation matrix for MuJoCo's default intrinsic x-y-z Euler sequence."""
    ax, ay, az = euler
    cx, sx, cy, sy, cz, sz = math.cos(ax), math.sin(ax), math.cos(ay), math.sin(ay), math.cos(az), math.sin(az)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rx @ ry @ rz


ALONG_X = (0.0, math.pi / 2, 0.0)  # euler that lays a cylinder/capsule's axis along local x
ALONG_Y = (math.pi / 2, 0.0, 0.0)
Y_AXIS = (0.0, 1.0, 0.0)
X_AXIS = (1.0, 0.0, 0.0)


# ----------------------------------------------------------------------------------------------
# Builders. Each takes keyword parameters from the catalog (colours by name, sizes in metres,
# already multiplied by the object's size scale) and returns a Shape.
# ----------------------------------------------------------------------------------------------


def can(r=0.033, h=0.12, color="red", label="white", top="silver") -> Shape:
    return Shape(
        [
            Geom("cylinder", (r, h / 2), (0, 0, h / 2), color=color),
            Geom("cylinder", (r * 1.04, h * 0.17), (0, 0, h * 0.5), color=label, collide=False),
            Geom("cylinder", (r * 0.85, 0.003), (0, 0, h), color=top, collide=False),
        ],
        grasp_point=(0, 0, h / 2),
    )


def bottle(r=0.032, h=0.2, color="green", cap="white", label="white", neck=0.45) -> Shape:
    body = h * 0.62
    shoulder = h * 0.1
    neck_len = h * 0.22
    neck_r = r * neck
    return Shape(
        [
            Geom("cylinder", (r, body / 2), (0, 0, body / 2), color=color),
            Geom("cylinder", (r * 0.72, shoulder / 2), (0, 0, body + shoulder / 2), color=color),
            Geom("cylinder", (neck_r, neck_len / 2), (0, 0, body + shoulder + neck_len / 2), color=color),
            Geom("cylinder", (neck_r * 1.25, h * 0.03), (0, 0, h - h * 0.03), color=cap),
            Geom("cylinder", (r * 1.04, body * 0.22), (0, 0, body * 0.5), color=label, collide=False),
        ],
        grasp_point=(0, 0, body * 0.55),
    )


def container_bowl(r=0.085, h=0.05, t=0.006, color="blue", inner="white", segments=14) -> Shape:
    geoms = [Geom("cylinder", (r * 0.7, t / 2), (0, 0, t / 2), color=inner)]
    wall_r = r - t / 2
    half_w = math.pi * wall_r / segments * 1.08
    for k in range(segments):
        a = 2 * math.pi * k / segments
        geoms.append(
            Geom("box", (t / 2, half_w, h / 2), (wall_r * math.cos(a), wall_r * math.sin(a), h / 2), (0, 0, a), color=color)
        )
    return Shape(geoms, grasp_point=(0, 0, h / 2), container=Container(floor=t, rim=h, radius=r - t))


def container_bin(sx=0.085, sy=0.065, h=0.06, t=0.006, color="gray", stripe=None) -> Shape:
    geoms = [
        Geom("box", (sx, sy, t / 2), (0, 0, t / 2), color=color),
        Geom("box", (t / 2, sy, h / 2), (sx - t / 2, 0, h / 2), color=color),
        Geom("box", (t / 2, sy, h / 2), (-sx + t / 2, 0, h / 2), color=color),
        Geom("box", (sx, t / 2, h / 2), (0, sy - t / 2, h / 2), color=color),
        Geom("box", (sx, t / 2, h / 2), (0, -sy + t / 2, h / 2), color=color),
    ]
    if stripe:  # woven look: bands around the outside
        for z in (h * 0.3, h * 0.7):
            geoms.append(Geom("box", (sx + 0.001, sy + 0.001, h * 0.07), (0, 0, z), color=stripe, collide=False))
    return Shape(geoms, grasp_point=(0, 0, h / 2), container=Container(floor=t, rim=h, half_xy=(sx - t, sy - t)))


def ball(r=0.033, color="green", seam=None) -> Shape:
    geoms = [Geom("sphere", (r,), (0, 0, r), color=color)]
    if seam:
        geoms.append(Geom("cylinder", (r * 1.01, 0.0025), (0, 0, r), (0.5, 0, 0), color=seam, collide=False))
        geoms.append(Geom("cylinder", (r * 1.01, 0.0025), (0, 0, r), (-0.5, 0, 0), color=seam, collide=False))
    return Shape(geoms, grasp_point=(0, 0, r))


def fruit(r=0.036, color="red", stem="brown", leaf="green", squash=1.0) -> Shape:
    rz = r * squash
    geoms = [
        Geom("ellipsoid", (r, r, rz), (0, 0, rz), color=color),
        Geom("cylinder", (0.0025, 0.008), (0, 0, 2 * rz + 0.004), color=stem, collide=False),
    ]
    if leaf:
        geoms.append(Geom("ellipsoid", (0.011, 0.005, 0.002), (0.009, 0, 2 * rz + 0.002), (0, -0.4, 0), color=leaf, collide=False))
    return Shape(geoms, grasp_point=(0, 0, rz))


def ellipsoid(rx=0.03, ry=0.022, rz=0.022, color="yellow", tip=None) -> Shape:
    geoms = [Geom("ellipsoid", (rx, ry, rz), (0, 0, rz), color=color)]
    if tip:
        geoms.append(Geom("sphere", (rz * 0.3,), (rx * 0.95, 0, rz), color=tip, collide=False))
    return Shape(geoms, grasp_point=(0, 0, rz), grasp_axis=Y_AXIS)


def pear(r=0.034, color="green", stem="brown") -> Shape:
    return Shape(
        [
            Geom("sphere", (r,), (0, 0, r), color=color),
            Geom("sphere", (r * 0.68,), (0, 0, r * 1.85), color=color),
            Geom("cylinder", (0.0025, 0.008), (0, 0, r * 2.55 + 0.006), color=stem, collide=False),
        ],
        grasp_point=(0, 0, r),
    )


def banana(length=0.18, r=0.017, color="yellow", tip="brown", bend=0.9, segments=5) -> Shape:
    # Capsules along an arc in the xy plane; the arc bulges towards -y.
    radius = length / bend
    geoms = []
    seg_angle = bend / segments
    half_len = radius * seg_angle / 2
    for k in range(segments):
        a = -bend / 2 + (k + 0.5) * seg_angle
        x, y = radius * math.sin(a), radius * (1 - math.cos(a)) - radius * (1 - math.cos(bend / 2)) / 2
        rr = r * (0.7 + 0.3 * math.sin(math.pi * (k + 0.5) / segments))
        geoms.append(Geom("capsule", (rr, half_len), (x, -y, r), (0, math.pi / 2, -a), color=color))
    end = radius * math.sin(bend / 2)
    geoms.append(Geom("sphere", (r * 0.45,), (end, -(radius * (1 - math.cos(bend / 2))) / 2, r), color=tip, collide=False))
    geoms.append(Geom("sphere", (r * 0.45,), (-end, -(radius * (1 - math.cos(bend / 2))) / 2, r), color=tip, collide=False))
    mid_y = radius * (1 - math.cos(bend / 2)) / 2  # the arc's middle, where the jaw must be centred
    return Shape(geoms, grasp_point=(0, mid_y, r), grasp_axis=Y_AXIS)


def rod(length=0.14, r=0.012, color="blue", cap=None, cap_len=0.035, taper=1.0, end=None, end_color="green") -> Shape:
    """Something long lying along x: marker, carrot (tapered), cucumber, eggplant, corn, flashlight."""
    geoms = []
    n = 4 if taper != 1.0 else 1
    seg = length / n
    for k in range(n):
        rk = r * (1 - (1 - taper) * k / max(n - 1, 1))
        geoms.append(Geom("cylinder", (rk, seg / 2), (-length / 2 + seg * (k + 0.5), 0, r), ALONG_X, color=color))
    if cap:
        geoms.append(Geom("cylinder", (r * 1.08, cap_len / 2), (length / 2 - cap_len / 2, 0, r), ALONG_X, color=cap, collide=False))
    if end == "leaves":
        geoms.append(Geom("ellipsoid", (0.02, r * 0.6, r * 0.5), (-length / 2 - 0.015, 0, r), color=end_color, collide=False))
    elif end == "cap":
        geoms.append(Geom("cylinder", (r * 0.8, 0.008), (-length / 2 - 0.004, 0, r), ALONG_X, color=end_color))
    elif end == "head":
        geoms.append(Geom("cylinder", (r * 1.3, 0.014), (-length / 2 + 0.014, 0, r * 1.3), ALONG_X, color=end_color))
    return Shape(geoms, grasp_point=(0, 0, r), grasp_axis=Y_AXIS)


def capsule_veg(length=0.15, r=0.026, color="purple", end_color="green", bulb=1.25) -> Shape:
    """Eggplant-like: a capsule with a fatter end and a green cap."""
    return Shape(
        [
            Geom("capsule", (r, length * 0.3), (0.01, 0, r * bulb), ALONG_X, color=color),
            Geom("sphere", (r * bulb,), (length * 0.25, 0, r * bulb), color=color),
            Geom("cylinder", (r * 0.7, 0.01), (-length * 0.32, 0, r * bulb), ALONG_X, color=end_color),
            Geom("cylinder", (0.004, 0.012), (-length * 0.32 - 0.02, 0, r * bulb), ALONG_X, color=end_color, collide=False),
        ],
        grasp_point=(0, 0, r * bulb),
        grasp_axis=Y_AXIS,
    )


def dumbbell(length=0.11, r=0.03, handle=0.011, color="purple", handle_color="gray") -> Shape:
    w = 0.024
    return Shape(
        [
            Geom("cylinder", (handle, length / 2), (0, 0, r), ALONG_X, color=handle_color),
            Geom("cylinder", (r, w / 2), (length / 2 - w / 2, 0, r), ALONG_X, color=color),
            Geom("cylinder", (r, w / 2), (-length / 2 + w / 2, 0, r), ALONG_X, color=color),
        ],
        grasp_point=(0, 0, r),
        grasp_axis=Y_AXIS,
    )


def box(sx=0.025, sy=0.025, sz=0.025, color="red", stripe=None, stripes=0, top=None, grasp_along="x") -> Shape:
    geoms = [Geom("box", (sx, sy, sz), (0, 0, sz), color=color)]
    for k in range(stripes):
        y = -sy + (2 * k + 1) * sy / stripes
        geoms.append(Geom("box", (sx + 0.001, sy / stripes * 0.45, sz + 0.001), (0, y, sz), color=stripe, collide=False))
    if top:
        geoms.append(Geom("box", (sx * 0.98, sy * 0.98, min(0.004, sz * 0.3)), (0, 0, 2 * sz), color=top, collide=False))
    axis = X_AXIS if grasp_along == "x" else Y_AXIS
    return Shape(geoms, grasp_point=(0, 0, sz), grasp_axis=axis)


def brick(sx=0.032, sy=0.016, sz=0.012, color="red", studs=(4, 2)) -> Shape:
    geoms = [Geom("box", (sx, sy, sz), (0, 0, sz), color=color)]
    nx, ny = studs
    for i in range(nx):
        for j in range(ny):
            x = -sx + (2 * i + 1) * sx / nx
            y = -sy + (2 * j + 1) * sy / ny
            geoms.append(Geom("cylinder", (min(sx / nx, sy / ny) * 0.6, 0.003), (x, y, 2 * sz + 0.003), color=color, collide=False))
    return Shape(geoms, grasp_point=(0, 0, sz), grasp_axis=Y_AXIS)


def mug(r=0.034, h=0.09, color="white", inner="brown") -> Shape:
    return Shape(
        [
            Geom("cylinder", (r, h / 2), (0, 0, h / 2), color=color),
            Geom("cylinder", (r * 0.85, 0.002), (0, 0, h), color=inner, collide=False),
            Geom("box", (0.004, 0.006, h * 0.32), (r + 0.018, 0, h / 2), color=color),
            Geom("box", (0.009, 0.006, 0.004), (r + 0.009, 0, h * 0.8), color=color),
            Geom("box", (0.009, 0.006, 0.004), (r + 0.009, 0, h * 0.2), color=color),
        ],
        grasp_point=(0, 0, h / 2),
        grasp_axis=Y_AXIS,
    )


def toy_car(sx=0.05, sy=0.024, color="red", cabin="light_blue", wheel="black") -> Shape:
    wr = 0.011
    geoms = [
        Geom("box", (sx, sy, 0.011), (0, 0, wr + 0.009), color=color),
        Geom("box", (sx * 0.5, sy * 0.9, 0.009), (-sx * 0.1, 0, wr + 0.029), color=cabin),
    ]
    for x in (sx * 0.62, -sx * 0.62):
        for y in (sy + 0.001, -sy - 0.001):
            geoms.append(Geom("cylinder", (wr, 0.005), (x, y, wr), ALONG_Y, color=wheel))
    return Shape(geoms, grasp_point=(0, 0, wr + 0.012), grasp_axis=Y_AXIS)


def duck(r=0.028, color="yellow", beak="orange") -> Shape:
    return Shape(
        [
            Geom("ellipsoid", (r * 1.25, r, r * 0.85), (0, 0, r * 0.85), color=color),
            Geom("sphere", (r * 0.62,), (r * 0.55, 0, r * 2.0), color=color),
            Geom("ellipsoid", (r * 0.35, r * 0.22, r * 0.1), (r * 1.15, 0, r * 1.95), color=beak, collide=False),
            Geom("sphere", (r * 0.1,), (r * 0.95, r * 0.3, r * 2.15), color="black", collide=False),
        ],
        grasp_point=(0, 0, r * 0.85),
        grasp_axis=Y_AXIS,
    )


def donut(R=0.028, r=0.013, color="tan", frosting="pink", n=10) -> Shape:
    geoms = []
    for k in range(n):
        a = 2 * math.pi * k / n
        geoms.append(Geom("sphere", (r,), (R * math.cos(a), R * math.sin(a), r), color=color))
        geoms.append(Geom("sphere", (r * 0.9,), (R * math.cos(a), R * math.sin(a), r * 1.25), color=frosting, collide=False))
    return Shape(geoms, grasp_point=(0, 0, r))  # squeeze the ring across its diameter


def cupcake(r=0.028, color="white", frosting="pink", cherry="red") -> Shape:
    return Shape(
        [
            Geom("cylinder", (r, 0.018), (0, 0, 0.018), color=color),
            Geom("ellipsoid", (r * 1.1, r * 1.1, r * 0.7), (0, 0, 0.036 + r * 0.2), color=frosting),
            Geom("sphere", (0.007,), (0, 0, 0.036 + r * 0.9), color=cherry, collide=False),
        ],
        grasp_point=(0, 0, 0.018),
    )


def jar(r=0.036, h=0.1, color="brown", lid="red", label="white") -> Shape:
    return Shape(
        [
            Geom("cylinder", (r, h * 0.44), (0, 0, h * 0.44), color=color),
            Geom("cylinder", (r * 1.03, h * 0.06), (0, 0, h * 0.94), color=lid),
            Geom("cylinder", (r * 1.03, h * 0.2), (0, 0, h * 0.42), color=label, collide=False),
        ],
        grasp_point=(0, 0, h / 2),
    )


def candle(r=0.024, h=0.13, color="white", wick="black", flame="orange") -> Shape:
    return Shape(
        [
            Geom("cylinder", (r, h / 2), (0, 0, h / 2), color=color),
            Geom("cylinder", (0.002, 0.006), (0, 0, h + 0.006), color=wick, collide=False),
            Geom("ellipsoid", (0.005, 0.005, 0.01), (0, 0, h + 0.018), color=flame, collide=False),
        ],
        grasp_point=(0, 0, h / 2),
    )


def thermos(r=0.03, h=0.2, color="silver", cap="black", band="black") -> Shape:
    return Shape(
        [
            Geom("cylinder", (r, h * 0.42), (0, 0, h * 0.42), color=color),
            Geom("cylinder", (r * 0.95, h * 0.08), (0, 0, h * 0.92), color=cap),
            Geom("cylinder", (r * 1.03, h * 0.03), (0, 0, h * 0.1), color=band, collide=False),
        ],
        grasp_point=(0, 0, h * 0.42),
    )


def strawberry(r=0.024, color="red", leaves="green") -> Shape:
    return Shape(
        [
            Geom("ellipsoid", (r, r, r * 1.25), (0, 0, r * 1.25), color=color),
            Geom("cylinder", (r * 0.8, 0.003), (0, 0, r * 2.45), color=leaves, collide=False),
            Geom("sphere", (0.003,), (r * 0.6, r * 0.6, r * 1.5), color="yellow", collide=False),
            Geom("sphere", (0.003,), (-r * 0.7, r * 0.4, r * 1.0), color="yellow", collide=False),
        ],
        grasp_point=(0, 0, r * 1.25),
    )


def teddy(r=0.026, color="brown", snout="tan") -> Shape:
    return Shape(
        [
            Geom("ellipsoid", (r, r * 0.85, r * 1.2), (0, 0, r * 1.2), color=color),
            Geom("sphere", (r * 0.8,), (0, 0, r * 2.9), color=color),
            Geom("sphere", (r * 0.32,), (0, r * 0.6, r * 3.55), color=color, collide=False),
            Geom("sphere", (r * 0.32,), (0, -r * 0.6, r * 3.55), color=color, collide=False),
            Geom("sphere", (r * 0.3,), (r * 0.7, 0, r * 2.8), color=snout, collide=False),
            Geom("sphere", (r * 0.35,), (r * 0.5, r * 0.75, r * 1.5), color=color, collide=False),
            Geom("sphere", (r * 0.35,), (r * 0.5, -r * 0.75, r * 1.5), color=color, collide=False),
        ],
        grasp_point=(0, 0, r * 1.2),
        grasp_axis=Y_AXIS,
    )


def pepper(r=0.022, color="red", stem="green") -> Shape:
    d = r * 0.6
    geoms = [Geom("sphere", (r,), (d * math.cos(a), d * math.sin(a), r * 1.1), color=color) for a in (0.0, 2.09, 4.19)]
    geoms.append(Geom("cylinder", (0.004, 0.008), (0, 0, r * 2.2 + 0.006), color=stem, collide=False))
    return Shape(geoms, grasp_point=(0, 0, r * 1.1))


def pawn(r=0.022, color="white") -> Shape:
    return Shape(
        [
            Geom("cylinder", (r, 0.008), (0, 0, 0.008), color=color),
            Geom("cylinder", (r * 0.55, 0.025), (0, 0, 0.04), color=color),
            Geom("sphere", (r * 0.75,), (0, 0, 0.074), color=color),
        ],
        grasp_point=(0, 0, 0.045),
    )


def trophy(r=0.03, color="gold", base="black") -> Shape:
    return Shape(
        [
            Geom("box", (0.025, 0.025, 0.012), (0, 0, 0.012), color=base),
            Geom("cylinder", (0.008, 0.02), (0, 0, 0.044), color=color),
            Geom("cylinder", (r, 0.025), (0, 0, 0.089), color=color),
        ],
        grasp_point=(0, 0, 0.044),
    )


def pineapple(r=0.03, h=0.1, color="gold", leaves="dark_green") -> Shape:
    return Shape(
        [
            Geom("ellipsoid", (r, r, h / 2), (0, 0, h / 2), color=color),
            Geom("ellipsoid", (0.008, 0.02, 0.03), (0, 0, h + 0.02), color=leaves, collide=False),
            Geom("ellipsoid", (0.02, 0.008, 0.03), (0, 0, h + 0.02), color=leaves, collide=False),
        ],
        grasp_point=(0, 0, h / 2),
    )


BUILDERS: dict[str, Callable[..., Shape]] = {
    "can": can,
    "bottle": bottle,
    "bowl": container_bowl,
    "bin": container_bin,
    "ball": ball,
    "fruit": fruit,
    "ellipsoid": ellipsoid,
    "pear": pear,
    "banana": banana,
    "rod": rod,
    "capsule_veg": capsule_veg,
    "dumbbell": dumbbell,
    "box": box,
    "brick": brick,
    "mug": mug,
    "toy_car": toy_car,
    "duck": duck,
    "donut": donut,
    "cupcake": cupcake,
    "jar": jar,
    "candle": candle,
    "thermos": thermos,
    "strawberry": strawberry,
    "teddy": teddy,
    "pepper": pepper,
    "pawn": pawn,
    "trophy": trophy,
    "pineapple": pineapple,
}


def register_builder(name: str, fn: Callable[..., Shape]) -> None:
    """Add a shape builder that catalog files can name (``builder: NAME``)."""
    if name in BUILDERS:
        raise ValueError(f"builder {name!r} already registered")
    BUILDERS[name] = fn


# Parameters that are lengths: multiplied by the object's size scale (small/medium/large).
LENGTH_PARAMS = {"r", "h", "t", "sx", "sy", "sz", "rx", "ry", "rz", "length", "handle", "R"}


def build_shape(builder: str, params: dict, scale: float = 1.0) -> Shape:
    try:
        fn = BUILDERS[builder]
    except KeyError:
        raise ValueError(f"unknown shape builder {builder!r}; known: {', '.join(sorted(BUILDERS))}") from None
    kw = {k: (v * scale if k in LENGTH_PARAMS else v) for k, v in params.items()}
    try:
        return fn(**kw)
    except TypeError as e:
        raise ValueError(f"bad parameters for builder {builder!r}: {e}") from None
