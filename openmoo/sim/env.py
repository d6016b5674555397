"""The tabletop environment (gymnasium API, id ``openmoo/Tabletop-v0``).

    from openmoo.sim import TabletopEnv
    env = TabletopEnv(skill="pick", split="train")
    obs, info = env.reset(seed=0)                 # info["instruction"] == "pick red soda can", ...
    obs, reward, terminated, truncated, info = env.step({"action": a, "terminate": 0})

Observation (dict)
    rgb      uint8 (H, W, 3)  head camera, default 128 x 128
    seg      int32 (H, W)     index into info["objects"] per pixel, -1 elsewhere (if segmentation=True)
    proprio  float32 (8,)     TCP position (3, m), TCP quaternion (4, w x y z), jaw gap (1, m)

Action
    ``action`` float32 (7,) = [dx, dy, dz, droll, dpitch, dyaw, gripper]: a change of the commanded
    TCP pose per control step (metres; a world-frame rotation vector in radians) and the absolute
    jaw command (0 open, 1 closed). Bounds per step: |d xyz| <= 0.03 m, |d rpy| <= 0.2 rad.
    Values outside are clipped and counted in ``info["clipped"]``; NaN raises ValueError.
    ``terminate`` in {0, 1}: the policy declares the episode over. A bare (7,) array means terminate=0.
Control rate: 10 Hz (50 physics steps of 2 ms; the mocap target moves smoothly over the substeps).
Episodes end on terminate (success is judged then), at the skill's time limit (truncated; success
judged then too), or on a physics failure (NaN, an object leaving the workspace), flagged in
``info["failure"]`` and never counted as success. The last step's info says ``success``, ``reason``
(in numbers) and ``ending`` ("success", or how it failed: "never grasped", "upside down", ...,
``openmoo.sim.skills.ENDINGS``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
import mujoco
import numpy as np

from openmoo.action import ACTION_HIGH, ACTION_LOW, CONTROL_HZ
from openmoo.catalog import SPLITS, Catalog, check_choice, load_catalog
from openmoo.instruction import Instruction
from openmoo.instruction import make as make_instruction
from openmoo.sim.geometry import quat_mul, rotvec_to_quat, slerp
from openmoo.sim.layout import check_object_xy, choose_objects, drawn_or_asked, move_objects, place_objects
from openmoo.sim.render import Decorate, FrameRenderer
from openmoo.sim.scene import FINGER_OPEN, TIMESTEP, PlacedObject, build_mjcf
from openmoo.sim.skills import Start, get_skill
from openmoo.sim.variants import get_variant
from openmoo.sim.world import World

SUBSTEPS = round(1.0 / (CONTROL_HZ * TIMESTEP))
HAND_START = np.array([0.0, -0.1, 0.3])
TCP_LO = np.array([-0.4, -0.32, 0.02])  # the commanded TCP stays in this box
TCP_HI = np.array([0.4, 0.34, 0.45])
# proprio bounds (for the observation space; nothing is clipped): the TCP box widened by 10 cm, as the
# measured TCP trails the command (< 2 cm under random actions); a unit quaternion; the jaw gap, which
# the fingers pressed tilted into the table push past its 0-0.10 m joint range (-0.014 to 0.173 m
# seen under random actions)
PROPRIO_LOW = np.array([*(TCP_LO - 0.1), -1, -1, -1, -1, -0.1], np.float32)
PROPRIO_HIGH = np.array([*(TCP_HI + 0.1), 1, 1, 1, 1, 0.3], np.float32)
SIM_VERSION = "1"
MIN_VISIBLE_PX = 20  # at 128 x 128: each instruction object shows at least this many pixels at reset
MAX_LAYOUTS = 10
QUALITY = {"fast": dict(shadows=False, samples=0, shadowsize=64), "video": dict(shadows=True, samples=4, shadowsize=1024)}


@dataclass
class Episode:
    """Everything about the current episode that is not physics state."""

    skill: str
    split: str
    seed: int
    instruction: Instruction  # parsed once, here; info["instruction"] is its text
    objects: list[PlacedObject]
    start: Start
    steps: int = 0
    clipped: int = 0
    done: bool = False
    failure: str | None = None
    held: bool = False  # object 0 held by both fingers at the end of some step (a failure's ending reads it)
    info: dict = field(default_factory=dict)


class TabletopEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_HZ}

    def __init__(
        self,
        skill: str = "pick",
        split: str = "train",
        variant: str = "default",
        image_size: int = 128,
        segmentation: bool = True,
        quality: str = "fast",
        distractors: tuple[int, int] = (2, 4),
        catalog: Catalog | None = None,
        render_mode: str | None = "rgb_array",
    ):
        get_skill(skill)
        check_choice("split", split, SPLITS)
        check_choice("quality", quality, tuple(QUALITY))
        self.skill, self.split, self.variant = skill, split, get_variant(variant)
        self.image_size, self.segmentation, self.quality = image_size, segmentation, quality
        self.distractors = distractors
        self.catalog = catalog or load_catalog()
        self.render_mode = render_mode
        s = image_size
        spaces = {
            "rgb": gym.spaces.Box(0, 255, (s, s, 3), np.uint8),
            "proprio": gym.spaces.Box(PROPRIO_LOW, PROPRIO_HIGH, dtype=np.float32),
        }
        if segmentation:
            spaces["seg"] = gym.spaces.Box(-1, 64, (s, s), np.int32)
        self.observation_space = gym.spaces.Dict(spaces)
        self.action_space = gym.spaces.Dict(
            {"action": gym.spaces.Box(ACTION_LOW, ACTION_HIGH, dtype=np.float32), "terminate": gym.spaces.Discrete(2)}
        )
        self.model = self.data = self.world = self.episode = None
        self._renderer = self._video = None

    # ------------------------------------------------------------------ episode set-up
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """options: skill, split, objects (names or ids for the instruction's roles, in order),
        distractors (names or ids), n_distractors, object_xy (with distractors: per object asked
        for, the instruction's then the distractors, None or the (x, y) in metres where its body
        origin starts instead of its drawn place, orientation kept; a distractor the draw found no
        room for stands there, unturned, instead of being left out; RuntimeError where they do not
        fit the drawn layout). The option draws no random numbers: without it a seed gives the same
        scene as ever."""
        super().reset(seed=seed)
        options = dict(options or {})
        skill = get_skill(options.pop("skill", self.skill))
        split = options.pop("split", self.split)
        check_choice("split", split, SPLITS)
        seed = int(self.np_random.integers(2**31)) if seed is None else int(seed)
        rng = np.random.default_rng(seed)
        object_xy = options.pop("object_xy", None)
        if object_xy is not None:
            if options.get("distractors") is None:
                raise ValueError("object_xy gives places to the objects asked for: give the distractors option too")
            object_xy = check_object_xy(object_xy)
        role_objs, candidates, n = choose_objects(self.catalog, skill, split, self.variant, rng, self.distractors, options)
        if options:
            raise ValueError(f"unknown reset options {sorted(options)}; valid: skill, split, objects, distractors, "
                             "n_distractors, object_xy")
        for _ in range(MAX_LAYOUTS):  # the instruction's objects must be visible in the first frame
            placed = place_objects(skill, role_objs, candidates, n, rng)
            if object_xy is not None:
                placed = move_objects(skill, drawn_or_asked(role_objs + candidates, placed), object_xy)
            self._build(placed)
            seg = self.render_seg()
            if all((seg == i).sum() >= MIN_VISIBLE_PX for i in range(len(role_objs))):
                break
        w = self.world
        start = Start(tuple(w.obj(i).pos for i in range(len(placed))), tuple(w.obj(i).up_cos for i in range(len(placed))))
        instruction = make_instruction(skill.name, *(o.name for o in role_objs))
        self.episode = Episode(skill.name, split, seed, instruction, placed, start)
        return self._observe(), self._info()

    def _build(self, placed: list[PlacedObject]) -> None:
        self.close()
        self.model, self.data = self._compile(placed)
        self.world = World(self.model, self.data, placed)
        self._cmd_pos, self._cmd_quat, self._grip = HAND_START.copy(), np.array([1.0, 0, 0, 0]), 0.0
        self._mocap = self.model.body("hand_target").mocapid[0]
        self._renderer = FrameRenderer(self.model, self.image_size)

    def _compile(self, placed: list[PlacedObject]) -> tuple[mujoco.MjModel, mujoco.MjData]:
        """A scene's model and its state at reset: the jaw open, the objects settled."""
        q = QUALITY[self.quality]
        xml = build_mjcf(placed, self.variant, HAND_START, np.array([1.0, 0, 0, 0]), self.image_size, q["shadowsize"])
        model = mujoco.MjModel.from_xml_string(xml)
        data = mujoco.MjData(model)
        model.vis.quality.offsamples = q["samples"]
        data.ctrl[0] = FINGER_OPEN
        data.qpos[model.jnt_qposadr[model.joint("finger_l").id]] = FINGER_OPEN
        data.qpos[model.jnt_qposadr[model.joint("finger_r").id]] = FINGER_OPEN
        mujoco.mj_forward(model, data)
        for _ in range(150):  # let the objects settle onto the table (0.3 s)
            mujoco.mj_step(model, data)
        return model, data

    def render_without_objects(self) -> np.ndarray:
        """The head camera's frame of this env's table, room and robot at its start pose, with no
        objects (a model of its own; the episode is untouched): what the robot knows of its own
        workspace before anything is put on it."""
        model, data = self._compile([])
        with FrameRenderer(model, self.image_size) as r:
            return r.rgb(data, "head", shadows=QUALITY[self.quality]["shadows"])

    # ------------------------------------------------------------------ control
    def step(self, action):
        ep = self.episode
        if ep is None:
            raise RuntimeError("call reset() before step()")
        if ep.done:
            raise RuntimeError("episode is over; call reset()")
        a, terminate = self._parse_action(action)
        clipped = np.clip(a, ACTION_LOW, ACTION_HIGH)
        n_clipped = int(np.sum(np.abs(clipped - a) > 1e-9))
        ep.clipped += n_clipped

        target_pos = np.clip(self._cmd_pos + clipped[:3], TCP_LO, TCP_HI)
        target_quat = quat_mul(rotvec_to_quat(clipped[3:6].astype(float)), self._cmd_quat)
        target_quat /= np.linalg.norm(target_quat)
        self.data.ctrl[0] = FINGER_OPEN * (1.0 - float(clipped[6]))
        self._advance(target_pos, target_quat)
        self._cmd_pos, self._cmd_quat = target_pos, target_quat
        ep.steps += 1

        failure = self.world.physics_ok()
        ep.held = ep.held or (failure is None and self.world.is_grasped(0))
        success, reason = False, ""
        truncated = ep.steps >= get_skill(ep.skill).max_steps
        terminated = bool(terminate) or failure is not None
        if failure is not None:
            ep.failure, reason = failure, failure
        elif terminated or truncated:
            success, reason = self.success()
        if terminated or truncated:
            ep.done = True
            ep.info = {"success": success, "reason": reason, "ending": "success" if success else self.ending()}
        obs = self._observe() if failure is None else self._blank_obs()
        info = self._info() | {"clipped": n_clipped, "clipped_total": ep.clipped}
        return obs, float(success), terminated, truncated, info

    def _parse_action(self, action) -> tuple[np.ndarray, bool]:
        if isinstance(action, dict):
            a, term = action["action"], action.get("terminate", 0)
        else:
            a, term = action, 0
        a = np.asarray(a, dtype=np.float32).reshape(-1)
        if a.shape != (7,):
            raise ValueError(f"action must have 7 values [dx, dy, dz, droll, dpitch, dyaw, gripper], got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action contains NaN or inf: {a.tolist()}")
        return a, bool(term)

    def _advance(self, target_pos: np.ndarray, target_quat: np.ndarray) -> None:
        """Move the mocap target smoothly from the last command to the new one over the substeps."""
        m, d = self.model, self.data
        p0, q0 = self._cmd_pos, self._cmd_quat
        for k in range(1, SUBSTEPS + 1):
            t = k / SUBSTEPS
            d.mocap_pos[self._mocap] = p0 + t * (target_pos - p0)
            d.mocap_quat[self._mocap] = slerp(q0, target_quat, t)
            mujoco.mj_step(m, d)

    # ------------------------------------------------------------------ observation
    def _observe(self) -> dict:
        obs = {"rgb": self.render_rgb(), "proprio": self.proprio()}
        if self.segmentation:
            obs["seg"] = self.render_seg()
        return obs

    def _blank_obs(self) -> dict:
        s = self.image_size
        obs = {"rgb": np.zeros((s, s, 3), np.uint8), "proprio": np.zeros(8, np.float32)}
        if self.segmentation:
            obs["seg"] = np.full((s, s), -1, np.int32)
        return obs

    def proprio(self) -> np.ndarray:
        w = self.world
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, w.tcp_rot.reshape(-1))
        return np.concatenate([w.tcp_pos, q, [w.gripper_gap]]).astype(np.float32)

    def render_rgb(self, decorate: Decorate | None = None) -> np.ndarray:
        """The head camera's frame; ``decorate(scene)`` may add geoms that are not in the model, for
        this frame only (e.g. a pointing person's arm, :mod:`openmoo.pointing`)."""
        return self._renderer.rgb(self.data, "head", shadows=QUALITY[self.quality]["shadows"], decorate=decorate)

    def render_seg(self) -> np.ndarray:
        """Object index per pixel (see info["objects"]), -1 for table, robot and background."""
        ids = self._renderer.geom_ids(self.data, "head")
        out = np.full(ids.shape, -1, np.int32)
        hit = ids >= 0
        out[hit] = self.world.geom_object[ids[hit]]
        return out

    def render(self):
        return self.render_rgb()

    def render_video_frame(self, size: int = 320) -> np.ndarray:
        """A high-quality frame (shadows, multisampling) from the head camera, for videos."""
        if self._video is None:
            m = self.model
            m.vis.global_.offwidth = m.vis.global_.offheight = max(size, self.image_size)
            m.vis.quality.offsamples, m.vis.quality.shadowsize = 4, 1024
            self._video = FrameRenderer(m, size)
        return self._video.rgb(self.data, "head", shadows=True)

    # ------------------------------------------------------------------ queries
    @property
    def commanded_pos(self) -> np.ndarray:
        """Where the TCP is being driven (the measured pose in ``proprio`` lags it slightly)."""
        return self._cmd_pos.copy()

    def success(self) -> tuple[bool, str]:
        ep = self.episode
        if ep.failure:
            return False, ep.failure
        return get_skill(ep.skill).success(self.world, ep.start)

    def ending(self) -> str:
        """How the episode ended if it failed, in the few words of ``openmoo.sim.skills.ENDINGS``
        ("never grasped", "upside down", ...): the skill's ``ending`` given whether object 0 was ever held."""
        ep = self.episode
        if ep.failure:
            return "physics failure"
        fn = get_skill(ep.skill).ending
        return "failed" if fn is None else fn(self.world, ep.start, ep.held)

    def _info(self) -> dict:
        ep = self.episode
        return {
            "instruction": ep.instruction.text,
            "skill": ep.skill,
            "split": ep.split,
            "seed": ep.seed,
            "objects": [{"index": i, "id": o.spec.id, "name": o.spec.name} for i, o in enumerate(ep.objects)],
            "targets": [o.spec.id for o in ep.objects[: len(get_skill(ep.skill).roles)]],
            "steps": ep.steps,
            "failure": ep.failure,
        } | ep.info

    def close(self):
        for r in (self._renderer, self._video):
            if r is not None:
                r.close()
        self._renderer = self._video = None

