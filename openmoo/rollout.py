"""Run one instruction in the simulator and record it: the main job behind `moo run`.

    from openmoo.rollout import run_instruction
    result = run_instruction("pick purple eggplant", seed=0, video="out/run.mp4")
    result["success"], result["reason"]

The scene holds the named objects plus 2-4 distractors. The detector runs once on the first frame;
its boxes become the mask (the paper's dots); the policy then acts until its terminate token or the
skill's time limit, and the skill's success predicate gives the verdict. Policies: ``moo`` (the
shipped MOO policy, the default), ``rt1``, ``vima_like``, a checkpoint folder, or ``expert`` (the
scripted oracle, which reads privileged state and needs no detector).
"""

from __future__ import annotations

from pathlib import Path

from openmoo.catalog import load_catalog
from openmoo.instruction import parse
from openmoo.mask import ObjectNotFound, render_mask
from openmoo.sim.env import TabletopEnv
from openmoo.sim.expert import Expert
from openmoo.video import box_centres, caption, draw_detections, draw_dots, save_png, write_video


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
    from openmoo.evaluate import first_frame_boxes_for

    ins = parse(text)
    catalog = load_catalog(catalog_files)
    specs = [catalog.get(name) for name in ins.objects]
    agent = None if policy == "expert" else _load(policy)
    size = 128 if agent is None else agent.config.image_size
    env = TabletopEnv(skill=ins.skill, split=_split_of(specs[0]), variant=variant, catalog=catalog, image_size=size)
    options = {"objects": [s.id for s in specs]}
    if distractors:
        options["distractors"] = distractors
    obs, info = env.reset(seed=seed, options=options)
    names = [s.name for s in specs]
    result = {"instruction": info["instruction"], "skill": ins.skill, "policy": policy, "seed": seed, "objects": info["objects"]}
    label = policy if agent is None else f"{policy} + {detector}"
    boxes = None
    if agent is not None:
        result["detector"] = detector
        _, boxes = first_frame_boxes_for(env, len(names), detector)
        result["detections"] = {n: (None if b is None else [round(float(v), 1) for v in b]) for n, b in zip(names, boxes)}
    scale = video_size / size
    first = env.render_video_frame(video_size) if video else obs["rgb"]
    annotated = draw_detections(first, [None if b is None else [v * scale for v in b] for b in boxes], names) if boxes is not None else first
    try:
        if agent is not None:
            mask = render_mask(boxes, size, size, names) if agent.uses_mask else None
            agent.reset(info["instruction"], mask)
    except ObjectNotFound as e:
        env.close()
        result |= {"success": False, "reason": f"object not found: {e}", "steps": 0, "failure": "not_found", "not_found": True}
        if video:
            result["first_frame"] = str(save_png(Path(video).with_suffix(".png"), annotated))
        return result
    expert = Expert() if agent is None else None
    dots = box_centres(boxes, scale)
    frames = [caption(annotated, [info["instruction"], "detections and mask dots" if boxes is not None else label])] * (8 if boxes is not None else 1)
    while True:
        if video and info["steps"] > 0:
            frames.append(caption(draw_dots(env.render_video_frame(video_size), dots), [info["instruction"], f"{label}  step {info['steps']}"]))
        if expert is not None:
            step = expert.act(env)
            action, terminate = step.action, step.terminate
        else:
            action, terminate = agent.act(obs)
        obs, _, term, trunc, info = env.step({"action": action, "terminate": int(terminate)})
        if term or trunc:
            break
    result |= {
        "success": bool(info["success"]),
        "reason": info["reason"],
        "steps": info["steps"],
        "failure": info["failure"],
        "not_found": False,
    }
    if video:
        verdict = f"{'SUCCESS' if result['success'] else 'FAILURE'}: {result['reason']}"
        final = caption(env.render_video_frame(video_size), [info["instruction"], verdict[:60]])
        frames += [final] * 10
        result["video"] = str(write_video(video, frames))
        result["first_frame"] = str(save_png(Path(video).with_suffix(".png"), annotated))
    env.close()
    return result


def _load(policy: str):
    from openmoo.policy import load_named

    return load_named(policy)
