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
the paper. How the policy is told *which* objects is the agent's query source, asked on that first
frame: the instruction's descriptions (text, the default), exemplar crops of the objects (image),
pixels a person clicked (click) or the objects a person points at in a picture of the scene
(pointing, :mod:`openmoo.pointing`), the paper's modalities, through one grounding path:

    agent = PolicyAgent(policy, detector="miniowl", queries=ExemplarQueries("out/exemplars"))
    agent = PolicyAgent(policy, queries=fixed_queries([Click(40, 52)]))   # the dot itself, no detector
    agent = PolicyAgent(policy, queries=PointingQueries("out/gestures"))  # a person points; the finger's object is the dot

``on_step(env, obs, step)`` is called with every observation before the step taken from
it, and once more with the final observation and ``step=None``.
"""

from __future__ import annotations

import os
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Protocol

import numpy as np

from openmoo.detect.base import ImageQuery
from openmoo.mask import NO_MASK, VALUES, Click, ObjectNotFound, box_centre, box_sizes, render_mask
from openmoo.pointing import PointedClick, PointingQueries
from openmoo.sim.env import TabletopEnv
from openmoo.spatial import SpatialError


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
    boxes: list | None = None  # the detector's best box per object (None: not found), a click's zero-size box; None when no grounding ran
    not_found: str | None = None  # why no mask could be made; the episode then ends before its first step
    modality: str | None = None  # how the objects were named: text, image, click, pointing (MODALITIES); None when none ran
    queries: list[str] | None = None  # each object's query in words: its description, "red apple (image query NAME)", ...


class Agent(Protocol):
    name: str
    image_size: int  # camera images it takes

    def begin(self, env: TabletopEnv, obs: dict) -> Grounding: ...

    def act(self, env: TabletopEnv, obs: dict) -> Step: ...


class ExpertAgent:
    """The scripted oracle (privileged state; no detector), with optional recovery noise."""

    name = "expert"
    image_size = 128

    def __init__(self, noise: float = 0.0, seed: int | None = None, noise_near: float = 0.0, descent_slope: float | None = None,
                 upright_yaw: str = "nearest", false_close: float = 0.0):
        from openmoo.sim.expert import DESCENT_SLOPE, Expert

        self.expert = Expert(noise=noise, seed=seed, noise_near=noise_near,
                             descent_slope=DESCENT_SLOPE if descent_slope is None else descent_slope, upright_yaw=upright_yaw,
                             false_close=false_close)

    @property
    def noise(self) -> float:
        return self.expert.noise

    @property
    def noise_near(self) -> float:
        return self.expert.noise_near

    @property
    def descent_slope(self) -> float:
        return self.expert.descent_slope

    @property
    def upright_yaw(self) -> str:
        return self.expert.upright_yaw

    @property
    def false_close(self) -> float:
        return self.expert.false_close

    @property
    def false_closed(self) -> bool:
        """Whether the episode under way has had its premature close (``false_close``)."""
        return self.expert.false_closed

    def begin(self, env: TabletopEnv, obs: dict) -> Grounding:
        return Grounding(list(env.episode.instruction.objects))

    def act(self, env: TabletopEnv, obs: dict) -> Step:
        s = self.expert.act(env)
        return Step(s.executed, bool(s.terminate), label=s.action)


# ------------------------------------------------------------------------------ naming the objects
# A query source is asked on each episode's first frame for one query per instruction object, in
# role order: a description (str), an exemplar crop (ImageQuery) or a pixel (Click; a PointedClick when
# read from a pointing gesture); None where none can be made (that object then counts as not found, as a
# detector's miss does).
@dataclass(frozen=True)
class SpatialQuery:
    """A description that several objects may match plus which of them (an
    :class:`openmoo.freeform.Reference`: "the soda can on the left"): :func:`ground` asks the detector
    for every box of ``description`` (and of the reference's anchors), keeps distinct ones and lets
    :func:`openmoo.spatial.resolve` choose one (or say why none: the episode then does not start).

    Catalog expansion: where the catalog is known, ``names`` holds the catalog names the description
    matches ("red soda can", "blue soda can", ...; :func:`openmoo.spatial_scenes.spatial_query` fills
    it) and ``anchor_names`` the same for each anchor description. The detector, which finds an object
    by its own name far more often than by a bare noun, is then asked those names too (in the same
    call), and the candidates are the distinct union of each name's best box and the description's
    boxes above the detector's normal found threshold; an anchor is the best-scored box of its
    description and its names. Objects outside the catalog (a user's new category) have no names:
    they rely on the bare description alone, exactly as without expansion."""

    description: str
    reference: object  # openmoo.freeform.Reference (duck-typed: kind, ordinal, anchors, phrase)
    names: tuple[str, ...] = ()  # catalog names ``description`` matches (other than itself); () = no expansion
    anchor_names: tuple[tuple[str, ...], ...] = ()  # the same per anchor of ``reference`` (() = none for any)

    def __post_init__(self):
        if self.anchor_names and len(self.anchor_names) != len(self.reference.anchors):
            raise ValueError(f"SpatialQuery: {len(self.anchor_names)} anchor_names for {len(self.reference.anchors)} anchors")


Query = str | ImageQuery | Click | SpatialQuery | None
QuerySource = Callable[[TabletopEnv, dict], list]
MODALITIES = ("text", "image", "click", "pointing")  # the paper's ways to say which object; `moo eval --modality`
_KINDS = (("text", str), ("text", SpatialQuery), ("image", ImageQuery), ("pointing", PointedClick), ("click", Click))  # 1st type it is
SPATIAL_TOP_K = 40  # ranked detections asked per description of a SpatialQuery (before distinct boxes are kept)
EXEMPLAR_SEED = 4_000_000  # exemplar scenes' seeds: apart from collection, DAgger, bench, evaluation and detector-bench seeds
EXEMPLAR_MARGIN = 3  # pixels of scene kept around an exemplar's box


def text_queries(env: TabletopEnv, obs: dict) -> list[str]:
    """The instruction's own descriptions (the default)."""
    return list(env.episode.instruction.objects)


def click_queries(env: TabletopEnv, obs: dict) -> list[Click | None]:
    """The centre of each instruction object's ground-truth box in the first frame (from the
    segmentation): exactly the dot a person clicking the middle of the object would make."""
    from openmoo.detect import boxes_from_segmentation

    seg = obs["seg"] if "seg" in obs else env.render_seg()
    boxes = boxes_from_segmentation(seg, list(range(len(env.episode.instruction.objects))))
    return [None if b is None else Click(*box_centre(b)) for b in boxes]


def fixed_queries(queries: list[Query]) -> QuerySource:
    """The same queries in every episode (`moo run --image-query` / `--click`)."""
    queries = list(queries)
    return lambda env, obs: list(queries)


class ExemplarQueries:
    """Image queries for evaluation: for each instruction object, a crop of the same object from a
    different scene: the skill's scene with the same instruction objects (so in the same starting
    pose, e.g. lying for place_upright) but another layout and distractors, rendered with a seed of
    its own that depends on skill, split and objects alone (the same crop in every worker and on
    resume), always in the default variant (a picture taken elsewhere), and cut out of the object's
    segmentation box with ``margin`` pixels around it. Crops are kept in memory and, with
    ``cache_dir``, as PNGs there (to look at, and read back by other workers)."""

    def __init__(self, cache_dir: str | Path | None = None, margin: int = EXEMPLAR_MARGIN):
        self.cache_dir = None if cache_dir is None else Path(cache_dir)
        self.margin = margin
        self._crops: dict[tuple, list] = {}
        self._env: TabletopEnv | None = None

    def __call__(self, env: TabletopEnv, obs: dict) -> list[ImageQuery | None]:
        ep = env.episode
        key = (ep.skill, ep.split, tuple(o.spec.id for o in ep.objects[: len(ep.instruction.objects)]))
        if key not in self._crops:
            self._crops[key] = self._read(key) or self._render(env, key)
        return [None if c is None else ImageQuery(c, f"exemplar of {n}") for c, n in zip(self._crops[key], ep.instruction.objects)]

    @staticmethod
    def seed(key: tuple) -> int:
        return EXEMPLAR_SEED + zlib.crc32(repr(key).encode()) % 1_000_000

    def crop(self, rgb: np.ndarray, seg: np.ndarray, index: int) -> np.ndarray | None:
        ys, xs = np.nonzero(seg == index)
        if len(xs) == 0:
            return None
        m, (h, w) = self.margin, seg.shape
        return np.ascontiguousarray(rgb[max(ys.min() - m, 0) : min(ys.max() + 1 + m, h), max(xs.min() - m, 0) : min(xs.max() + 1 + m, w)])

    def _render(self, env: TabletopEnv, key: tuple) -> list:
        skill, split, ids = key
        if self._env is None or self._env.image_size != env.image_size or self._env.catalog is not env.catalog:
            self._env = TabletopEnv(skill=skill, split=split, image_size=env.image_size, catalog=env.catalog)
        obs, _ = self._env.reset(seed=self.seed(key), options={"skill": skill, "split": split, "objects": list(ids)})
        crops = [self.crop(obs["rgb"], obs["seg"], i) for i in range(len(ids))]
        if self.cache_dir is not None:
            from PIL import Image

            self.cache_dir.mkdir(parents=True, exist_ok=True)
            for path, c in zip(self._paths(key), crops):
                if c is not None:  # written whole or not at all: another worker may be reading
                    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
                    Image.fromarray(c).save(tmp, format="PNG")
                    os.replace(tmp, path)
        return crops

    def _read(self, key: tuple) -> list | None:
        if self.cache_dir is None or not all(p.exists() for p in self._paths(key)):
            return None
        from PIL import Image

        return [np.asarray(Image.open(p).convert("RGB")) for p in self._paths(key)]

    def _paths(self, key: tuple) -> list[Path]:
        skill, split, ids = key
        return [self.cache_dir / f"{skill}-{split}-{'+'.join(ids)}.{i}.png" for i in ids]


def modality_queries(modality: str, detector: str = "miniowl", cache_dir: str | Path | None = None) -> QuerySource:
    """The query source of an evaluation modality, checked against the mask source: ``text`` (the
    instruction's descriptions), ``image`` (:class:`ExemplarQueries`, crops cached under
    ``cache_dir``), ``click`` (:func:`click_queries`; the detector is not used), ``pointing``
    (:class:`~openmoo.pointing.PointingQueries`, gesture frames saved under ``cache_dir``; no detector)."""
    if modality not in MODALITIES:
        raise ValueError(f"unknown modality {modality!r}; valid: {', '.join(MODALITIES)}")
    if modality != "text" and detector == NO_MASK:
        raise ValueError(f"modality {modality} makes a mask, detector {NO_MASK!r} is the no-mask control: choose one")
    if modality == "image" and detector == "oracle":
        raise ValueError("the oracle detector resolves text queries only; modality image needs a learned detector (e.g. miniowl)")
    if modality == "image":
        return ExemplarQueries(cache_dir)
    if modality == "pointing":
        return PointingQueries(cache_dir)
    return {"text": text_queries, "click": click_queries}[modality]


def modality_of(queries: list[Query]) -> str:
    """text, image, click or pointing (text+image where an episode mixes descriptions and exemplars)."""
    kinds = {next(m for m, t in _KINDS if isinstance(q, t)) for q in queries if q is not None}
    return "+".join(m for m in MODALITIES if m in kinds) or "none"


def query_label(query: Query, name: str) -> str:
    """The query in words, for records and not-found messages."""
    if isinstance(query, ImageQuery):
        return f"{name} (image query {query.name})"
    if isinstance(query, PointedClick):
        return f"{name} (pointed at {query.x:g}, {query.y:g})"
    if isinstance(query, Click):
        return f"{name} (click at {query.x:g}, {query.y:g})"
    if isinstance(query, SpatialQuery):
        return f"{query.description} ({query.reference.phrase})"
    return f"{name} (no query)" if query is None else query


def ground(detector: str, rgb: np.ndarray, queries: list[Query], seg: np.ndarray | None = None) -> list:
    """One box per query (None: not found). A click is its own zero-size box, no detector;
    descriptions and exemplars go to the detector in one call. An episode's objects are either all
    clicked or all detected (the oracle reads object i at query i)."""
    from openmoo.detect import first_frame_boxes

    asked = [q for q in queries if q is not None]
    if any(isinstance(q, Click) for q in asked):
        if not all(isinstance(q, Click) for q in asked):
            raise ValueError(f"clicks name every object of an episode or none; got {modality_of(queries)}")
        return [None if q is None else q.box for q in queries]
    if any(isinstance(q, SpatialQuery) for q in asked):
        return _ground_spatial(detector, rgb, queries)
    found = iter(first_frame_boxes(detector, rgb, asked, seg=seg) if asked else [])
    return [None if q is None else next(found) for q in queries]


def ranked_detections(detector, rgb: np.ndarray, descriptions: list[str], top_k: int = SPATIAL_TOP_K) -> list[list]:
    """Every box the detector ranks for each description with its score, (box, score) best first, up
    to ``top_k`` per description, in one call."""
    from openmoo.detect import check_image, get_detector
    from openmoo.instruction import detector_prompt

    if detector == "oracle" or detector == NO_MASK:
        raise ValueError(f"a spatial reference ('the soda can on the left') needs every box of a description, from a learned "
                         f"detector (e.g. miniowl); detector {detector!r} gives none")
    det = get_detector(detector) if isinstance(detector, str) else detector
    # the shipped miniowl's found / not-found threshold (0) misses instances a bare noun matches less well
    kw = {"threshold": SPATIAL_MINIOWL_THRESHOLD} if is_miniowl(detector) else {}
    results = det.detect(check_image(rgb), [detector_prompt(d) for d in descriptions], top_k=top_k, **kw)
    return [[(d.box_xyxy, float(d.score)) for d in r.detections] for r in results]


# miniowl's logit threshold for the boxes a spatial reference chooses among: a bare noun ("soda can")
# scores the category's instances lower than their own names; on 70 bench scenes threshold 0 resolved
# 48 %, -1.5 66 %, -3 77 % (python -m openmoo.spatial_scenes --bench). Without catalog names it is
# the bare description's threshold; with them (SpatialQuery.names) the names' best boxes are kept
# down to it.
SPATIAL_MINIOWL_THRESHOLD = -3.0
# with catalog names, the bare description keeps only the boxes miniowl calls found (its normal
# threshold, logit 0): its boxes below that added more false candidates than instances on the bench
# (198 scenes: 85.9 % with them at -3, 91.9 % at 0, 93.4 % with none; see the README)
SPATIAL_EXPANDED_MINIOWL_THRESHOLD = 0.0


def is_miniowl(detector) -> bool:
    """A shipped miniowl version by name (miniowl, miniowl-v2, miniowl-v5): the spatial thresholds
    above are in its logits (measured on version 4, the default; version 5 on the same bench: README)."""
    return isinstance(detector, str) and (detector == "miniowl" or detector.startswith("miniowl-"))


def _found_score(detector) -> float:
    """The score above which a bare description's box counts where catalog names are asked too: for
    miniowl (asked down to SPATIAL_MINIOWL_THRESHOLD) its normal found threshold; any other detector
    was asked at its own threshold, so every box it returned."""
    return float(1.0 / (1.0 + np.exp(-SPATIAL_EXPANDED_MINIOWL_THRESHOLD))) if is_miniowl(detector) else -np.inf


def _candidates(q: SpatialQuery, ranked: dict, found: float) -> list:
    """The distinct boxes ``q``'s reference chooses among. Without catalog names: every ranked box of
    the bare description (as before expansion). With them: the best box of each name and the bare
    description's boxes scored above ``found``, best score first, so that where two overlap (one
    object) the box kept is the one the detector scored highest (mostly the object's own name's)."""
    from openmoo.spatial import distinct

    if not q.names:
        return distinct([b for b, _ in ranked[q.description]])
    pool = [d for d in ranked[q.description] if d[1] > found] + [ranked[n][0] for n in q.names if ranked[n]]
    return distinct([b for b, _ in sorted(pool, key=lambda d: -d[1])])


def _anchor_box(ranked: dict, anchor: str, names: tuple[str, ...]):
    """An anchor's box: the best-scored of its description's and its catalog names' best boxes (None: not found)."""
    tops = [ranked[t][0] for t in (anchor, *names) if ranked[t]]
    return max(tops, key=lambda d: d[1])[0] if tops else None


def _ground_spatial(detector, rgb: np.ndarray, queries: list[Query]) -> list:
    """Descriptions, exemplars and spatial queries: every description's ranked boxes in one detector
    call (with a spatial query's catalog names, where it has them: :class:`SpatialQuery`), distinct
    instances kept, each reference resolved ("other" last: it excludes the box chosen for the
    instruction's other object). Raises SpatialError when a reference cannot be satisfied."""
    from openmoo.spatial import resolve

    if any(isinstance(q, ImageQuery) for q in queries):
        raise ValueError("a spatial reference and an image query in one episode: give the objects as text")
    texts: list[str] = []
    for q in queries:
        if isinstance(q, SpatialQuery):
            texts += [q.description, *q.names, *q.reference.anchors, *(n for ns in q.anchor_names for n in ns)]
        elif isinstance(q, str):
            texts.append(q)
    texts = list(dict.fromkeys(texts))
    ranked = dict(zip(texts, ranked_detections(detector, rgb, texts)))
    found = _found_score(detector)
    h, w = rgb.shape[:2]
    boxes: list = [None] * len(queries)
    order = sorted(range(len(queries)), key=lambda k: isinstance(queries[k], SpatialQuery) and queries[k].reference.kind == "other")
    for k in order:
        q = queries[k]
        if isinstance(q, str):
            boxes[k] = ranked[q][0][0] if ranked[q] else None
        elif isinstance(q, SpatialQuery):
            cands = _candidates(q, ranked, found)
            anchor_names = q.anchor_names or ((),) * len(q.reference.anchors)
            anchors = [_anchor_box(ranked, a, ns) for a, ns in zip(q.reference.anchors, anchor_names)]
            exclude = next((boxes[j] for j in range(len(queries)) if j != k and boxes[j] is not None), None)
            boxes[k] = cands[resolve(q.reference, cands, (w, h), anchors=anchors, exclude=exclude, name=q.description)]
    return boxes


class PolicyAgent:
    """A learned policy with its detector. For policies that read a mask, the detector runs once on
    the first frame and the box centres become the mask (``oracle``: the simulator's segmentation;
    ``none``: an all-zero mask, the no-grounding control). ``queries`` says how the objects are
    named to the detector (default :func:`text_queries`; see the query sources above). Without a
    ``detector``, the one whose masks the policy trained on (``openmoo.policy.trained_detector``)."""

    def __init__(self, policy, detector: str | None = None, name: str | None = None, queries: QuerySource | None = None):
        if not detector:
            from openmoo.policy import trained_detector

            detector = trained_detector(getattr(policy, "meta", {}))
        if queries is not None and queries is not text_queries and detector == NO_MASK:
            raise ValueError(f"detector {NO_MASK!r} (the no-mask control) reads no queries; give it none")
        self.policy, self.detector = policy, detector
        self.queries = queries or text_queries
        self.name = name or policy.config.kind
        self.image_size = policy.config.image_size

    def begin(self, env: TabletopEnv, obs: dict) -> Grounding:
        ins = env.episode.instruction
        g = Grounding(list(ins.objects))
        mask = box_size = None
        if self.policy.uses_mask and self.detector == NO_MASK:
            mask = np.zeros((self.image_size, self.image_size), np.float32)
            box_size = np.zeros((len(VALUES), 2), np.float32)
        elif self.policy.uses_mask:
            queries = self.queries(env, obs)
            if len(queries) != len(g.names):
                raise ValueError(f"{ins.text!r} names {len(g.names)} object(s); got {len(queries)} queries")
            g.modality, g.queries = modality_of(queries), [query_label(q, n) for q, n in zip(queries, g.names)]
            seg = env.render_seg() if self.detector == "oracle" else None
            try:
                g.boxes = ground(self.detector, obs["rgb"], queries, seg=seg)
            except SpatialError as e:  # "the second soda can from the left" with one found: said, not guessed
                g.boxes, g.not_found = [None] * len(queries), str(e)
                return g
            try:
                mask = render_mask(g.boxes, self.image_size, env.image_size, g.queries)
            except ObjectNotFound as e:
                g.not_found = str(e)
                return g
            box_size = box_sizes(g.boxes, env.image_size)
        if getattr(self.policy, "reads_boxes", False):
            self.policy.reset(ins, mask, box_size=box_size)
        else:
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

    def __init__(self, agent: Agent, beta: float = 0.0, seed: int | None = None, descent_slope: float | None = None,
                 upright_yaw: str = "nearest"):
        from openmoo.sim.expert import DESCENT_SLOPE, Expert

        if not 0.0 <= beta <= 1.0:
            raise ValueError(f"beta (the expert's share of executed steps) must be in [0, 1], got {beta}")
        self.agent, self.beta = agent, beta
        self.expert = Expert(descent_slope=DESCENT_SLOPE if descent_slope is None else descent_slope, upright_yaw=upright_yaw)
        self.rng = np.random.default_rng(seed)
        self.name, self.image_size = f"{agent.name} (expert labels)", agent.image_size

    @property
    def descent_slope(self) -> float:
        return self.expert.descent_slope

    @property
    def upright_yaw(self) -> str:
        return self.expert.upright_yaw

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


def policy_detector(ref: str, detector: str | None = None) -> str:
    """``detector``, or else the one whose masks the policy ``ref`` (a shipped name, a checkpoint
    folder, or ``expert``) trained on, as `moo train --detector` recorded it
    (``openmoo.policy.trained_detector``). A policy evaluated with another detector's masks than its
    training's is a different experiment, so that takes a ``--detector``."""
    if detector:
        return detector
    from openmoo.policy import DEFAULT_DETECTOR, policy_record, trained_detector

    if ref == "expert":
        return DEFAULT_DETECTOR
    return trained_detector(policy_record(ref))  # an unreadable folder: {} here, and loading it says why


def make_agent(ref: str, detector: str | None = None, queries: QuerySource | None = None):
    """``expert``, a shipped policy name (moo, rt1, vima_like) or a checkpoint folder, with its
    detector (default: the one it trained with) and query source (the expert reads privileged state
    and neither)."""
    if ref == "expert":
        return ExpertAgent()
    from openmoo.policy import load_named

    return PolicyAgent(load_named(ref), detector, name=policy_label(ref), queries=queries)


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
    ending: str  # "success", or how it failed (openmoo.sim.skills.ENDINGS: "never grasped", "object not found", ...)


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
        ending=info.get("ending", "failed") if found else "object not found",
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
        if g.boxes is None:
            header = result.agent
        elif g.modality in ("click", "pointing"):
            header = "clicks = mask dots" if g.modality == "click" else "pointed at = mask dots"
        else:
            header = "detections + mask dots" if g.modality == "text" else f"{g.modality} queries: detections + mask dots"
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


__all__ = ["MODALITIES", "Agent", "Click", "EpisodeResult", "EpisodeVideo", "ExemplarQueries", "ExpertAgent", "Grounding", "ImageQuery",
           "PointedClick", "PointingQueries", "PolicyAgent", "Query", "QuerySource", "RelabelledAgent", "SpatialQuery", "Step", "click_queries",
           "fixed_queries", "ground", "make_agent", "modality_of", "modality_queries", "policy_label", "query_label", "run_episode",
           "text_queries"]
