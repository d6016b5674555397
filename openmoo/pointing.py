"""Pointing, a fourth way to say which object: a person points at it, one picture is taken
before the episode, and the object the finger points at becomes the mask's dot.

    from openmoo.pointing import Gesture, PointingQueries, point_at, resolve
    arm = point_at(env, 0, rng=np.random.default_rng(0))   # the person's arm, aimed at instruction object 0
    frame = env.render_rgb(decorate=arm.draw)              # the first frame with the arm in it (the gesture frame)
    click = resolve(frame, env.render_without_objects())  # Click(x, y): the first object along the finger, or None
    agent = PolicyAgent(policy, queries=PointingQueries("out/gestures"))   # `moo eval --modality pointing`

Two halves that share nothing but the picture:

- **The person** (:func:`point_at`, simulator side) stands beside the table, left or right at
  random (the other side where the hand would be out of the camera's view), shoulder 15-30 cm past
  its edge, and points a straight arm at the object's centre with seeded angular noise
  (``Gesture.angle_noise_deg``, 3 degrees by default), the fingertip stopping 3-10 cm short of the
  object's bounding box. The arm is skin-coloured capsules (upper arm, forearm, fist, index finger)
  added to the rendered scene only (``render_rgb(decorate=...)``): the MuJoCo model, the physics
  and every frame rendered without ``decorate`` are untouched. The person knows which object is
  meant; that is the only privileged state used.
- **The resolver** (:func:`resolve_gesture`) reads the RGB gesture frame, and the same camera's
  view of the table with nothing on it (the robot's picture of its own workspace, to tell the robot
  and the room from objects); never segmentation or simulator state. The arm is the skin-coloured
  pixels (chromaticity; objects and the robot may cut it in pieces), its principal axis the pointing
  line, the end farther from the image border the fingertip (followed along the axis through the
  thin finger's paler pixels). From the tip it casts rays in the image (the axis, then up to
  ``RAY_FAN_DEG`` off it, nearest first) and takes the first object one meets: a connected region of
  pixels that differ from the table's colour (the frame's median), cut to the hit's own colour when
  larger than an object can be. Regions the arm passes over (centre behind the fingertip, or
  touching the arm short of its finger) are not what it points at. The click is the centre of the
  region's box. A ray that meets nothing, or a frame with no arm, gives None: that object counts as
  not found, as a detector's miss does.

Measured (``python -m openmoo.pointing --scenes 75``: 300 first frames of pick and move_near, seen and
unseen categories, 450 gestures): 97.1 % of clicks in the pointed object's box; the misses are
mostly a distractor on the finger's line in the picture (in front of the target, or under the tip).

Two-object skills get one gesture frame per object (the person points at the first object, then at
the second); each is resolved on its own, so the mask's 1.0 and 0.5 dots keep their order.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from openmoo.camera import project
from openmoo.mask import Click

GESTURE_SEED = 5_000_000  # the gesture's random stream: apart from every scene seed range (collection, bench, eval, exemplars)
MEASURE_SEED = 5_500_000  # scenes for `measure` (the resolver's constants were chosen on scenes from 5,600,000 on)
# linear RGB of the arm: a rosy skin tone whose chromaticity r, g, b / (r + g + b) is >= 0.06 (per channel) from
# the default wooden table's and every catalog object colour's (palette colours such as blush, used only by
# generated detector-training objects, come closer), and dark enough that its lit side does not burn out
SKIN = (0.75, 0.45, 0.42)
SKIN_TOL = 0.03  # how far a pixel's chromaticity may be from SKIN's (per channel) to count as the arm
FINGER_TOL = 0.05  # looser, only along the arm's axis beyond its blob: the finger's pixels blend with what is behind
# arm parts, from the fingertip back: (start, end) distance from the tip along the arm (m), radius (m)
ARM_PARTS = (((0.0, 0.075), 0.011), ((0.09, 0.15), 0.028), ((0.2, 0.44), 0.033), ((0.48, 0.78), 0.043))
RAY_FAN_DEG = 8.0  # rays up to this far off the arm's axis are tried (nearest angle first) when the axis meets nothing
RAY_STEP_DEG = 1.0
TABLE_TOL = 40  # a pixel farther than this from the table's colour (max over channels, 0-255) is an object's or the robot's
KNOWN_TOL = 30  # a pixel this close to the empty-table view's, where that view is not the table, is the robot or the room
UNDER_ARM_PX = 3  # an object touching the arm this far (at 128 x 128) behind the fingertip lies under the arm
HAND_DILATE = 4  # pixels around those arm pixels that count as touching the arm
MAX_OBJECT_PX = 400  # a region larger than this (at 128 x 128) is several things touching: cut to the hit's own colour


@dataclass(frozen=True)
class Gesture:
    """How the simulated person points; every draw comes from the episode's seed.

    ``angle_noise_deg``: standard deviation of the pointing direction's error, about the vertical
    (yaw) and about the horizontal (pitch) each. ``tip_gap``: the fingertip stops this far (m,
    uniform) short of the object's bounding box along the pointing line. The shoulder is at
    ``|x|`` in ``shoulder_x`` (the table's edge is at 0.45 m), ``y`` in ``shoulder_y`` and height
    ``z`` in ``shoulder_z`` above the table top, on a side drawn from ``sides``."""

    angle_noise_deg: float = 3.0
    tip_gap: tuple[float, float] = (0.03, 0.10)
    shoulder_x: tuple[float, float] = (0.6, 0.75)
    shoulder_y: tuple[float, float] = (-0.3, 0.05)
    shoulder_z: tuple[float, float] = (0.25, 0.4)
    sides: tuple[str, ...] = ("left", "right")
    skin: tuple[float, float, float] = SKIN

    def __post_init__(self) -> None:
        if not (math.isfinite(self.angle_noise_deg) and 0 <= self.angle_noise_deg <= 45):
            raise ValueError(f"angle_noise_deg must be in [0, 45] degrees, got {self.angle_noise_deg}")
        for name in ("tip_gap", "shoulder_x", "shoulder_y", "shoulder_z"):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise ValueError(f"{name} must be a range (low, high) with low <= high, got {(lo, hi)}")
        if self.tip_gap[0] < 0:
            raise ValueError(f"tip_gap must be >= 0 (the fingertip stops short of the object), got {self.tip_gap}")
        if self.shoulder_x[0] < 0.45:
            raise ValueError(f"shoulder_x must be >= 0.45 m (the person stands beside the table), got {self.shoulder_x}")
        if not self.sides or set(self.sides) - {"left", "right"}:
            raise ValueError(f"sides must be some of left, right; got {self.sides}")


# ------------------------------------------------------------------------------ the person (simulator side)
@dataclass(frozen=True)
class Arm:
    """A straight pointing arm: the fingertip, the unit direction the finger points (world frame),
    and the skin colour. ``draw`` appends its capsules to a MuJoCo scene (a ``decorate`` hook)."""

    tip: np.ndarray
    direction: np.ndarray
    side: str
    skin: tuple[float, float, float] = SKIN

    def capsules(self) -> list[tuple[np.ndarray, np.ndarray, float]]:
        """(from, to, radius) per arm part, fingertip first."""
        return [(self.tip - self.direction * a, self.tip - self.direction * b, r) for (a, b), r in ARM_PARTS]

    def hand_in_view(self, image_size: int, margin: float = 4.0) -> bool:
        """Whether the fingertip and the fist project inside the head camera's frame."""
        (a, _), (_, b) = ARM_PARTS[0][0], ARM_PARTS[1][0]
        uv = project(np.stack([self.tip - self.direction * a, self.tip - self.direction * b]), image_size)
        return bool(np.all((uv >= margin) & (uv <= image_size - 1 - margin)))

    def draw(self, scene: mujoco.MjvScene) -> None:
        parts = self.capsules()
        if scene.ngeom + len(parts) > scene.maxgeom:
            raise RuntimeError(f"the scene holds {scene.maxgeom} geoms; {scene.ngeom} are used, the arm needs {len(parts)} more")
        rgba = np.array([*self.skin, 1.0], np.float32)
        capsule = mujoco.mjtGeom.mjGEOM_CAPSULE
        for a, b, r in parts:
            g = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(g, capsule, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba)
            mujoco.mjv_connector(g, capsule, r, a.astype(np.float64), b.astype(np.float64))
            g.specular, g.shininess = 0.0, 0.0  # matte: a white highlight would take the pixel off the skin colour
            scene.ngeom += 1


def _rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues: ``v`` turned by ``angle`` (rad) about the unit ``axis``."""
    return v * math.cos(angle) + np.cross(axis, v) * math.sin(angle) + axis * (axis @ v) * (1 - math.cos(angle))


def point_at(env, index: int, rng: np.random.Generator, gesture: Gesture = Gesture()) -> Arm:
    """The person's arm pointing at object ``index`` of ``env``'s current scene (its bounding box's
    centre), with ``gesture``'s noise drawn from ``rng``. The person stands on the side drawn, unless
    from there the hand would be out of the camera's view (an object near that edge of the image):
    then on the other side, as a person who wants to be seen would."""
    corners = env.world.obj(index).corners()
    centre = (corners.min(0) + corners.max(0)) / 2
    first = int(rng.integers(len(gesture.sides)))
    sides = gesture.sides[first:] + gesture.sides[:first]
    shoulder_yz = rng.uniform(*gesture.shoulder_y), rng.uniform(*gesture.shoulder_z)
    shoulder_x, gap = rng.uniform(*gesture.shoulder_x), rng.uniform(*gesture.tip_gap)
    sigma = math.radians(gesture.angle_noise_deg)
    yaw, pitch = rng.normal(0.0, sigma, 2) if sigma > 0 else (0.0, 0.0)
    shoulders = {side: np.array([shoulder_x * (-1 if side == "left" else 1), *shoulder_yz]) for side in sides}
    arms = [_arm(centre, corners, shoulders[side], gap, yaw, pitch, side, gesture.skin) for side in sides]
    return next((a for a in arms if a.hand_in_view(env.image_size)), arms[0])


def _arm(centre, corners, shoulder, gap, yaw, pitch, side, skin) -> Arm:
    aim = centre - shoulder
    aim /= np.linalg.norm(aim)
    reach = float(((corners - centre) @ aim).max())  # the box's extent towards the person, along the aim
    tip = centre - aim * (reach + gap)
    d = _rotate(aim, np.array([0.0, 0.0, 1.0]), yaw)
    across = np.cross(d, [0.0, 0.0, 1.0])
    d = _rotate(d, across / np.linalg.norm(across), pitch)
    return Arm(tip, d / np.linalg.norm(d), side, skin)


def gesture_rng(seed: int, index: int) -> np.random.Generator:
    """The random stream of the gesture at instruction object ``index`` of the episode with ``seed``:
    the same on every run, in every worker."""
    return np.random.default_rng([GESTURE_SEED, int(seed), int(index)])


def render_gesture(env, index: int, gesture: Gesture = Gesture(), rng: np.random.Generator | None = None
                   ) -> tuple[np.ndarray, Arm]:
    """The gesture frame for object ``index`` of ``env``'s current episode: the first frame with the
    person pointing at it (same camera and quality as the episode's frames), and the arm drawn."""
    arm = point_at(env, index, gesture_rng(env.episode.seed, index) if rng is None else rng, gesture)
    return env.render_rgb(decorate=arm.draw), arm


# ------------------------------------------------------------------------------ the resolver (image only)
@dataclass
class Resolution:
    """What :func:`resolve_gesture` read from a gesture frame, in pixels of that frame (x right, y down)."""

    click: Click | None  # the centre of the pointed object's box; None: no arm, or the rays met nothing
    reason: str  # why there is no click, or "pointed at a region of N pixels"
    tip: tuple[float, float] | None = None
    direction: tuple[float, float] | None = None  # unit, image frame, the arm's axis towards the tip
    ray: tuple[float, float] | None = None  # unit direction of the ray that met the object
    box: tuple[float, float, float, float] | None = None  # x0, y0, x1, y1 of the pointed object (pixel edges, as a detector's)
    arm_pixels: int = 0


def skin_mask(frame: np.ndarray, skin: tuple[float, float, float] = SKIN, tol: float = SKIN_TOL) -> np.ndarray:
    """bool (H, W): pixels whose chromaticity is within ``tol`` of ``skin``'s (lighting scales the
    colour, so the ratios hold) and that are neither dark nor burnt out."""
    f = frame.astype(np.float32)
    total = f.sum(-1)
    chroma = f / np.maximum(total, 1.0)[..., None]
    target = np.asarray(skin, np.float32) / sum(skin)
    return (np.abs(chroma - target).max(-1) < tol) & (total > 120) & (f.max(-1) < 254)


def dilate(mask: np.ndarray, iterations: int = 1) -> np.ndarray:
    """bool (H, W): ``mask`` grown by ``iterations`` pixels (8-connected)."""
    h, w = mask.shape
    for _ in range(iterations):
        p = np.pad(mask, 1)
        mask = np.logical_or.reduce([p[dy : dy + h, dx : dx + w] for dy in range(3) for dx in range(3)])
    return mask


def label(mask: np.ndarray) -> np.ndarray:
    """int32 (H, W): the 8-connected components of ``mask`` numbered 1..n (0 outside it), in
    numpy alone: every pixel takes the smallest pixel number among its neighbours, then jumps to
    that pixel's number, until nothing changes."""
    h, w = mask.shape
    none = h * w
    lab = np.where(mask, np.arange(h * w).reshape(h, w), none)
    while True:
        p = np.pad(lab, 1, constant_values=none)
        low = np.where(mask, np.minimum.reduce([p[dy : dy + h, dx : dx + w] for dy in range(3) for dx in range(3)]), none)
        flat = np.append(low.ravel(), none)
        low = flat[low]  # pointer jumping: take the number the smallest neighbour has already reached
        if np.array_equal(low, lab):
            break
        lab = low
    out = np.zeros((h, w), np.int32)
    out[mask] = np.unique(lab[mask], return_inverse=True)[1] + 1
    return out


def _check_frame(frame) -> np.ndarray:
    frame = np.asarray(frame)
    if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
        raise ValueError(f"a gesture frame is a uint8 RGB image (H, W, 3); got {frame.dtype} {frame.shape}")
    if min(frame.shape[:2]) < 16:
        raise ValueError(f"a gesture frame must be at least 16 x 16 pixels, got {frame.shape[1]} x {frame.shape[0]}")
    return frame


def resolve_gesture(frame: np.ndarray, empty: np.ndarray | None = None, skin: tuple[float, float, float] = SKIN) -> Resolution:
    """Find the arm in ``frame`` (uint8 RGB), follow its finger, and return the first object it meets.

    ``empty``: the same camera's view with no objects on the table
    (:meth:`~openmoo.sim.env.TabletopEnv.render_without_objects`, the robot's picture of its own
    workspace). Where it shows something other than the table (the robot, the room behind), pixels
    of ``frame`` that still look as they do there are not objects. Without it, anything touching
    the top border is taken for the room and the robot."""
    frame = _check_frame(frame)
    h, w = frame.shape[:2]
    if empty is not None and np.asarray(empty).shape != frame.shape:
        raise ValueError(f"the empty-table frame must be the gesture frame's shape {frame.shape}, got {np.asarray(empty).shape}")
    px = (h * w) / (128 * 128)  # pixel counts below are for 128 x 128 frames
    # the arm: every skin-coloured blob of a few pixels (objects occlude it, the robot too, cutting it in pieces)
    labels = label(skin_mask(frame, skin))
    sizes = np.bincount(labels.ravel())
    arm = (sizes >= 3)[labels] & (labels > 0)
    ys, xs = np.nonzero(arm)
    if len(xs) < 40 * px:
        return Resolution(None, f"no arm in the gesture frame ({len(xs)} skin-coloured pixels)", arm_pixels=len(xs))
    pts = np.stack([xs, ys], 1).astype(np.float64)
    mean = pts.mean(0)
    evals, evecs = np.linalg.eigh(np.cov((pts - mean).T))
    axis = evecs[:, 1]
    if evals[1] < 4 * max(evals[0], 1e-9):
        ratio = evals[1] / max(evals[0], 1e-9)
        why = f"no arm in the gesture frame (the skin-coloured pixels are not elongated: {ratio:.1f})"
        return Resolution(None, why, arm_pixels=len(xs))
    along = (pts - mean) @ axis

    def border_distance(p):
        return min(p[0], p[1], w - 1 - p[0], h - 1 - p[1])

    # the shoulder is beyond the frame: the fingertip is the end farther from the border
    if border_distance(pts[np.argmin(along)]) > border_distance(pts[np.argmax(along)]):
        axis, along = -axis, -along
    tip = _fingertip(skin_mask(frame, skin, FINGER_TOL), mean + axis * along.max(), axis)
    res = Resolution(None, "", tip=(float(tip[0]), float(tip[1])), direction=(float(axis[0]), float(axis[1])), arm_pixels=len(xs))

    regions = label(_objects(frame, empty, arm))
    ay, ax = np.nonzero(arm)
    back = (np.stack([ax, ay], 1) - tip) @ axis < -UNDER_ARM_PX * math.sqrt(px)
    hand = np.zeros_like(arm)
    hand[ay[back], ax[back]] = True
    hand = dilate(hand, HAND_DILATE)  # next to the arm, short of its finger's last pixels
    skip = {0} if empty is not None else {0} | set(np.unique(regions[0]))  # without the empty view: the top border's regions
    for angle in _fan():
        ray = _rotate2(axis, math.radians(angle))
        hit = _march(regions, tip, ray, skip)
        while hit is not None and _under_arm(regions == regions[hit[1], hit[0]], hand, tip, axis):
            skip.add(regions[hit[1], hit[0]])  # under the arm, not ahead of the finger: the arm passes over it
            hit = _march(regions, tip, ray, skip)
        if hit is not None:
            region = regions == regions[hit[1], hit[0]]
            box = _object_box(frame, region, hit, max_pixels=int(MAX_OBJECT_PX * px))
            res.click = Click((box[0] + box[2]) / 2, (box[1] + box[3]) / 2)
            res.ray, res.box = (float(ray[0]), float(ray[1])), box
            res.reason = f"pointed at a region of {int(region.sum())} pixels, {angle:+.0f} degrees off the arm's axis"
            return res
    res.reason = f"the finger's rays (up to {RAY_FAN_DEG:g} degrees off its axis) meet no object"
    return res


def _objects(frame: np.ndarray, empty: np.ndarray | None, arm: np.ndarray | None = None) -> np.ndarray:
    """bool (H, W): pixels that may be objects: not the table's colour, not the arm (and 2 pixels
    around it), and, given the empty-table view, not the robot or the room as they look there."""
    out = _differs(frame, _table_colour(frame, arm))
    if arm is not None:
        out &= ~dilate(arm, 2)
    if empty is not None:
        empty = np.asarray(empty, np.uint8)
        out &= ~(_differs(empty, _table_colour(empty)) & ~_differs(frame, empty, KNOWN_TOL))
    return out


def _table_colour(frame: np.ndarray, exclude: np.ndarray | None = None) -> np.ndarray:
    """The table's colour: the median of the frame's lower three quarters (the table fills them)."""
    h = frame.shape[0]
    pixels = frame[h // 4 :] if exclude is None else frame[h // 4 :][~exclude[h // 4 :]]
    return np.median(pixels.reshape(-1, 3), axis=0)


def _differs(frame: np.ndarray, colour: np.ndarray, tol: int = TABLE_TOL) -> np.ndarray:
    return np.abs(frame.astype(np.int16) - np.asarray(colour).astype(np.int16)).max(-1) > tol


def _fingertip(loose: np.ndarray, end: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """The fingertip: from the arm blob's far end, follow its axis while skin-coloured pixels
    (``loose``: a wider tolerance) lie within 2 pixels of it, across gaps of up to 3 pixels (the
    finger is 2-3 pixels wide; blended with what is behind it, parts of it leave the skin colour)."""
    h, w = loose.shape
    normal = np.array([-axis[1], axis[0]])
    tip, gap = end, 0
    for t in np.arange(0.5, 40.0, 0.5):
        p = end + t * axis
        hit = False
        for o in (-2, -1, 0, 1, 2):
            x, y = np.round(p + o * normal).astype(int)
            hit |= bool(0 <= x < w and 0 <= y < h and loose[y, x])
        if hit:
            tip, gap = p, 0
        else:
            gap += 1
            if gap > 6:  # 3 pixels in half-pixel steps
                break
    return tip


def _under_arm(region: np.ndarray, hand: np.ndarray, tip: np.ndarray, axis: np.ndarray) -> bool:
    """Whether the arm passes over the region rather than pointing at it: its centre is behind the
    fingertip (on the shoulder's side), or it touches the arm short of the finger's end."""
    ys, xs = np.nonzero(region)
    return float((np.array([xs.mean(), ys.mean()]) - tip) @ axis) < 0 or bool((region & hand).any())


def _fan() -> list[float]:
    steps = int(RAY_FAN_DEG / RAY_STEP_DEG)
    return [0.0] + [s * k * RAY_STEP_DEG for k in range(1, steps + 1) for s in (-1, 1)]


def _rotate2(v: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def _march(regions: np.ndarray, start: np.ndarray, ray: np.ndarray, skip: set) -> tuple[int, int] | None:
    """The first pixel (x, y) along the ray from ``start`` in a region not in ``skip`` (seen on two
    consecutive half-pixel samples, so a stray pixel does not stop it)."""
    h, w = regions.shape
    run = 0
    for t in np.arange(1.0, 2 * (h + w), 0.5):
        x, y = int(round(start[0] + t * ray[0])), int(round(start[1] + t * ray[1]))
        if not (0 <= x < w and 0 <= y < h):
            return None
        r = regions[y, x]
        run = run + 1 if r not in skip else 0
        if run >= 2:
            return x, y
    return None


def _object_box(frame: np.ndarray, region: np.ndarray, hit: tuple[int, int], max_pixels: int) -> tuple[float, ...]:
    """The box (x0, y0, x1, y1; pixel edges, as a detector's) of ``region``, the foreground region at
    ``hit``; a region larger than an object can be (touching objects) is cut to the hit's own colour."""
    x, y = hit
    if region.sum() > max_pixels:
        near = ~_differs(frame, frame[y, x])
        parts = label(region & near)
        region = parts == parts[y, x]
    ys, xs = np.nonzero(region)
    return float(xs.min()), float(ys.min()), float(xs.max() + 1), float(ys.max() + 1)


def resolve(frame: np.ndarray, empty: np.ndarray | None = None, skin: tuple[float, float, float] = SKIN) -> Click | None:
    """The click a pointing gesture means: the centre of the first object along the finger, or None
    (see :func:`resolve_gesture`)."""
    return resolve_gesture(frame, empty, skin).click


# ------------------------------------------------------------------------------ the query source
@dataclass(frozen=True)
class PointedClick(Click):
    """A click read from a pointing gesture: the mask's dot, as a click is (``ground`` takes it as
    one); its own type only so that records say it was pointed at."""


class PointingQueries:
    """Pointing queries for evaluation (`moo eval --modality pointing`): for each instruction object,
    a gesture frame of the episode's first state with the person pointing at it (:func:`render_gesture`;
    the gesture's noise comes from the episode's seed, so it is the same in every worker and on
    resume), resolved from its pixels alone (:func:`resolve_gesture`, given the empty-table view of
    the same camera). ``cache_dir`` keeps each gesture frame as a PNG, to look at; ``resolutions``
    holds the last episode's."""

    def __init__(self, cache_dir: str | Path | None = None, gesture: Gesture = Gesture()):
        self.cache_dir = None if cache_dir is None else Path(cache_dir)
        self.gesture = gesture
        self.resolutions: list[Resolution] = []
        self._empty: dict[tuple, np.ndarray] = {}

    def __call__(self, env, obs: dict) -> list[PointedClick | None]:
        key = (env.variant.name, env.image_size, env.quality)
        if key not in self._empty:
            self._empty[key] = env.render_without_objects()
        self.resolutions = []
        for i in range(len(env.episode.instruction.objects)):
            frame, _ = render_gesture(env, i, self.gesture)
            self.resolutions.append(resolve_gesture(frame, self._empty[key], self.gesture.skin))
            if self.cache_dir is not None:
                self._save(frame, env, i)
        return [None if r.click is None else PointedClick(r.click.x, r.click.y) for r in self.resolutions]

    def _save(self, frame: np.ndarray, env, index: int) -> None:
        from PIL import Image

        ep = env.episode
        variant = "" if env.variant.name == "default" else f"-{env.variant.name}"
        path = self.cache_dir / f"{ep.skill}-{ep.split}{variant}-seed{ep.seed}.{index}.png"
        self.cache_dir.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")  # written whole or not at all
        Image.fromarray(frame).save(tmp, format="PNG")
        os.replace(tmp, path)


def draw_resolution(frame: np.ndarray, res: Resolution, scale: int = 2):
    """``frame`` enlarged ``scale`` times (a PIL image) with what the resolver read: the arm's axis
    from the fingertip (blue), the ray that met the object (green), its box and the click (red)."""
    from PIL import Image, ImageDraw

    img = Image.fromarray(_check_frame(frame)).resize((frame.shape[1] * scale, frame.shape[0] * scale), Image.NEAREST)
    d = ImageDraw.Draw(img)

    def at(p):  # a pixel's centre (the axis and the ray run through pixel centres)
        return (float(p[0]) * scale + scale / 2, float(p[1]) * scale + scale / 2)

    if res.tip is not None:
        tip, length = np.array(res.tip), frame.shape[0] / 3
        d.line([at(tip), at(tip + np.array(res.direction) * length)], fill=(40, 90, 255), width=1)
        if res.ray is not None:
            d.line([at(tip), at(tip + np.array(res.ray) * length)], fill=(40, 220, 60), width=1)
    if res.box is not None:
        x0, y0, x1, y1 = res.box
        d.rectangle([x0 * scale, y0 * scale, x1 * scale - 1, y1 * scale - 1], outline=(255, 40, 40), width=1)
    if res.click is not None:
        (cx, cy), r = (res.click.x * scale, res.click.y * scale), 2 * scale  # box coordinates: pixel edges
        d.ellipse([cx - r, cy - r, cx + r, cy + r], fill=(255, 40, 40))
    return img


# ------------------------------------------------------------------------------ measuring the resolver
def measure(skills=("pick", "move_near"), splits=("seen", "unseen_category"), scenes: int = 75, seed: int = MEASURE_SEED,
            gesture: Gesture = Gesture(), out: str | Path | None = None) -> dict:
    """How often the resolver finds the object the person points at: ``scenes`` first frames per
    skill x split (seeds ``seed`` + k), one gesture per instruction object. A gesture counts as found
    when its click lies in the object's ground-truth box (from the frame's segmentation, read only
    here, to judge) with a pixel of slack; ``offset_px`` is how far found clicks are from that box's
    centre (the click modality's dot). With ``out``, every miss is saved there as a
    ``first frame | resolved gesture`` PNG."""
    from PIL import Image

    from openmoo.sim.env import TabletopEnv

    cells, total, offsets = {}, {"found": 0, "wrong": 0, "none": 0}, []
    for skill in skills:
        for split in splits:
            env = TabletopEnv(skill=skill, split=split)
            queries = PointingQueries(gesture=gesture)
            cell = cells[f"{skill}/{split}"] = {"found": 0, "wrong": 0, "none": 0}
            for k in range(scenes):
                obs, _ = env.reset(seed=seed + k)
                queries(env, obs)
                for i, r in enumerate(queries.resolutions):
                    ys, xs = np.nonzero(obs["seg"] == i)
                    inside = (r.click is not None and xs.min() - 1 <= r.click.x <= xs.max() + 1
                              and ys.min() - 1 <= r.click.y <= ys.max() + 1)
                    verdict = "found" if inside else "none" if r.click is None else "wrong"
                    if inside:
                        offsets.append(math.hypot(r.click.x - (xs.min() + xs.max() + 1) / 2, r.click.y - (ys.min() + ys.max() + 1) / 2))
                    cell[verdict] += 1
                    total[verdict] += 1
                    if out is not None and verdict != "found":
                        Path(out).mkdir(parents=True, exist_ok=True)
                        frame, _ = render_gesture(env, i, gesture)
                        pair = Image.new("RGB", (4 * env.image_size, 2 * env.image_size))
                        pair.paste(Image.fromarray(obs["rgb"]).resize((2 * env.image_size,) * 2, Image.NEAREST), (0, 0))
                        pair.paste(draw_resolution(frame, r), (2 * env.image_size, 0))
                        pair.save(Path(out) / f"{skill}-{split}-seed{seed + k}.{i}-{verdict}.png")
            env.close()
    for c in [*cells.values(), total]:
        c["gestures"] = c["found"] + c["wrong"] + c["none"]
        c["rate"] = c["found"] / max(c["gestures"], 1)
    offset = {"median": float(np.median(offsets)), "p90": float(np.percentile(offsets, 90))} if offsets else None
    return {"scenes_per_cell": scenes, "seeds": [seed, seed + scenes - 1], "angle_noise_deg": gesture.angle_noise_deg,
            "cells": cells, "total": total, "offset_px": offset}


def main(argv: list[str] | None = None) -> int:
    """python -m openmoo.pointing --scenes 75 [--noise 3] [--out DIR]: the resolver's accuracy."""
    import argparse
    import json

    ap = argparse.ArgumentParser(prog="python -m openmoo.pointing", description=main.__doc__)
    ap.add_argument("--skills", default="pick,move_near")
    ap.add_argument("--splits", default="seen,unseen_category")
    ap.add_argument("--scenes", type=int, default=75, help="first frames per skill x split")
    ap.add_argument("--noise", type=float, default=Gesture.angle_noise_deg, help="pointing direction noise, degrees (std)")
    ap.add_argument("--out", help="save each miss here as a PNG (first frame | resolved gesture)")
    args = ap.parse_args(argv)
    try:
        gesture = Gesture(angle_noise_deg=args.noise)
        result = measure(args.skills.split(","), args.splits.split(","), args.scenes, gesture=gesture, out=args.out)
    except ValueError as e:
        ap.error(str(e))
    for name, c in [*result["cells"].items(), ("all", result["total"])]:
        print(f"{name:28s} {c['found']:4d}/{c['gestures']:<4d} found ({100 * c['rate']:.1f} %), "
              f"{c['wrong']} wrong object, {c['none']} nothing")
    if result["offset_px"]:
        print(f"found clicks from the object's box centre: median {result['offset_px']['median']:.1f} px, "
              f"90th percentile {result['offset_px']['p90']:.1f} px")
    print(json.dumps(result["total"]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
