"""Run one instruction in the simulator and record it: the main job behind `moo run`.

    from openmoo.run import run_instruction
    result = run_instruction("pick purple eggplant", seed=0, video="out/run.mp4")
    result["success"], result["reason"]

The scene holds the named objects plus 2-4 distractors; the episode itself is
:func:`openmoo.episode.run_episode` (the detector once on the first frame for the policies that
read a mask, its boxes as the mask's dots, the policy until its terminate token or the skill's time
limit, the skill's success predicate for the verdict). Policies: ``moo`` (the shipped MOO policy,
the default), ``rt1``, ``vima_like``, a checkpoint folder, or ``expert`` (the scripted oracle,
which reads privileged state and needs no detector).
"""

from __future__ import annotations

import numbers
from pathlib import Path

from openmoo.catalog import load_catalog
from openmoo.episode import EpisodeVideo, make_agent, run_episode
from openmoo.instruction import InstructionError, parse
from openmoo.sim.env import TabletopEnv
from openmoo.video import save_png


def _split_of(spec) -> str:
    return "train" if spec.split in ("core", "diverse") else spec.split


def run_instruction(
    text: str,
    policy: str = "moo",
    detector: str = "miniowl",
    seed: int = 0,
    distractors: list[str] | None = None,
    variant: str = "default",
    video: str | Path | None = None,
    video_size: int = 320,
    catalog_files: tuple[str, ...] = (),
) -> dict:
    if not isinstance(seed, numbers.Integral) or seed < 0:  # gymnasium raises its own, non-ValueError, error
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    ins = parse(text)
    catalog = load_catalog(catalog_files)
    specs = [catalog.get(name) for name in ins.objects]
    if len(specs) == 2 and specs[0].id == specs[1].id:  # e.g. "move red soda can near red_soda_can": one object twice
        raise InstructionError(f"instruction {text!r}: {ins.objects[0]!r} and {ins.objects[1]!r} are the same object "
                               f"({specs[0].id}); the two objects of {ins.skill} must differ")
    in_scene = {s.id for s in specs}
    for name in distractors or ():
        o = catalog.get(name)
        if o.id in in_scene:
            raise ValueError(f"distractor (--scene-objects) {name!r} is {o.id}, already in the scene; a scene holds each object once")
        in_scene.add(o.id)
    agent = make_agent(policy, detector)
    env = TabletopEnv(skill=ins.skill, split=_split_of(specs[0]), variant=variant, catalog=catalog, image_size=agent.image_size)
    options = {"objects": [s.id for s in specs]}
    if distractors:
        options["distractors"] = distractors
    recorder = EpisodeVideo(size=video_size) if video else None
    r = run_episode(env, agent, seed, options, on_step=recorder)
    result = {"instruction": r.instruction, "skill": r.skill, "policy": policy, "seed": seed, "objects": r.objects,
              "success": r.success, "reason": r.reason, "steps": r.steps, "failure": r.failure, "not_found": r.not_found}
    g = r.grounding
    if g.boxes is not None:
        result["detector"] = detector
        result["detections"] = {n: (None if b is None else [round(float(v), 1) for v in b]) for n, b in zip(g.names, g.boxes)}
    if recorder is not None:
        if not r.not_found:  # nothing happened after the first frame: the picture says it all
            result["video"] = str(recorder.write(video, r))
        result["first_frame"] = str(save_png(Path(video).with_suffix(".png"), recorder.first_frame(r)))
    env.close()
    return result
