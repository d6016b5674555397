"""Closed-loop evaluation of a policy in the simulator.

    from openmoo.evaluate import evaluate
    table = evaluate(load_policy("runs/moo"), skills=["pick"], splits=["seen", "unseen_category"], episodes=20)

Each episode: a fresh scene (evaluation seeds start at 2,000,000, disjoint from collection and
bench seeds), the detector once on the first frame, the mask, then the policy until it
terminates or the skill's time limit.
"""

from __future__ import annotations

import numpy as np

from openmoo.detect import first_frame_boxes
from openmoo.mask import ObjectNotFound, render_mask
from openmoo.sim.env import TabletopEnv
from openmoo.sim.skills import get_skill

EVAL_SEED = 2_000_000


def first_frame_mask(env: TabletopEnv, n_objects: int, detector: str = "oracle", size: int | None = None) -> np.ndarray:
    """The mask for the instruction's objects from the detector on the current (first) frame."""
    names = [o.spec.name for o in env.episode.objects[:n_objects]]
    seg = env.render_seg() if detector == "oracle" else None
    boxes = first_frame_boxes(detector, env.render_rgb(), names, seg=seg)
    return render_mask(boxes, size or env.image_size, env.image_size, names)


def rollout(policy, env: TabletopEnv, seed: int, options: dict | None = None, detector: str = "oracle", on_step=None) -> dict:
    obs, info = env.reset(seed=seed, options=options)
    n = len(get_skill(info["skill"]).roles)
    mask = None
    if policy.uses_mask:
        try:
            mask = first_frame_mask(env, n, detector, policy.config.image_size)
        except ObjectNotFound as e:
            return info | {"success": False, "reason": str(e), "not_found": True}
    policy.reset(info["instruction"], mask)
    while True:
        action, terminate = policy.act(obs)
        if on_step is not None:
            on_step(obs, action, terminate)
        obs, _, term, trunc, info = env.step({"action": action, "terminate": int(terminate)})
        if term or trunc:
            return info


def evaluate(policy, skills: list[str], splits: list[str], episodes: int, detector: str = "oracle", seed: int = EVAL_SEED,
             progress: bool = True) -> dict:
    from tqdm import tqdm

    policy.eval()
    results = {}
    bar = tqdm(total=len(skills) * len(splits) * episodes, desc="eval", unit="ep", disable=not progress)
    for skill in skills:
        for split in splits:
            env = TabletopEnv(skill=skill, split=split, segmentation=False, image_size=policy.config.image_size)
            rs = []
            for k in range(episodes):
                info = rollout(policy, env, seed + k, detector=detector)
                rs.append({"seed": seed + k, "success": bool(info["success"]), "reason": info.get("reason", ""),
                           "target": info["targets"][0], "steps": info["steps"]})
                bar.update()
                bar.set_postfix(success=f"{np.mean([r['success'] for r in rs]):.0%}")
            env.close()
            results[f"{skill}/{split}"] = {"success": sum(r["success"] for r in rs), "episodes": len(rs), "episodes_detail": rs}
    bar.close()
    return results
