"""The scripted expert ("teleoperator"): one oracle per skill, reading privileged state.

Each oracle is a *stateless* function of what the camera and proprioception show (object poses,
the hand pose, the jaw gap): no hidden phase counters and no hover-until-precise switches. Heights
are smooth functions of the remaining error (the hand descends as it closes in), so a policy that
imitates these labels sees one consistent action per picture. Where the expert must decide
(close the jaw, release), the decision depends on visible geometry only, with a tolerance that
grows as the jaw closes, so it does not chatter.

    expert = Expert()
    obs, info = env.reset(seed=0)
    while True:
        step = expert.act(env)                    # ExpertStep(action, terminate, executed)
        obs, r, term, trunc, info = env.step({"action": step.executed, "terminate": step.terminate})
        if term or trunc: break

``step.action`` is the clean label; ``step.executed`` adds optional noise for recovery data, only
while the hand is away from every object, so the expert still succeeds, and optionally a premature
close of the jaw (``false_close``): the grasps a policy misses, and the expert's way out of them.
"""

from __future__ import annotations

from contextvars import ContextVar
from dataclasses import dataclass
from typing import Callable

import mujoco
import numpy as np

from openmoo.action import ACTION_HIGH, ACTION_LOW
from openmoo.sim.env import TabletopEnv
from openmoo.sim.geometry import quat_to_mat, quat_to_rotvec, rotation_between, rotvec_to_quat, wrap_angle
from openmoo.sim.layout import push_direction
from openmoo.sim.scene import FINGER_OPEN
from openmoo.sim.skills import LIFT_M, NEAR_M, Start, inside
from openmoo.sim.world import ON_SIDE_COS, UPRIGHT_COS, ObjectState, World

TIP_BELOW_TCP = 0.02  # fingertips are this far below the TCP
PALM_ABOVE_TCP = 0.045  # palm underside above the TCP
MIN_TCP_Z = TIP_BELOW_TCP + 0.003
DESCENT_SLOPE = 3.0  # metres of height per metre of xy error while approaching (Expert(descent_slope=...))
DESCENT_SLOPE_RANGE = (0.5, 10.0)  # the slopes Expert accepts
# How place-upright chooses the wrist yaw it grasps a lying object with (Expert(upright_yaw=...)):
# "nearest": the jaw-compatible yaw nearest the hand's (the jaw is symmetric under a half turn), so
# standing the object up turns the hand one way or the other depending on which end is the top;
# "top": the one yaw of the two that puts the object's top on the same side of the hand every time,
# so standing it up is always the same quarter turn about the jaw, and which end is the top is read
# while the wrist turns during the approach, not at the one step the turn begins.
UPRIGHT_YAWS = ("nearest", "top")
# Expert(false_close=p): in a share p of episodes the executed jaw closes once too early, before the
# first grasp, in one of FALSE_CLOSE_MODES (drawn with their weights), and then the expert takes over
# again; the labels stay the clean ones throughout. Each mode starts when the hand comes within a
# distance of its grasp point drawn from the mode's range (metres):
# "high": the jaw shuts for FALSE_CLOSE_STEPS steps (drawn, inclusive) while the hand goes on as the
#   label says: it shuts on nothing above the object (or lands shut on its top);
# "low": the hand first goes on down, jaw open, FALSE_CLOSE_DROP metres per step lower than the label
#   (or than staying put) for 1-2 steps, the first of them also shifted sideways by FALSE_CLOSE_SHIFT
#   metres in a random direction (as far as the 3 cm step bound allows; the table or the object may
#   stop it), then the jaw shuts there for FALSE_CLOSE_STEPS steps with the hand still: the
#   fingers jam on the object, as they do after a policy's overshoot.
FALSE_CLOSE_MODES = {"high": (0.5, (0.04, 0.12)), "low": (0.5, (0.015, 0.06))}
FALSE_CLOSE_STEPS = (2, 5)
FALSE_CLOSE_DROP = (0.01, 0.025)
FALSE_CLOSE_SHIFT = (0.01, 0.03)
# The slope and upright yaw the running Expert.act asked for; approach(), carry() and the
# place-upright oracle read them, so the oracles keep their (World, Start) signature.
_SLOPE: ContextVar[float] = ContextVar("descent_slope", default=DESCENT_SLOPE)
_UPRIGHT_YAW: ContextVar[str] = ContextVar("upright_yaw", default="nearest")


@dataclass
class Target:
    """What an oracle wants: a TCP pose, the jaw, and whether the task is done."""

    pos: np.ndarray
    rot: np.ndarray  # 3x3 desired TCP orientation
    grip: float  # 0 open, 1 closed
    terminate: bool = False


@dataclass
class ExpertStep:
    action: np.ndarray  # float32 (7,), the clean label
    terminate: bool
    executed: np.ndarray  # what to send to the env (label + optional noise)


# ------------------------------------------------------------------------------------- helpers


def rot_z(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def hand_yaw(w: World) -> float:
    r = w.tcp_rot
    return float(np.arctan2(r[1, 0], r[0, 0]))


def hand_tilt(w: World) -> float:
    """Angle between the fingers' direction and straight down."""
    return float(np.arccos(np.clip(w.tcp_rot[2, 2], -1, 1)))


def jaw_yaw(w: World, jaw_dir: np.ndarray | None) -> float:
    """Yaw that closes the jaw along jaw_dir (symmetric under pi); keep the current yaw if None."""
    cur = hand_yaw(w)
    if jaw_dir is None:
        return cur
    want = float(np.arctan2(jaw_dir[1], jaw_dir[0]))
    return cur + wrap_angle(want - cur, np.pi)


def footprint(o: ObjectState) -> float:
    c = o.corners()[:, :2] - o.pos[:2]
    return float(np.linalg.norm(c, axis=1).max())


def extent_along(o: ObjectState, u: np.ndarray) -> float:
    """How far object o reaches from its origin in horizontal direction u (support of its box)."""
    return float(((o.corners()[:, :2] - o.pos[:2]) @ u).max())


def _footprint_disc(o: ObjectState) -> tuple[np.ndarray, float]:
    c = o.corners()[:, :2]
    centre = (c.min(axis=0) + c.max(axis=0)) / 2
    return centre, float(np.linalg.norm(c - centre, axis=1).max())


PALM_HALF = (0.064, 0.022)  # palm half extents along the jaw (hand x) and across it (hand y)


def _side_clearance(w: World, i: int, j: int, u: np.ndarray) -> tuple[float, np.ndarray]:
    """Held object i is to be set down next to object j, on j's side ``u``. Of the two wrist yaws
    that square the hand with ``u`` (jaw along u, or across it), pick the one needing less room;
    return (room along u, jaw direction). Room counts the held object's reach and, when j is
    taller than the palm will be, the palm's."""
    x, y = w.obj(i), w.obj(j)
    palm_z = w.tcp_pos[2] - x.bottom_z + 0.006 + PALM_ABOVE_TCP  # palm underside once set down
    tall = y.top_z > palm_z - 0.01
    rel = x.corners()[:, :2] - x.pos[:2]
    hand_x, hand_y = w.tcp_rot[:2, 0], w.tcp_rot[:2, 1]
    reach_x = float(np.abs(rel @ hand_x).max())  # the object's reach along the jaw, in the hand
    reach_y = float(np.abs(rel @ hand_y).max())
    along = (max(reach_x, PALM_HALF[0] if tall else 0.0), np.array([u[0], u[1], 0.0]))
    across = (max(reach_y, PALM_HALF[1] if tall else 0.0), np.array([-u[1], u[0], 0.0]))
    return min(along, across, key=lambda o: o[0])


def free_spot_near(w: World, i: int, j: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where to put object i next to object j: on the side facing i if that spot is free, else
    the nearest free direction around j. Returns (xy, direction from j, jaw direction to use)."""
    x, y = w.obj(i), w.obj(j)
    pref = x.pos[:2] - y.pos[:2]
    pref = pref / max(float(np.linalg.norm(pref)), 1e-6)
    _, reach = _footprint_disc(x)
    others = [_footprint_disc(w.obj(k)) for k in range(len(w.objects)) if k not in (i, j)]
    first = None
    for off in sorted(np.deg2rad(np.arange(-180, 180, 20)), key=abs):
        c, s = np.cos(off), np.sin(off)
        u = np.array([c * pref[0] - s * pref[1], s * pref[0] + c * pref[1]])
        room, jaw = _side_clearance(w, i, j, u)
        dest = y.pos[:2] + u * min(NEAR_M - 0.015, extent_along(y, u) + room + 0.015)
        first = first or (dest, u, jaw)
        inside_table = abs(dest[0]) < 0.3 and -0.2 < dest[1] < 0.25
        if inside_table and all(np.linalg.norm(dest - cen) > r + reach * 0.8 for cen, r in others):
            return dest, u, jaw
    return first


def clear_height(w: World, skip: tuple[int, ...]) -> float:
    """Height of the tallest object not in ``skip``: what a carried thing must pass over."""
    tops = [w.obj(i).top_z for i in range(len(w.objects)) if i not in skip]
    return max(tops, default=0.0)


def grasp_plan(w: World, i: int) -> tuple[np.ndarray, np.ndarray | None]:
    """Where the TCP should be to grasp object i, and the horizontal direction to close along."""
    o = w.obj(i)
    sh = o.shape
    p = o.to_world(sh.grasp_point)
    jaw = None
    if sh.grasp_axis is not None:
        jaw = o.rot @ np.asarray(sh.grasp_axis)
    elif o.up_cos < 0.7:  # a round object lying down: close across its axis
        jaw = np.cross(o.up, [0.0, 0.0, 1.0])
    if jaw is not None:
        jaw = jaw.copy()
        jaw[2] = 0
        n = np.linalg.norm(jaw)
        jaw = jaw / n if n > 0.3 else None
    # Palm must stay above the top; fingertips above the table.
    p[2] = max(p[2], o.top_z - PALM_ABOVE_TCP + 0.005, MIN_TCP_Z)
    return p, jaw


def approach(w: World, goal: np.ndarray, yaw: float, clear_z: float, yaw_period: float = np.pi) -> tuple[np.ndarray, bool]:
    """TCP target for moving onto ``goal`` from above, and whether the hand is there (close the jaw).
    ``yaw_period``: pi where either of two opposite wrist yaws will do (the jaw is symmetric), 2 pi
    where only ``yaw`` will."""
    tcp = w.tcp_pos
    xy_err = float(np.linalg.norm(goal[:2] - tcp[:2]))
    yaw_err = abs(wrap_angle(yaw - hand_yaw(w), yaw_period))
    tilt = hand_tilt(w)
    max_lift = max(clear_z + TIP_BELOW_TCP + 0.02 - goal[2], 0.06)
    lift = min(max_lift, _SLOPE.get() * xy_err + 0.1 * yaw_err + 0.3 * tilt)
    target = goal.copy()
    target[2] = goal[2] + lift
    below = max(0.0, target[2] - tcp[2])  # travel slowly while well below the safe height
    s = float(np.clip(1 - below / 0.05, 0.1, 1.0))
    target[:2] = tcp[:2] + s * (goal[:2] - tcp[:2])
    closing = 1.0 - w.gripper_gap / (2 * FINGER_OPEN)
    tol = 0.006 + 0.014 * closing
    there = xy_err < tol and abs(tcp[2] - goal[2]) < tol + 0.004 and yaw_err < 0.15 and tilt < 0.15
    there = there and w.gripper_gap > 0.004  # closed on nothing: open and try again
    return target, there


def go_grasp(w: World, i: int, top_side: bool = False) -> Target:
    """Approach and close on object i. ``top_side``: with the wrist at top_side_yaw (only that yaw
    of the two closes the grasp) where the object lies; otherwise either jaw-compatible yaw."""
    goal, jaw = grasp_plan(w, i)
    yaw, period = (top_side_yaw(w, i) if top_side else None), 2 * np.pi
    if yaw is None:
        yaw, period = jaw_yaw(w, jaw), np.pi
    target, there = approach(w, goal, yaw, clear_height(w, ()), yaw_period=period)
    return Target(target, rot_z(yaw), 1.0 if there else 0.0)


def top_side_yaw(w: World, i: int) -> float | None:
    """The wrist yaw whose jaw (hand x) points along up x z of lying object i, so the object's top is
    on the hand's +y side and standing it up is a quarter turn about +x; None where the object's
    axis is too near vertical to say."""
    side = np.cross(w.obj(i).up, [0.0, 0.0, 1.0])
    if np.linalg.norm(side[:2]) < 0.3:
        return None
    cur = hand_yaw(w)
    return cur + wrap_angle(float(np.arctan2(side[1], side[0])) - cur)


def retreat(w: World, i: int, grip: float, done_above: float = 0.04) -> Target:
    """Lift straight up away from object i; terminate once clear of it."""
    o = w.obj(i)
    tcp = w.tcp_pos
    target = tcp.copy()
    target[2] = max(tcp[2], o.top_z + TIP_BELOW_TCP + done_above + 0.03)
    done = tcp[2] - TIP_BELOW_TCP > o.top_z + done_above and not w.hand_touches(i)
    return Target(target, w.tcp_rot, grip, terminate=done)


def carry(w: World, i: int, dest_xy: np.ndarray, bottom_z: float, yaw: float, skip: tuple[int, ...]) -> tuple[Target, float]:
    """Carry held object i so its bottom ends at (dest_xy, bottom_z), passing over other objects.
    Returns the target and the remaining xy error of the object."""
    o = w.obj(i)
    tcp = w.tcp_pos
    xy_err = float(np.linalg.norm(dest_xy - o.pos[:2]))
    yaw_err = abs(wrap_angle(yaw - hand_yaw(w), np.pi))
    max_lift = max(clear_height(w, skip) + 0.03 - bottom_z, 0.05)
    want_bottom = bottom_z + min(max_lift, _SLOPE.get() * xy_err + 0.1 * yaw_err)
    target = tcp.copy()
    target[2] = tcp[2] + (want_bottom - o.bottom_z)
    below = max(0.0, want_bottom - o.bottom_z)
    s = float(np.clip(1 - below / 0.05, 0.1, 1.0))
    target[:2] = tcp[:2] + s * (dest_xy - o.pos[:2])
    return Target(target, rot_z(yaw), 1.0), xy_err


# ------------------------------------------------------------------------------------- oracles


def pick_oracle(w: World, s: Start) -> Target:
    if w.is_grasped(0):
        o = w.obj(0)
        tcp = w.tcp_pos
        target = tcp.copy()
        target[2] = tcp[2] + (s.positions[0][2] + LIFT_M + 0.05 - o.pos[2])
        done = o.pos[2] - s.positions[0][2] >= LIFT_M + 0.015
        return Target(target, rot_z(hand_yaw(w)), 1.0, terminate=done)
    return go_grasp(w, 0)


def move_near_oracle(w: World, s: Start) -> Target:
    x, y = w.obj(0), w.obj(1)
    d = float(np.linalg.norm(x.pos[:2] - y.pos[:2]))
    placed = d <= NEAR_M - 0.01 and x.bottom_z < 0.02 and np.linalg.norm(x.pos[:2] - s.positions[0][:2]) > 0.06
    if w.is_grasped(0):
        dest, u, jaw = free_spot_near(w, 0, 1)
        t, xy_err = carry(w, 0, dest, 0.006, jaw_yaw(w, jaw), skip=(0,))
        there = (xy_err < 0.015 or "other" in w.contacts(0)) and d <= NEAR_M - 0.012
        if there and (x.bottom_z < 0.014 or "table" in w.contacts(0)):
            t.grip = 0.0
        return t
    if placed:
        return retreat(w, 0, 0.0)
    return go_grasp(w, 0)


def place_into_oracle(w: World, s: Start) -> Target:
    x, c = w.obj(0), w.obj(1)
    cont = c.shape.container
    rim = float(c.to_world([0, 0, cont.rim])[2])
    in_now, _ = inside(w, 0, 1)
    if w.is_grasped(0):
        dest = c.to_world([0, 0, 0])[:2]
        t, xy_err = carry(w, 0, dest, rim + 0.012, hand_yaw(w), skip=(0,))
        if xy_err < 0.02 and x.bottom_z < rim + 0.03:
            t.grip = 0.0
        return t
    if in_now:
        return retreat(w, 0, 0.0, done_above=max(0.04, rim - w.obj(0).top_z + 0.03))
    return go_grasp(w, 0)


def knock_over_oracle(w: World, s: Start) -> Target:
    o = w.obj(0)
    tcp = w.tcp_pos
    if o.up_cos <= ON_SIDE_COS - 0.05:
        return retreat(w, 0, 1.0)
    d = push_direction(o.pos[:2])
    fp = footprint(o)
    h = float(np.clip(o.top_z - 0.03, MIN_TCP_Z + 0.01, None))
    rel = tcp[:2] - o.pos[:2]
    along, lateral = float(rel @ d), float(rel[0] * d[1] - rel[1] * d[0])
    in_lane = abs(lateral) < 0.02 and abs(tcp[2] - h) < 0.02 and along > -(fp + 0.06)
    if in_lane:  # push through the object's upper part, straight along d
        ahead = min(along + 0.025, fp + 0.08)
        goal = np.array([*(o.pos[:2] + d * ahead), h])
        return Target(goal, rot_z(hand_yaw(w)), 1.0)
    pre = np.array([*(o.pos[:2] - d * (fp + 0.035)), h])
    target, _ = approach(w, pre, hand_yaw(w), clear_height(w, ()))
    return Target(target, rot_z(hand_yaw(w)), 1.0)


def place_upright_oracle(w: World, s: Start) -> Target:
    o = w.obj(0)
    tcp = w.tcp_pos
    if w.is_grasped(0):
        rv = rotation_between(o.up, np.array([0.0, 0.0, 1.0]))
        theta = float(np.linalg.norm(rv))
        gp = np.asarray(o.shape.grasp_point)
        reach = float(np.linalg.norm(o.shape.corners() - gp, axis=1).max())  # grasp point to farthest corner
        z_lift = reach + 0.03
        z_place = tcp[2] - (o.bottom_z - 0.003)
        target = tcp.copy()
        target[2] = z_place + float(np.clip(theta / 0.35, 0, 1)) * (z_lift - z_place)
        ready = float(np.clip((tcp[2] - 0.04) / (z_lift - 0.04), 0, 1)) ** 2
        rot = _rotate(w.tcp_rot, rv * ready)
        grip = 0.0 if theta < 0.12 and o.bottom_z < 0.012 else 1.0
        return Target(target, rot, grip)
    if o.up_cos >= UPRIGHT_COS + 0.02 and o.bottom_z < 0.015:
        return retreat(w, 0, 0.0)
    return go_grasp(w, 0, top_side=_UPRIGHT_YAW.get() == "top")


def _rotate(rot: np.ndarray, rotvec: np.ndarray) -> np.ndarray:
    return quat_to_mat(rotvec_to_quat(rotvec)) @ rot


Oracle = Callable[[World, Start], Target]
ORACLES: dict[str, Oracle] = {
    "pick": pick_oracle,
    "move_near": move_near_oracle,
    "knock_over": knock_over_oracle,
    "place_upright": place_upright_oracle,
    "place_into": place_into_oracle,
}


def register_oracle(skill: str, fn: Oracle) -> None:
    if skill in ORACLES:
        raise ValueError(f"oracle for {skill!r} already registered")
    ORACLES[skill] = fn


# ------------------------------------------------------------------------------------- expert


def to_action(w: World, t: Target) -> np.ndarray:
    """Clip the pose error to one control step's bounds."""
    dpos = t.pos - w.tcp_pos
    drot = quat_to_rotvec(_mat_to_quat(t.rot @ w.tcp_rot.T))
    a = np.concatenate([dpos, drot, [t.grip]])
    return np.clip(a, ACTION_LOW, ACTION_HIGH).astype(np.float32)


def _mat_to_quat(m: np.ndarray) -> np.ndarray:
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(m).reshape(-1))
    return q


class Expert:
    """Scripted oracle for every registered skill.

    noise: std of Gaussian noise (metres; 5x that in radians) added to the executed translation and
    rotation while the hand is at least ``noise_clearance`` from every object and holds nothing.
    noise_near: the same kind of noise, usually smaller, on the other steps (near an object or
    holding one): DART-style recovery data, the states a policy's own small errors lead to where
    precision matters, each labelled with the expert's correction. Measured: the expert still
    succeeds with 3 mm there; with 5 mm on every step about half its picks fail, with 1 cm nearly all.
    descent_slope: how steeply the hand descends onto its goal, metres of height above it per metre
    of horizontal error left (while approaching an object and while carrying one to its
    destination). A policy's height label near an object is this times its horizontal error.
    upright_yaw: how place-upright picks the wrist yaw to grasp a lying object with (UPRIGHT_YAWS):
    "nearest" (the default) or "top" (the object's top always on the same side of the hand).
    false_close: the share of episodes planned to have the executed jaw close once too early, near
    the grasp point but before the expert would (see FALSE_CLOSE_MODES; a plan whose trigger distance
    the hand steps past never fires): recovery data for the jaw, the states a policy's premature
    close leads to (shut on nothing, pinching an edge, jammed on the object), each labelled with the
    expert's clean action there: mostly open, rise and approach again; where the jaw has shut within
    the expert's widened tolerance around the grasp point, keep it shut (a grasp after all). Only in skills whose
    label opens the jaw before a grasp (not knock-over, which pushes with it shut).
    """

    def __init__(self, noise: float = 0.0, noise_clearance: float = 0.05, seed: int | None = None, noise_near: float = 0.0,
                 descent_slope: float = DESCENT_SLOPE, upright_yaw: str = "nearest", false_close: float = 0.0):
        if not (noise >= 0 and noise_near >= 0):
            raise ValueError(f"expert noise must be >= 0 metres, got noise={noise}, noise_near={noise_near}")
        lo, hi = DESCENT_SLOPE_RANGE
        if not lo <= descent_slope <= hi:
            raise ValueError(f"descent_slope is metres of height per metre of horizontal error, in [{lo:g}, {hi:g}]; got {descent_slope}")
        if upright_yaw not in UPRIGHT_YAWS:
            raise ValueError(f"upright_yaw must be one of {', '.join(UPRIGHT_YAWS)}; got {upright_yaw!r}")
        self.noise, self.noise_clearance, self.noise_near = noise, noise_clearance, noise_near
        self.descent_slope = float(descent_slope)
        self.upright_yaw = upright_yaw
        if not 0.0 <= false_close <= 1.0:
            raise ValueError(f"false_close is the share of episodes with a premature close, in [0, 1]; got {false_close}")
        self.false_close = float(false_close)
        self.rng = np.random.default_rng(seed)
        # its own stream, so the execution noise of a seed is the same with and without false closes
        self._close_rng = np.random.default_rng(None if seed is None else [seed, 1])
        self._close_episode = None
        self._close_at = None  # the next step of this episode's false close plan; None: not begun

    def act(self, env: TabletopEnv) -> ExpertStep:
        w, ep = env.world, env.episode
        try:
            oracle = ORACLES[ep.skill]
        except KeyError:
            raise ValueError(f"no oracle for skill {ep.skill!r}; register one with register_oracle") from None
        token, yaw_token = _SLOPE.set(self.descent_slope), _UPRIGHT_YAW.set(self.upright_yaw)
        try:
            t = oracle(w, ep.start)
        finally:
            _SLOPE.reset(token)
            _UPRIGHT_YAW.reset(yaw_token)
        a = to_action(w, t)
        executed = a.copy()
        std = (self.noise if self._far_from_objects(w) else self.noise_near) if self.noise or self.noise_near else 0.0
        if std > 0:
            executed[:3] += self.rng.normal(0, std, 3)
            executed[3:6] += self.rng.normal(0, 5 * std, 3)
            executed = np.clip(executed, ACTION_LOW, ACTION_HIGH).astype(np.float32)
        if self.false_close:
            executed = self._premature_close(w, ep, a, executed)
        return ExpertStep(a, bool(t.terminate), executed)

    @property
    def false_closed(self) -> bool:
        """Whether the episode under way has had its premature close (``false_close``)."""
        return self._close_at is not None

    def _premature_close(self, w: World, ep, label: np.ndarray, executed: np.ndarray) -> np.ndarray:
        """``executed`` changed while a false close is under way (see ``false_close``)."""
        if ep is not self._close_episode:  # a new episode: draw whether and how its jaw closes early
            r = self._close_rng
            self._close_episode, self._close_at, self._grasped = ep, None, False
            self._close_planned = bool(r.random() < self.false_close)
            modes = list(FALSE_CLOSE_MODES)
            weights = np.array([FALSE_CLOSE_MODES[m][0] for m in modes])
            self._close_mode = modes[int(r.choice(len(modes), p=weights / weights.sum()))]
            self._close_dist = float(r.uniform(*FALSE_CLOSE_MODES[self._close_mode][1]))
            shut = ["shut"] * int(r.integers(FALSE_CLOSE_STEPS[0], FALSE_CLOSE_STEPS[1] + 1))
            self._close_plan = (["down"] * int(r.integers(1, 3)) if self._close_mode == "low" else []) + shut
            self._close_drop = float(r.uniform(*FALSE_CLOSE_DROP))
            angle = r.uniform(0, 2 * np.pi)
            self._close_shift = float(r.uniform(*FALSE_CLOSE_SHIFT)) * np.array([np.cos(angle), np.sin(angle)])
        self._grasped = self._grasped or w.is_grasped(0)
        waiting = self._close_planned and self._close_at is None and not self._grasped
        if waiting and label[6] < 0.5 and w.gripper_gap > 1.6 * FINGER_OPEN:  # the label and the jaw still open
            goal, _ = grasp_plan(w, 0)
            if float(np.linalg.norm(goal - w.tcp_pos)) < self._close_dist:
                self._close_at = 0
        if self._close_at is None or self._close_at == len(self._close_plan):
            return executed
        phase, first = self._close_plan[self._close_at], self._close_at == 0
        self._close_at += 1
        out = executed.copy()
        if phase == "down":  # (the step bound, 3 cm, may take some of the drop and the shift)
            out[2], out[6] = min(float(label[2]), 0.0) - self._close_drop, 0.0
            if first:
                out[:2] += self._close_shift
        else:
            out[6] = 1.0
            if self._close_mode == "low":
                out[:6] = 0.0
        return np.clip(out, ACTION_LOW, ACTION_HIGH).astype(np.float32)

    def _far_from_objects(self, w: World) -> bool:
        tcp = w.tcp_pos
        for i in range(len(w.objects)):
            if w.hand_touches(i):
                return False
            c = w.obj(i).corners()
            lo, hi = c.min(axis=0), c.max(axis=0)
            gap = np.linalg.norm(np.maximum(0, np.maximum(lo - tcp, tcp - hi)))
            if gap < self.noise_clearance + TIP_BELOW_TCP:
                return False
        return True

