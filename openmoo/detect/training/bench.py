"""`moo bench-detector`: top-1 centre hit rates by query type and split, absent-object rejection,
and latency, on fresh hard scenes (each target has a same-colour and a same-category distractor
where the catalog has them).

    moo bench-detector --scenes 500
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
from openmoo.detect.training.scenes import MIN_PIXELS, crop, hard_distractors, render_scene
from openmoo.instruction import detector_prompt

BENCH_SEED = 3_000_000
CALIBRATION_SEED = 3_500_000  # threshold calibration scenes, disjoint from the benchmark's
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


def bench_detector(detectors: dict, scenes: int = 500, seed: int = BENCH_SEED, progress: bool = True) -> dict:
    tallies: dict = {name: collections.defaultdict(lambda: [0, 0]) for name in [*detectors, "oracle"]}
    for rgb, seg, scene, queries, kinds, split in bench_scenes(scenes, seed, progress):
        oracle = OracleDetector(seg, {i: list(o.descriptions) for i, o in enumerate(scene)})
        for name, det in [*detectors.items(), ("oracle", oracle)]:
            usable = [(q, kd) for q, kd in zip(queries, kinds) if name != "oracle" or not isinstance(q, ImageQuery)]
            results = det.detect(rgb, [q for q, _ in usable])
            for (q, kd), r in zip(usable, results):
                t = tallies[name]
                if kd == "absent":
                    t["absent_rejected"][0] += int(not r.found)
                    t["absent_rejected"][1] += 1
                    continue
                hit = _centre_hit(r, seg)
                t[kd][0] += hit
                t[kd][1] += 1
                if kd in ("description", "heldout_object"):
                    t[f"split:{split}"][0] += hit
                    t[f"split:{split}"][1] += 1
    out = {name: {k: {"hits": v[0], "total": v[1], "rate": v[0] / max(v[1], 1)} for k, v in t.items()} for name, t in tallies.items()}
    for name, det in detectors.items():  # a separate scene stream, so the rows above stay comparable across versions
        out[name]["lying_object"] = lying_hit_rate(det, max(20, scenes // 5), progress=progress)
    return out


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


def threshold_sweep(detector, thresholds: list[float], scenes: int = 300, seed: int = CALIBRATION_SEED, progress: bool = True) -> list[dict]:
    """Hit and rejection rates of a detector with a ``threshold`` attribute (on logits) for each
    candidate threshold, on scenes from ``seed`` (by default not the benchmark's): a threshold
    only decides found / not found, the best box is the same, so one pass scores them all."""
    import math

    saved = detector.threshold
    detector.threshold = -math.inf
    rows = []  # (kind, best score or None, centre hit)
    try:
        for rgb, seg, _, queries, kinds, _ in bench_scenes(scenes, seed, progress):
            for kd, r in zip(kinds, detector.detect(rgb, queries)):
                rows.append((kd, r.best.score if r.found else None, _centre_hit(r, seg)))
    finally:
        detector.threshold = saved
    out = []
    for t in thresholds:
        p = 1 / (1 + math.exp(-t))
        tally: dict = collections.defaultdict(lambda: [0, 0])
        for kd, score, hit in rows:
            found = score is not None and score > p
            if kd == "absent":
                tally["absent_rejected"][0] += not found
            else:
                tally[kd][0] += found and hit
            tally["absent_rejected" if kd == "absent" else kd][1] += 1
        out.append({"threshold": t} | {k: v[0] / max(v[1], 1) for k, v in tally.items()})
    return out


def latency_ms(detector, image: np.ndarray, queries: list, runs: int = 30) -> float:
    detector.detect(image, queries)  # warm-up; caches text embeddings
    t = time.perf_counter()
    for _ in range(runs):
        detector.detect(image, queries)
    return (time.perf_counter() - t) / runs * 1e3


def owlvit_b32_latency_ms(runs: int = 3, bf16: bool = True) -> float:
    """The OWL-ViT B/32 architecture (random weights, 768 x 768, 2 text queries) on this CPU."""
    import torch
    from transformers import OwlViTConfig, OwlViTForObjectDetection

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
         "split:seen", "split:unseen_object", "split:unseen_category", "split:open_world"]


def format_report(rep: dict, latency: dict) -> str:
    names = list(rep)
    lines = ["| measure | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for k in ORDER:
        cells = []
        for n in names:
            v = rep[n].get(k)
            cells.append(f"{v['rate']:.1%} ({v['hits']}/{v['total']})" if v else "-")
        lines.append(f"| {k.replace('_', ' ')} | " + " | ".join(cells) + " |")
    lines.append("")
    lines += [f"latency {k}: {v:.1f} ms" for k, v in latency.items()]
    return "\n".join(lines)
