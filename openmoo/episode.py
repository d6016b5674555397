"""One episode, run one way: the loop behind `moo run`, `moo eval`, `moo collect`, `moo bench-expert`
and DAgger, and the one video layout they all write.

    from openmoo.episode import ExpertAgent, PolicyAgent, EpisodeVideo, run_episode
    env = TabletopEnv(skill="pick", split="unseen_category")
    agent = PolicyAgent(load_named("moo"), detector="miniowl")
    video = EpisodeVideo()
    result = run_episode(env, agent, seed=0, on_step=video)
    result.success, result.reason                     # True, "lifted 0.17 m"
    video.write("out/ep.mp4", result)

An :class:`Agent` is told the instruction once, on the first frame (``begin``), then acts on each
observation (``act``). The scripted expert reads privileged state; a learned policy gets its object
mask from a detector run on that first frame (for the policies that read a mask), exactly as in
the paper. ``on_step(env, obs, step)`` is called with every observation before the step taken from
it, and once more with the final observation and ``step=None``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Protocol

import numpy as np

from openmoo.mask import NO_MASK, ObjectNotFound, render_mask
from openmoo.sim.env import TabletopEnv


@dataclass
class Step:
    """What an agent does at one observation."""

    action: np.ndarray  # (7,) executed: [dx, dy, dz, droll, dpitch, dyaw, gripper]
    terminate: bool
    label: np.ndarray | None = None  # the expert's action where it differs from the executed one (noise, DAgger)
    label_terminate: bool | None = None  # the expert's terminate where it labels another agent's step (DAgger)


@dataclass
class Grounding:
    """What the agent was told about the instruction's objects on the first frame."""

    names: list[str]  # the instruction's object descriptions, in role order
    boxes: list | None = None  # the detector's best box per object (None: not found); None when no detector ran
    not_found: str | None = None  # why no mask could be made; the episode then ends before its first step


class Agent(Protocol):
    name: str
    image_size: int  # camera images it takes

    def begin(self, env: TabletopEnv, obs: dict) -> Grounding: ...

    def act(self, env: TabletopEnv, obs: dict) -> Step: ...


class ExpertAgent:
    """The scripted oracle (privileged state; no detector), with optional recovery noise."""

    name = "expert"
    image_size = 128

    def __init__(self, noise: float = 0.0, seed: int | None = None):
        from openmoo.sim.expert import Expert

        self.expert = Expert(noise=noise, seed=seed)

    @property
    def noise(self) -> float:
        return self.expert.noise

    def begin(self, env: TabletopEnv, obs: dict) -> Grounding:
        return Grounding(list(env.episode.instruction.objects))

    def act(self, env: TabletopEnv, obs: dict) -> Step:
        s = self.expert.act(env)
        return Step(s.executed, bool(s.terminate), label=s.action)


class PolicyAgent:
    """A learned policy with its detector. For policies that read a mask, the detector runs once on
    the first frame and the box centres become the mask (``oracle``: the simulator's segmentation;
    ``none``: an all-zero mask, the no-grounding control)."""

    def __init__(self, policy, detector: str = "miniowl", name: str | None = None):
        self.policy, self.detector = policy, detector
        self.name = name or policy.config.kind
        self.image_size = policy.config.image_size

    def begin(self, env: TabletopEnv, obs: dict) -> Grounding:
        from openmoo.detect import first_frame_boxes

        ins = env.episode.instruction
        g = Grounding(list(ins.objects))
        mask = None
        if self.policy.uses_mask and self.detector == NO_MASK:
            mask = np.zeros((self.image_size, self.image_size), np.float32)
        elif self.policy.uses_mask:
            seg = env.render_seg() if self.detector == "oracle" else None
            g.boxes = first_frame_boxes(self.detector, obs["rgb"], g.names, seg=seg)
            try:
                mask = render_mask(g.boxes, self.image_size, env.image_size, g.names)
            except ObjectNotFound as e:
                g.not_found = str(e)
                return g
        self.policy.reset(ins, mask)
        return g

    def act(self, env: TabletopEnv, obs: dict) -> Step:
        action, terminate = self.policy.act(obs)
        return Step(action, bool(terminate))


class RelabelledAgent:
    """DAgger's agent: ``agent`` acts (the expert instead, with probability ``beta`` per step), and
    every visited state is labelled with the scripted expert's clean action and terminate. The
    expert reads only the current state, so it can label any state the policy reaches."""

    noise = 0.0

    def __init__(self, agent: Agent, beta: float = 0.0, seed: int | None = None):
        from openmoo.sim.expert import Expert

        if not 0.0 <= beta <= 1.0:
            raise ValueError(f"beta (the expert's share of executed steps) must be in [0, 1], got {beta}")
        self.agent, self.beta = agent, beta
        self.expert = Expert()
        self.rng = np.random.default_rng(seed)
        self.name, self.image_size = f"{agent.name} (expert labels)", agent.image_size

    def begin(self, env: TabletopEnv, obs: dict) -> Grounding:
        return self.agent.begin(env, obs)

    def act(self, env: TabletopEnv, obs: dict) -> Step:
        label = self.expert.act(env)
        own = self.agent.act(env, obs)  # always asked, so a policy's frame history stays whole
        take_expert = self.beta > 0 and self.rng.random() < self.beta
        action, terminate = (label.action, label.terminate) if take_expert else (own.action, own.terminate)
        return Step(action, bool(terminate), label=label.action, label_terminate=bool(label.terminate))


def policy_label(ref: str) -> str:
    """A short name for a policy reference: a checkpoint folder's own name, else the name itself."""
    return Path(ref).name if os.sep in ref or Path(ref).exists() else ref


def make_agent(ref: str, detector: str = "miniowl"):
    """``expert``, a shipped policy name (moo, rt1, vima_like) or a checkpoint folder, with its detector."""
    if ref == "expert":
        return ExpertAgent()
    from openmoo.policy import load_named

    return PolicyAgent(load_named(ref), detector, name=policy_label(ref))


@dataclass
class EpisodeResult:
    instruction: str
    skill: str
    split: str
    seed: int
    objects: list[dict]  # every object in the scene: index, id, name
    targets: list[str]  # ids of the instruction's objects
    agent: str
    grounding: Grounding
    success: bool
    reason: str
    steps: int
    failure: str | None  # a physics failure (NaN, object off the table), never a success
    truncated: bool  # ended at the skill's time limit
    clipped: int  # action values the env clipped to its bounds, over the episode
    not_found: bool  # the detector missed an instruction object: no step was taken


OnStep = Callable[[TabletopEnv, dict, "Step | None"], None]


def run_episode(env: TabletopEnv, agent: Agent, seed: int, options: dict | None = None, on_step: OnStep | None = None) -> EpisodeResult:
    """Reset ``env`` with ``seed`` (and reset ``options``), ground the instruction, and let ``agent``
    act until it terminates, the skill's time limit, or a physics failure."""
    if env.image_size != agent.image_size:
        raise ValueError(f"the {agent.name} agent takes {agent.image_size}x{agent.image_size} images, the env renders {env.image_size}")
    obs, info = env.reset(seed=seed, options=options)
    g = agent.begin(env, obs)
    term = trunc = False
    if g.not_found is None:
        while True:
            step = agent.act(env, obs)
            if on_step is not None:
                on_step(env, obs, step)
            obs, _, term, trunc, info = env.step({"action": step.action, "terminate": int(step.terminate)})
            if term or trunc:
                break
    if on_step is not None:
        on_step(env, obs, None)
    found = g.not_found is None
    return EpisodeResult(
        instruction=info["instruction"], skill=info["skill"], split=info["split"], seed=int(seed), objects=info["objects"],
        targets=info["targets"], agent=agent.name, grounding=g,
        success=bool(info.get("success", False)) if found else False,
        reason=info.get("reason", "") if found else f"object not found: {g.not_found}",
        steps=int(info["steps"]), failure=info["failure"], truncated=bool(trunc), clipped=int(info.get("clipped_total", 0)),
        not_found=not found,
    )


# ------------------------------------------------------------------------------ video
@dataclass
class EpisodeVideo:
    """An ``on_step`` callback that keeps the frames, and the one video layout: the first frame with
    the detections and the mask's dots, every step with the dots (what the policy was told), and the
    final state with the verdict.

    ``size`` None keeps the camera's own frames (cheap: evaluation records every episode in case it
    is kept); a number re-renders each step at that size with shadows and multisampling (`moo run`)."""

    size: int | None = None
    frames: list = field(default_factory=list)
    image_size: int = 128

    def __call__(self, env: TabletopEnv, obs: dict, step: Step | None) -> None:
        self.image_size = env.image_size
        if self.size is not None:
            self.frames.append(env.render_video_frame(self.size))
        else:  # the final observation of a physics failure is blank: show the state itself
            self.frames.append(obs["rgb"] if step is not None else env.render_rgb())

    def first_frame(self, result: EpisodeResult) -> np.ndarray:
        """The first frame, enlarged, with the detector's boxes and the mask's dots drawn in."""
        from openmoo.video import draw_detections

        first, scale = self._enlarged(self.frames[0])
        g = result.grounding
        if g.boxes is None:
            return first
        return draw_detections(first, [None if b is None else [v * scale for v in b] for b in g.boxes], g.names)

    def compose(self, result: EpisodeResult) -> list[np.ndarray]:
        from openmoo.video import box_centres, caption, draw_dots

        if not self.frames:
            raise ValueError("no frames recorded: pass this EpisodeVideo as run_episode's on_step")
        g = result.grounding
        header = "detections + mask dots" if g.boxes is not None else result.agent
        out = [caption(self.first_frame(result), [result.instruction, header])] * 6
        scale = self._enlarged(self.frames[0])[1]
        dots = box_centres(g.boxes, scale)
        for t, f in enumerate(self.frames[1:-1], start=1):
            out.append(caption(draw_dots(self._enlarged(f)[0], dots), [result.instruction, f"{result.agent}  step {t}"]))
        final = self._enlarged(self.frames[-1])[0]
        verdict = f"{'SUCCESS' if result.success else 'FAILURE'}: {result.reason}"
        out += [caption(final, [result.instruction, verdict[: final.shape[1] // 6]])] * 8
        return out

    def write(self, path: str | Path, result: EpisodeResult) -> Path:
        from openmoo.video import write_video

        return write_video(path, self.compose(result))

    def _enlarged(self, frame: np.ndarray) -> tuple[np.ndarray, float]:
        """Camera frames are shown at twice their size; the scale from env pixels to the shown frame."""
        from openmoo.video import upscale

        if self.size is None:
            frame = np.asarray(upscale(frame, 2))
        return frame, frame.shape[1] / self.image_size


__all__ = ["Agent", "EpisodeResult", "EpisodeVideo", "ExpertAgent", "Grounding", "PolicyAgent", "RelabelledAgent", "Step", "make_agent",
           "policy_label", "run_episode"]
