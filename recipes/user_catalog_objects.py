"""Which of a user catalog's objects does a detector find? Per object, beside another detector.

    python recipes/user_catalog_objects.py --detectors miniowl-v5,runs/miniowl-l3 --catalog tests/data/user_catalog.yaml --scenes 120

``moo bench-detector --catalog FILE`` reports one "user catalog objects" row over all of a file's
objects. This splits it: the same scenes (``openmoo.detect.training.bench.user_catalog_scenes``,
each object but containers in turn as object 0 among hard distractors; a scene where it is too
hidden is dropped, so an object's count can fall short), each object's first description asked in
the paper's prompt form, and per detector how often the best box's centre lies on the object
(found), lies elsewhere (a wrong box), or nothing clears the detector's threshold (not found).
A row of few objects moves a lot between detectors; this shows whether it is one object or all,
and whether the misses are wrong boxes or scores under the threshold.
"""

from __future__ import annotations

import argparse
import collections
import sys

import torch

from openmoo.argtypes import positive_int


def tally(detectors: dict, catalog: tuple[str, ...], scenes: int) -> dict:
    """{(detector name, query): Counter(found=, wrong=, missing=)} over ``scenes`` user-catalog scenes."""
    from openmoo.detect.training.bench import _centre_hit, user_catalog_scenes

    out = collections.defaultdict(collections.Counter)
    for rgb, seg, _scene, queries, _kinds in user_catalog_scenes(catalog, scenes, progress=False):
        for name, det in detectors.items():
            r = det.detect(rgb, [queries[0]])[0]
            out[(name, queries[0])]["found" if _centre_hit(r, seg) else "wrong" if r.found else "missing"] += 1
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--detectors", default="miniowl-v5", help="comma-separated backends or miniowl weights folders")
    p.add_argument("--catalog", action="append", required=True, help="a user catalog file (repeatable)")
    p.add_argument("--scenes", type=positive_int, default=120,
                   help="scenes in all, the objects in turn (default 120; fewer than the objects leaves some out)")
    p.add_argument("--threads", type=positive_int, default=1)
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    from openmoo.detect import DetectorError, make_detector

    names = list(dict.fromkeys(n.strip() for n in args.detectors.split(",") if n.strip()))
    if not names:
        p.error("--detectors names no detector (comma-separated backends or miniowl weights folders)")
    if "oracle" in names:
        p.error("--detectors: the oracle always finds a catalog object (moo bench-detector prints its rows); name a detector")
    try:
        detectors = {n: make_detector(n) for n in names}
        counts = tally(detectors, tuple(args.catalog), args.scenes)
    except (DetectorError, ValueError, OSError) as e:
        sys.exit(f"user_catalog_objects: {e}")
    queries = sorted({q for _, q in counts})
    print("| query | scenes | " + " | ".join(f"{n}: found / wrong box / not found" for n in names) + " |")
    print("|---|---|" + "---|" * len(names))
    for q in queries:
        cells = [counts[(n, q)] for n in names]
        print(f"| {q} | {sum(cells[0].values())} | " + " | ".join(f"{c['found']} / {c['wrong']} / {c['missing']}" for c in cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
