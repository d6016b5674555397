"""Why does an evaluation report "object not found"? The detector's scores on the instruction objects.

    python recipes/not_found_check.py results/gen/moo
    python recipes/not_found_check.py results/gen/moo --detector runs/miniowl-bal --per-object 10

Reads a `moo eval` folder of text queries (``eval.json`` names the detector it ran with;
``--detector`` asks another miniowl), rebuilds the first frame of its episodes (the same skill,
split, variant and seed, so the same scene; an episode whose rebuilt instruction differs from the
record's is skipped and counted) and puts each episode's instruction objects to the detector as
the evaluation did. Per object (the objects some "not found" episode missed, and with ``--all``
every instruction object; up to ``--per-object`` episodes each, those that missed it first) it
prints how many of those episodes missed it, the median and lowest score of its best box, how
often that box's centre lies on the object's own pixels, and how often the detector finds it at
its threshold. Where an episode missed both of its objects, the evaluation's reason names one (the
second), so only that one counts as missed there.

Reading it: a best box on the object with a score under the found score is a confidence miss (the
object is localised, and rejected); a best box elsewhere is a localisation miss.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from openmoo.detect import get_detector
from openmoo.episode import is_miniowl, text_queries
from openmoo.sim.env import TabletopEnv

IMAGE_SIZE = 128  # the camera frames the policies (and so the evaluations' detectors) see


_MISSED = re.compile(r"object not found: (.+?) was not found")  # openmoo.mask.render_mask's wording


def _missed(record: dict, query) -> bool:
    """Whether this evaluation record's "object not found" names ``query`` (openmoo.mask.render_mask's wording)."""
    m = _MISSED.match(record.get("reason", "")) if record.get("not_found") else None
    return bool(m) and m.group(1) == str(query)


def check(folder: Path, detector: str | None, per_object: int, every: bool) -> tuple[str, list[dict], float, int]:
    """(detector name, one row per object, the detector's found score, episodes skipped as other scenes)."""
    records = folder / "episodes.jsonl"
    if not records.exists():
        raise SystemExit(f"not_found_check: {records} does not exist; give a `moo eval --out` folder (e.g. results/gen/moo)")
    eps = [json.loads(line) for line in records.read_text().splitlines() if line.strip()]
    meta = json.loads((folder / "eval.json").read_text()) if (folder / "eval.json").exists() else {}
    if meta.get("modality", "text") != "text":
        raise SystemExit(f"not_found_check: {folder} was evaluated with {meta['modality']} queries; this check rebuilds text "
                         "queries only")
    name = detector or meta.get("detector")
    if not name:
        raise SystemExit(f"not_found_check: {folder} has no eval.json naming its detector; give --detector NAME")
    if not (is_miniowl(name) or Path(name).is_dir()):
        raise SystemExit(f"not_found_check: detector {name!r}: this check reads miniowl scores; give --detector with a miniowl "
                         "name (miniowl, miniowl-v5, ...) or a `moo train-detector` folder")
    det = get_detector(name)
    found_score = float(1 / (1 + np.exp(-det.threshold)))  # the threshold (a logit) as a score: found above it
    envs: dict[tuple, TabletopEnv] = {}
    other_scenes = 0

    def scene(e):
        key = (e["skill"], e["split"], e.get("variant", "default"))
        if key not in envs:
            envs[key] = TabletopEnv(skill=key[0], split=key[1], variant=key[2], segmentation=True, image_size=IMAGE_SIZE)
        env = envs[key]
        obs, info = env.reset(seed=e["seed"])
        return obs, info, text_queries(env, obs), env.episode.instruction.text == e["instruction"]

    # the objects the evaluation missed, by the name its reason gives; for each, its missed episodes first
    missed = {m.group(1) for e in eps if e.get("not_found") and (m := _MISSED.match(e.get("reason", "")))}
    per: dict[str, dict] = defaultdict(lambda: {"episodes": 0, "not_found": 0, "scores": [], "on": 0, "found": 0})
    done: set[tuple[int, str]] = set()
    for first in (True, False):
        for k, e in enumerate(eps):
            if first and not e.get("not_found"):
                continue
            wanted = [n for n in missed if n in e["instruction"] and per[n]["episodes"] < per_object and (k, n) not in done
                      and (not first or _missed(e, n))]
            if not (wanted or (every and not first)):
                continue
            obs, info, queries, same = scene(e)
            if not same:
                other_scenes += first or not e.get("not_found")
                continue
            results = det.detect(obs["rgb"], queries, top_k=1, threshold=-1e9)
            h, w = obs["seg"].shape
            for i, (q, r) in enumerate(zip(queries, results)):
                q = str(q)
                row = per[q]
                if (k, q) in done or not (every or q in missed) or row["episodes"] >= per_object or (first and not _missed(e, q)):
                    continue
                done.add((k, q))
                cx, cy = r.best.centre
                row["episodes"] += 1
                row["not_found"] += int(_missed(e, q))
                row["scores"].append(r.best.score)
                row["on"] += int(obs["seg"][min(max(int(cy), 0), h - 1), min(max(int(cx), 0), w - 1)] == i)
                row["found"] += int(r.best.score > found_score)
    rows = [{"object": name_, "episodes": r["episodes"], "not_found": r["not_found"], "median": float(np.median(r["scores"])),
             "lowest": float(np.min(r["scores"])), "on_object": r["on"], "found": r["found"]}
            for name_, r in sorted(per.items()) if r["episodes"]]
    return name, rows, found_score, other_scenes


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("folder", type=Path, help="a `moo eval` output folder holding episodes.jsonl (e.g. results/gen/moo)")
    p.add_argument("--detector", default=None, help="the detector to ask (default: the one eval.json records)")
    p.add_argument("--per-object", type=int, default=20, help="episodes per object at most, its missed ones first (default 20)")
    p.add_argument("--all", action="store_true", help="every instruction object, not only those with a 'not found'")
    args = p.parse_args(argv)
    if args.per_object < 1:
        p.error(f"--per-object is a number of episodes, >= 1; got {args.per_object}")
    name, rows, found_score, other = check(args.folder, args.detector, args.per_object, args.all)
    print(f"{args.folder}: each instruction object's best box, detector {name} (found: a score above {found_score:.2f})")
    print("| object | episodes | missed in the evaluation | best score, median (lowest) | best box on the object | found now |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['object']} | {r['episodes']} | {r['not_found']} | {r['median']:.2f} ({r['lowest']:.2f}) | "
              f"{r['on_object']} | {r['found']} |")
    if other:
        print(f"({other} episode(s) skipped: the seed now builds another instruction than the record's; the catalog or the "
              "scene code changed since the evaluation)")
    if not rows and not other:
        print("(no episode of the evaluation ended 'object not found'; --all lists every object)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
