"""`moo bench-detector`: top-1 centre hit rates by query type and split, absent-object rejection,
and latency, on fresh hard scenes (each target has a same-colour and a same-category distractor
where the catalog has them); beside them, on scene streams of their own, lying objects, generated
unseen objects (procedural objects of the held-out generator seed) and, given catalog files, the
objects of a user catalog.

    moo bench-detector --scenes 500
    bench_detector({"miniowl": det}, 200, catalog_files=("tests/data/user_catalog.yaml",))
"""

from __future__ import annotations

import collections
import time

import numpy as np
from tqdm import tqdm

from openmoo.catalog import load_catalog
from openmoo.detect.base import ImageQuery
from openmoo.detect.heldout import HELDOUT_OBJECTS, HELDOUT_PARAPHRASE, synonym_queries
from openmoo.detect.oracle import OracleDetector
from openmoo.detect.training.scenes import (MIN_PIXELS, attribute_negatives, crop, describes, hard_distractors,
                                            heldout_generated_objects, render_scene)
from openmoo.instruction import detector_prompt

BENCH_SEED = 3_000_000
CALIBRATION_SEED = 3_500_000  # threshold calibration scenes, disjoint from the benchmark's
GENERATED_SEED = BENCH_SEED + 2  # scene streams of the generated and the user-catalog rows
USER_SEED = BENCH_SEED + 3
GENERATED_POOL = 500  # held-out generated objects the generated scenes draw from
SPLIT_OF = {"core": "seen", "diverse": "seen", "unseen_object": "unseen_object", "unseen_category": "unseen_category", "open_world": "open_world"}


def bench_scenes(scenes: int, seed: int = BENCH_SEED, progress: bool = True):
    """Yield (rgb, seg, scene objects, queries, kinds, split) for each usable benchmark scene."""
    cat = load_catalog()
    objs = [o for o in cat if not o.shape.container]  # containers are references, seldom queried
    all_objs = list(cat)
    rng = np.random.default_rng(seed)
    for k in tqdm(range(scenes), desc="bench-detector", unit="scene", disable=not progress):
        target = objs[k % len(objs)] if k < len(objs) else objs[rng.integers(len(objs))]
        rgb, seg, scene = render_scene(all_objs, rng, first=target, extra=hard_distractors(target, all_objs, rng), n_range=(3, 5))
        if (seg == 0).sum() < MIN_PIXELS:
            continue
        queries, kinds = [], []
        heldout = target.id in HELDOUT_OBJECTS
        queries.append(detector_prompt(target.descriptions[0]))
        kinds.append("heldout_object" if heldout else "description")
        if not heldout:
            queries.append(detector_prompt(target.descriptions[HELDOUT_PARAPHRASE]))
            kinds.append("heldout_paraphrase")
            syn = synonym_queries(target)
            if syn:
                queries.append(detector_prompt(syn[rng.integers(len(syn))]))
                kinds.append("synonym")
        # an exemplar of the same object from another scene
        r2, s2, _ = render_scene(all_objs, rng, first=target, n_range=(2, 3))
        if (s2 == 0).sum() >= MIN_PIXELS:
            queries.append(ImageQuery(crop(r2, s2, 0), target.name))
            kinds.append("image_query")
        present = {o.id for o in scene}
        absent = [o for o in all_objs if o.id not in present and o.category not in {s.category for s in scene}]
        queries.append(detector_prompt(absent[rng.integers(len(absent))].descriptions[0]))
        kinds.append("absent")
        yield rgb, seg, scene, queries, kinds, SPLIT_OF[target.split]


def _centre_hit(r, seg) -> bool:
    if not r.found:
        return False
    cx, cy = r.best.centre
    return bool(seg[min(int(cy), seg.shape[0] - 1), min(int(cx), seg.shape[1] - 1)] == 0)


def _score(tally: dict, name: str, det, rgb, seg, queries: list, kinds: list) -> list:
    """Run one detector on one scene's queries and count hits (``*absent``: rejections); the
    oracle skips image queries. Returns the (kind, hit) of each query asked."""
    usable = [(q, kd) for q, kd in zip(queries, kinds) if name != "oracle" or not isinstance(q, ImageQuery)]
    out = []
    for (q, kd), r in zip(usable, det.detect(rgb, [q for q, _ in usable])):
        if kd.endswith("absent"):
            tally[f"{kd}_rejected"][0] += int(not r.found)
            tally[f"{kd}_rejected"][1] += 1
            continue
        hit = _centre_hit(r, seg)
        tally[kd][0] += hit
        tally[kd][1] += 1
        out.append((kd, hit))
    return out


def bench_detector(detectors: dict, scenes: int = 500, seed: int = BENCH_SEED, progress: bool = True,
                   catalog_files: tuple[str, ...] = ()) -> dict:
    """Every row for every detector (and the oracle) on the same scenes: the main stream of
    ``scenes`` hard scenes, then lying objects (scenes / 5), generated unseen objects (``scenes``)
    and, with ``catalog_files``, the user catalog's objects (``scenes``), each a stream of its own
    so the rows before them stay comparable across versions."""
    names = [*detectors, "oracle"]
    tallies: dict = {name: collections.defaultdict(lambda: [0, 0]) for name in names}
    for rgb, seg, scene, queries, kinds, split in bench_scenes(scenes, seed, progress):
        oracle = OracleDetector(seg, {i: list(o.descriptions) for i, o in enumerate(scene)})
        for name, det in [*detectors.items(), ("oracle", oracle)]:
            for kd, hit in _score(tallies[name], name, det, rgb, seg, queries, kinds):
                if kd in ("description", "heldout_object"):
                    tallies[name][f"split:{split}"][0] += hit
                    tallies[name][f"split:{split}"][1] += 1
    streams = [generated_scenes(scenes, progress=progress)]
    if catalog_files:
        streams.append(user_catalog_scenes(catalog_files, scenes, progress=progress))
    for stream in streams:
        for rgb, seg, scene, queries, kinds in stream:
            oracle = OracleDetector(seg, {i: list(o.descriptions) for i, o in enumerate(scene)})
            for name, det in [*detectors.items(), ("oracle", oracle)]:
                _score(tallies[name], name, det, rgb, seg, queries, kinds)
    out = {name: {k: {"hits": v[0], "total": v[1], "rate": v[0] / max(v[1], 1)} for k, v in t.items()} for name, t in tallies.items()}
    for name, det in detectors.items():  # a separate scene stream, so the rows above stay comparable across versions
        out[name]["lying_object"] = lying_hit_rate(det, max(20, scenes // 5), progress=progress)
    return out


def generated_scenes(scenes: int, seed: int = GENERATED_SEED, pool_size: int = GENERATED_POOL, progress: bool = True):
    """Yield (rgb, seg, scene objects, queries, kinds) with a generated object of the held-out
    generator seed as object 0 (each of the pool in turn), a generated or catalog object of its
    colour and another shape and one of its kind and another colour beside it where there are
    such, and catalog distractors, none of which its description fits (``scenes.describes``).
    Queries: its name ("generated_object"), another of its phrasings ("generated_paraphrase"), and
    an absent generated object that describes nothing present, a hard one where possible
    ("generated_absent")."""
    pool = heldout_generated_objects(pool_size)
    catalog = list(load_catalog())
    rng = np.random.default_rng(seed)
    for k in tqdm(range(scenes), desc="generated objects", unit="scene", disable=not progress):
        target = pool[k % len(pool)]
        fill = [o for o in catalog if not describes(target, o) and not describes(o, target)]
        extra = attribute_negatives([target], pool + [o for o in fill if not o.shape.container], rng)
        rgb, seg, scene = render_scene(fill, rng, first=target, extra=extra, n_range=(3, 5))
        if (seg == 0).sum() < MIN_PIXELS:
            continue
        queries = [detector_prompt(target.descriptions[0]), detector_prompt(target.descriptions[1 + rng.integers(len(target.descriptions) - 1)])]
        kinds = ["generated_object", "generated_paraphrase"]
        hard = [o for o in attribute_negatives(scene, pool, rng) if o not in scene]
        absent = hard or [o for o in pool if not any(describes(o, p) or describes(p, o) for p in scene)]
        queries.append(detector_prompt(absent[rng.integers(len(absent))].descriptions[0]))
        kinds.append("generated_absent")
        yield rgb, seg, scene, queries, kinds


def user_catalog_scenes(catalog_files: tuple[str, ...], scenes: int, seed: int = USER_SEED, progress: bool = True):
    """Yield (rgb, seg, scene objects, queries, kinds) with an object of the user catalog files as
    object 0 (each in turn, containers excepted), hard distractors as in the main stream, and as
    queries its prompt ("user_object") and one of its paraphrases ("user_paraphrase")."""
    files = [str(f) for f in catalog_files]
    cat = load_catalog(files)
    user = [o for o in cat if o.source in files and not o.shape.container]
    if not user:
        raise ValueError(f"no object to query in {', '.join(files)} (containers are not queried)")
    all_objs = list(cat)
    rng = np.random.default_rng(seed)
    for k in tqdm(range(scenes), desc="user catalog objects", unit="scene", disable=not progress):
        target = user[k % len(user)]
        rgb, seg, scene = render_scene(all_objs, rng, first=target, extra=hard_distractors(target, all_objs, rng), n_range=(3, 5))
        if (seg == 0).sum() < MIN_PIXELS:
            continue
        queries = [detector_prompt(target.descriptions[0]), detector_prompt(target.descriptions[1 + rng.integers(len(target.descriptions) - 1)])]
        yield rgb, seg, scene, queries, ["user_object", "user_paraphrase"]


def lying_hit_rate(detector, scenes: int = 100, seed: int = BENCH_SEED + 1, progress: bool = False) -> dict:
    """Top-1 centre hits on objects lying on their side (place-upright scenes, the first description)."""
    cat = load_catalog()
    objs = [o for o in cat if not o.shape.container]
    rng = np.random.default_rng(seed)
    hits = total = 0
    for k in tqdm(range(scenes), desc="lying objects", unit="scene", disable=not progress):
        target = objs[rng.integers(len(objs))]
        rgb, seg, _ = render_scene(list(cat), rng, first=target, n_range=(3, 5), skill="place_upright")
        if (seg == 0).sum() < MIN_PIXELS:
            continue
        hits += _centre_hit(detector.detect(rgb, [detector_prompt(target.descriptions[0])])[0], seg)
        total += 1
    return {"hits": hits, "total": total, "rate": hits / max(total, 1)}


REFERENCE_SEED = CALIBRATION_SEED + 7  # reference scenes for per-query calibration


def reference_images(n: int, seed: int = REFERENCE_SEED) -> list[np.ndarray]:
    """``n`` random training-like scenes of catalog objects (the per-query calibration's references)."""
    rng = np.random.default_rng(seed)
    objs = list(load_catalog())
    return [render_scene(objs, rng)[0] for _ in range(n)]


def threshold_sweep(detector, thresholds: list[float], scenes: int = 300, seed: int = CALIBRATION_SEED, progress: bool = True,
                    references: int = 0) -> list[dict]:
    """Hit and rejection rates of a detector with a ``threshold`` attribute (on logits) for each
    candidate threshold, on scenes from ``seed`` (by default not the benchmark's) and as many
    generated-object scenes (seed + 2): a threshold only decides found / not found, the best box is
    the same, so one pass scores them all. ``references`` > 0 (miniowl): calibrate each query
    against that many reference scenes first (``set_reference``), so the thresholds are on the
    calibrated z-scores."""
    import itertools
    import math

    saved = detector.threshold
    detector.threshold = -math.inf
    if references:
        detector.set_reference(reference_images(references))
    rows = []  # (kind, best score or None, centre hit)
    try:
        stream = itertools.chain(((r, s, q, k) for r, s, _, q, k, _ in bench_scenes(scenes, seed, progress)),
                                 ((r, s, q, k) for r, s, _, q, k in generated_scenes(scenes, seed + 2, progress=progress)))
        for rgb, seg, queries, kinds in stream:
            for kd, r in zip(kinds, detector.detect(rgb, queries)):
                rows.append((kd, r.best.score if r.found else None, _centre_hit(r, seg)))
    finally:
        detector.threshold = saved
        if references:
            detector.set_reference(None)
    out = []
    for t in thresholds:
        p = 1 / (1 + math.exp(-t))
        tally: dict = collections.defaultdict(lambda: [0, 0])
        for kd, score, hit in rows:
            found = score is not None and score > p
            key = f"{kd}_rejected" if kd.endswith("absent") else kd
            tally[key][0] += (not found) if kd.endswith("absent") else (found and hit)
            tally[key][1] += 1
        out.append({"threshold": t} | {k: v[0] / max(v[1], 1) for k, v in tally.items()})
    return out


def latency_ms(detector, image: np.ndarray, queries: list, runs: int = 30) -> float:
    detector.detect(image, queries)  # warm-up; caches text embeddings
    t = time.perf_counter()
    for _ in range(runs):
        detector.detect(image, queries)
    return (time.perf_counter() - t) / runs * 1e3


def owlvit_b32_latency_ms(runs: int = 3, bf16: bool | None = None) -> float:
    """The OWL-ViT B/32 architecture (random weights, 768 x 768, 2 text queries) on this CPU (bf16
    autocast where the CPU has it, by default)."""
    import torch
    from transformers import OwlViTConfig, OwlViTForObjectDetection

    from openmoo.hardware import fast_bf16

    bf16 = fast_bf16() if bf16 is None else bf16
    model = OwlViTForObjectDetection(OwlViTConfig()).eval()
    pix = torch.randn(1, 3, 768, 768)
    ids = torch.randint(0, 1000, (2, 16))
    mask = torch.ones_like(ids)
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
        model(input_ids=ids, pixel_values=pix, attention_mask=mask)
        t = time.perf_counter()
        for _ in range(runs):
            model(input_ids=ids, pixel_values=pix, attention_mask=mask)
    return (time.perf_counter() - t) / runs * 1e3


ORDER = ["description", "lying_object", "heldout_paraphrase", "synonym", "heldout_object", "image_query", "absent_rejected",
         "split:seen", "split:unseen_object", "split:unseen_category", "split:open_world",
         "generated_object", "generated_paraphrase", "generated_absent_rejected", "user_object", "user_paraphrase"]
LABELS = {"generated_object": "generated unseen objects", "generated_paraphrase": "generated unseen objects, another phrasing",
          "generated_absent_rejected": "absent generated objects reported not found", "user_object": "user catalog objects",
          "user_paraphrase": "user catalog objects, a paraphrase"}


def format_report(rep: dict, latency: dict) -> str:
    names = list(rep)
    lines = ["| measure | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for k in ORDER:
        if not any(k in rep[n] for n in names):
            continue  # e.g. no user catalog given
        cells = []
        for n in names:
            v = rep[n].get(k)
            cells.append(f"{v['rate']:.1%} ({v['hits']}/{v['total']})" if v else "-")
        lines.append(f"| {LABELS.get(k, k.replace('_', ' '))} | " + " | ".join(cells) + " |")
    lines.append("")
    lines += [f"latency {k}: {v:.1f} ms" for k, v in latency.items()]
    return "\n".join(lines)
