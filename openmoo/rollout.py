"""Run one instruction in the simulator and record it: the main job behind `moo run`.

    from openmoo.rollout import run_instruction
    result = run_instruction("pick red soda can", seed=0, video="out/run.mp4")
    result["success"], result["reason"]

Policies: ``expert`` (the scripted oracle, privileged state) is available now; learned policies
plug in behind the same loop.
"""

from __future__ import annotations

from pathlib import Path

from openmoo.catalog import load_catalog
from openmoo.instruction import parse
from openmoo.sim.env import TabletopEnv
from openmoo.sim.expert import Expert
from openmoo.video import caption, save_png, write_video

POLICIES = ("expert",)


def _split_of(spec) -> str:
    return "train" if spec.split in ("core", "diverse") else spec.split


def run_instruction(
    text: str,
    policy: str = "expert",
    seed: int = 0,
    distractors: list[str] | None = None,
    variant: str = "default",
    video: str | Path | None = None,
    video_size: int = 320,
    catalog_files: tuple[str, ...] = (),
) -> dict:
    if policy not in POLICIES:
        raise ValueError(f"unknown policy {policy!r}; available: {', '.join(POLICIES)}")
    ins = parse(text)
    catalog = load_catalog(catalog_files)
    specs = [catalog.get(name) for name in ins.objects]
    env = TabletopEnv(skill=ins.skill, split=_split_of(specs[0]), variant=variant, catalog=catalog)
    options = {"objects": [s.id for s in specs]}
    if distractors:
        options["distractors"] = distractors
    obs, info = env.reset(seed=seed, options=options)
    agent = Expert()
    frames = []
    first = env.render_video_frame(video_size) if video else obs["rgb"]
    while True:
        if video:
            frames.append(caption(env.render_video_frame(video_size), [info["instruction"], f"{policy}  step {info['steps']}"]))
        step = agent.act(env)
        obs, _, term, trunc, info = env.step({"action": step.action, "terminate": int(step.terminate)})
        if term or trunc:
            break
    result = {
        "instruction": info["instruction"],
        "skill": ins.skill,
        "policy": policy,
        "seed": seed,
        "success": bool(info["success"]),
        "reason": info["reason"],
        "steps": info["steps"],
        "objects": info["objects"],
        "failure": info["failure"],
    }
    if video:
        verdict = f"{'SUCCESS' if result['success'] else 'FAILURE'}: {result['reason']}"
        final = caption(env.render_video_frame(video_size), [info["instruction"], verdict[:60]])
        frames += [final] * 10
        result["video"] = str(write_video(video, frames))
        result["first_frame"] = str(save_png(Path(video).with_suffix(".png"), first))
    env.close()
    return result
