"""Run one instruction in the simulator and record it: the main job behind `moo run`.

    from openmoo.run import run_instruction
    result = run_instruction("pick purple eggplant", seed=0, video="out/run.mp4")
    result["success"], result["reason"]
    run_instruction("pick purple eggplant", image_queries=["eggplant.png"])   # say which object with a crop
    run_instruction("pick purple eggplant", clicks=[(x, y)])                   # ... or a pixel of the first frame
    run_instruction("grab the aubergine on the left")["nouns"]                # {'aubergine': 'eggplant'}

The scene holds the named objects plus 2-4 distractors; the episode itself is
:func:`openmoo.episode.run_episode` (the detector once on the first frame for the policies that
read a mask, its boxes as the mask's dots, the policy until its terminate token or the skill's time
limit, the skill's success predicate for the verdict). Policies: ``moo`` (the shipped MOO policy,
the default), ``rt1``, ``vima_like``, a checkpoint folder, or ``expert`` (the scripted oracle,
which reads privileged state and needs no detector).

The instruction's objects build the scene and judge success. A policy that reads a mask is told
which objects they are by their descriptions (the default), by exemplar crops (``image_queries``,
one per object: files or uint8 arrays, given to the detector instead of the text), or by pixels of
the first frame (``clicks``, one (x, y) per object: the mask's dots themselves, no detector). The
first frame of a seed is the same on every run: ``video="out/a.mp4"`` writes it as ``out/a.png``, to
click on.

Free text is read by :func:`openmoo.freeform.understand`, then a noun that names exactly one
category of the catalog is replaced by it (:mod:`openmoo.catalog_nouns`: "duck" -> "rubber duck"),
so the detector is asked for the words it was trained on; the result's ``nouns`` lists each
replacement, and :func:`read_instruction` gives the reading `moo run` prints before the episode.
"""

from __future__ import annotations

import numbers
from pathlib import Path

import numpy as np

from openmoo.catalog import load_catalog
from openmoo.catalog_nouns import nouns_of, understand_in_catalog
from openmoo.episode import Click, EpisodeVideo, ImageQuery, fixed_queries, make_agent, policy_detector, run_episode
from openmoo.freeform import understand
from openmoo.instruction import InstructionError, parse
from openmoo.sim.env import TabletopEnv
from openmoo.video import save_png


def _split_of(spec) -> str:
    return "train" if spec.split in ("core", "diverse") else spec.split


def run_instruction(
    text: str,
    policy: str = "moo",
    detector: str | None = None,
    seed: int = 0,
    distractors: list[str] | None = None,
    variant: str = "default",
    video: str | Path | None = None,
    video_size: int = 320,
    catalog_files: tuple[str, ...] = (),
    image_queries: list | None = None,
    clicks: list[tuple[float, float]] | None = None,
    strict: bool = False,
) -> dict:
    if not isinstance(seed, numbers.Integral) or seed < 0:  # gymnasium raises its own, non-ValueError, error
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    detector = policy_detector(policy, detector)  # none named: the masks the policy trained on
    said = None if strict else understand(text)  # free text -> its canonical instruction (refused before anything is loaded)
    ins = parse(text) if strict else said.instruction
    catalog = load_catalog(catalog_files)
    reading = None if strict else nouns_of(catalog).apply(said)  # in the catalog's nouns: "duck" -> "rubber duck"
    understood = None if strict else reading.understood
    if understood is not None:
        ins = understood.instruction
    spatial = understood is not None and any(understood.references)
    if spatial:  # "the soda can on the left": a scene with other soda cans, only the reference tells them apart
        return _run_spatial(understood, catalog, policy, detector, seed, variant, video, video_size, image_queries, clicks,
                            distractors) | _nouns(reading)
    options = scene_options(ins, catalog, distractors)
    queries = _queries(ins, policy, detector, image_queries, clicks)
    agent = make_agent(policy, detector, None if queries is None else fixed_queries(queries))
    if queries is not None and not agent.policy.uses_mask:
        raise ValueError(f"the {agent.name} policy reads the full instruction, no mask: {_flag(image_queries)} needs one that reads a mask "
                         "(moo, vima_like)")
    if clicks:
        _check_clicks(queries, agent.image_size)
    env = scene_env(ins, catalog, variant, agent.image_size)
    recorder = EpisodeVideo(size=video_size) if video else None
    r = run_episode(env, agent, seed, options, on_step=recorder)
    result = _record(r, policy, seed, detector, queries, recorder, video) | _nouns(reading)
    env.close()
    return result


def read_instruction(text: str, catalog_files: tuple[str, ...] = ()):
    """What `moo run` makes of free text before it runs it (:class:`openmoo.catalog_nouns.NounReading`:
    ``understood``, ``nouns``; its str is the 'understood: ...' line with the nouns it mapped)."""
    return understand_in_catalog(text, load_catalog(catalog_files))


def _nouns(reading) -> dict:
    """The result's record of the user's nouns replaced by catalog categories ({} where none was)."""
    return {"nouns": dict(reading.nouns)} if reading is not None and reading.nouns else {}


def _record(r, policy: str, seed: int, detector: str, queries: list | None, recorder, video) -> dict:
    """What `moo run` reports of an episode (and the video and first frame it writes)."""
    result = {"instruction": r.instruction, "skill": r.skill, "policy": policy, "seed": seed, "objects": r.objects,
              "success": r.success, "reason": r.reason, "steps": r.steps, "failure": r.failure, "not_found": r.not_found,
              "ending": r.ending}
    g = r.grounding
    if g.boxes is not None:
        result["modality"], result["queries"] = g.modality, g.queries
        if g.modality == "click":
            result["clicks"] = {n: [q.x, q.y] for n, q in zip(g.names, queries)}
        else:
            result["detector"] = detector
            result["detections"] = {n: (None if b is None else [round(float(v), 1) for v in b]) for n, b in zip(g.names, g.boxes)}
    if recorder is not None:
        if not r.not_found:  # nothing happened after the first frame: the picture says it all
            result["video"] = str(recorder.write(video, r))
        result["first_frame"] = str(save_png(Path(video).with_suffix(".png"), recorder.first_frame(r)))
    return result


def _run_spatial(u, catalog, policy, detector, seed, variant, video, video_size, image_queries, clicks, distractors) -> dict:
    """An instruction with spatial references: its scene holds more objects matching each referenced
    description (openmoo.spatial_scenes), laid out so the reference means instruction object 0 (or
    1); the policy's detector is asked for every box of the bare description and for the catalog
    names it matches (catalog expansion: openmoo.spatial_scenes.spatial_query; a description no
    catalog object matches relies on the bare words alone) and the resolver chooses
    (openmoo.spatial), so the mask's dot is at the object the words mean."""
    from openmoo.spatial_scenes import build, spatial_query

    if image_queries or clicks or distractors:
        raise ValueError("a spatial reference says which object in words: give no --image-query, --click or --scene-objects")
    queries = [d if r is None else spatial_query(catalog, d, r) for d, r in zip(u.objects, u.references)]
    agent = make_agent(policy, detector, fixed_queries(queries))
    env = TabletopEnv(skill=u.skill, split="train", variant=variant, catalog=catalog, image_size=agent.image_size)
    episode_seed, options, _ = build(env, u.skill, u.objects, u.references, seed)
    recorder = EpisodeVideo(size=video_size) if video else None
    r = run_episode(env, agent, episode_seed, options, on_step=recorder)
    result = {"understood": u.described, "episode_seed": episode_seed} | _record(r, policy, seed, detector, queries, recorder, video)
    env.close()
    return result


def scene_options(ins, catalog, distractors: list[str] | None = None) -> dict:
    """The reset options of the scene an instruction builds: its objects (each once) and the
    distractors asked for; errors name the object that cannot be there."""
    specs = [catalog.get(name) for name in ins.objects]
    if len(specs) == 2 and specs[0].id == specs[1].id:  # e.g. "move red soda can near red_soda_can": one object twice
        raise InstructionError(f"instruction {ins.text!r}: {ins.objects[0]!r} and {ins.objects[1]!r} are the same object "
                               f"({specs[0].id}); the two objects of {ins.skill} must differ")
    in_scene = {s.id for s in specs}
    for name in distractors or ():
        o = catalog.get(name)
        if o.id in in_scene:
            raise ValueError(f"distractor (--scene-objects) {name!r} is {o.id}, already in the scene; a scene holds each object once")
        in_scene.add(o.id)
    options = {"objects": [s.id for s in specs]}
    if distractors:
        options["distractors"] = list(distractors)
    return options


def scene_split(ins, catalog) -> str:
    """The split an instruction's scene is drawn from: its first object's."""
    return _split_of(catalog.get(ins.objects[0]))


def scene_env(ins, catalog, variant: str = "default", image_size: int = 128) -> TabletopEnv:
    """The environment an instruction's scene lives in: its skill, the split of its first object."""
    return TabletopEnv(skill=ins.skill, split=scene_split(ins, catalog), variant=variant, catalog=catalog, image_size=image_size)


def _queries(ins, policy: str, detector: str, image_queries: list | None, clicks: list | None) -> list | None:
    """The instruction's objects as exemplar crops or clicks (None: their descriptions), checked
    against the instruction and the policy before anything is loaded or built."""
    if not image_queries and not clicks:
        return None
    if image_queries and clicks:
        raise ValueError("give the objects as image queries (--image-query) or as clicks (--click), not both")
    flag, given = _flag(image_queries), image_queries or clicks
    if len(given) != len(ins.objects):
        raise ValueError(f"{ins.text!r} names {len(ins.objects)} object(s) ({', '.join(ins.objects)}); give {flag} once for each, "
                         f"in that order (got {len(given)})")
    if policy == "expert":
        raise ValueError(f"the expert reads privileged state, not a mask: {flag} needs a policy that reads one (moo, vima_like)")
    if detector == "none":
        raise ValueError(f"{flag} makes the mask; --detector none is the no-mask control: choose one")
    if clicks:
        return [Click(float(x), float(y)) for x, y in clicks]
    if detector == "oracle":
        raise ValueError("--image-query needs a learned detector (e.g. miniowl); the oracle resolves text queries only")
    return [q if isinstance(q, ImageQuery) else ImageQuery(q, "array") if isinstance(q, np.ndarray) else ImageQuery.from_file(q)
            for q in image_queries]


def _flag(image_queries) -> str:
    return "--image-query" if image_queries else "--click"


def _check_clicks(clicks: list[Click], image_size: int) -> None:
    for c in clicks:
        if not (0 <= c.x < image_size and 0 <= c.y < image_size):
            raise ValueError(f"--click {c.x:g},{c.y:g} is outside the {image_size} x {image_size} first frame: "
                             f"x and y are pixels from its top-left corner, 0 to {image_size - 1}")
