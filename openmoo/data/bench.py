"""`moo bench-dataset`: collection speed with 1 and 2 workers, bytes per episode, reader speed.

    moo bench-dataset --episodes 40
    moo bench-dataset --ray --episodes 300 --workers 2   # the same plan on local workers and on Ray actors
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from openmoo.data.collect import collect, make_plan
from openmoo.data.dataset import Dataset
from openmoo.data.format import EPISODE_DIR
from openmoo.parallel import connect


def bench_dataset(episodes: int = 40, workers: tuple[int, ...] = (1, 2), windows: int = 500, history: int = 6) -> dict:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for w in workers:
            root = Path(tmp) / f"w{w}"
            plan = make_plan(None, "train", "paper", seed=123)
            st = collect(root, plan, episodes, workers=w, progress=False)
            ds = Dataset(root)
            s = ds.stats()
            rows.append({"workers": w, "episodes": st["episodes"], "seconds": st["seconds"],
                         "episodes_per_hour": st["episodes_per_hour"], "bytes_per_episode": s["bytes_per_episode"],
                         "mean_steps": s["mean_steps"]})
        ds = Dataset(Path(tmp) / f"w{workers[0]}")
        index = ds.steps()
        rng = np.random.default_rng(0)
        picks = rng.integers(len(index), size=windows)
        t = time.perf_counter()
        for k in picks:
            ds.window(*index[k], history=history)
        reader = windows / (time.perf_counter() - t)
    return {"collection": rows, "reader_windows_per_s": reader, "history": history}


def format_report(rep: dict) -> str:
    lines = ["| workers | episodes | seconds | episodes/hour | bytes/episode | steps/episode |", "|---|---|---|---|---|---|"]
    for r in rep["collection"]:
        lines.append(f"| {r['workers']} | {r['episodes']} | {r['seconds']:.1f} | {r['episodes_per_hour']:.0f} | "
                     f"{r['bytes_per_episode'] / 1e3:.0f} kB | {r['mean_steps']:.1f} |")
    lines.append(f"\nreader: {rep['reader_windows_per_s']:.0f} random windows/s ({rep['history']} frames each, one process)")
    return "\n".join(lines)


def bench_engines(episodes: int = 40, workers: int = 2, ray: str = "local", mix: str = "paper", seed: int = 123) -> dict:
    """Collection speed of the same plan with ``workers`` local processes and with ``workers`` Ray
    actors, each into a fresh folder; connecting to Ray is not timed (starting workers is, for both)."""
    connect(ray, workers)
    plan = make_plan(None, "train", mix, seed=seed)
    rows, contents = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for engine, address in (("local", None), ("ray", ray)):
            root = Path(tmp) / engine
            st = collect(root, plan, episodes, workers=workers, progress=False, ray=address)
            rows.append({"engine": engine, "workers": workers, "episodes": st["episodes"], "seconds": st["seconds"],
                         "episodes_per_hour": st["episodes_per_hour"]})
            contents.append({p.name: p.read_bytes() for p in (root / EPISODE_DIR).iterdir()})
    return {"rows": rows, "ray_over_local": rows[1]["episodes_per_hour"] / max(rows[0]["episodes_per_hour"], 1e-9),
            "identical_files": contents[0] == contents[1], "plan": {"mix": mix, "seed": seed}, "ray": ray}


def format_engines(rep: dict) -> str:
    lines = ["| engine | workers | episodes | seconds | episodes/hour |", "|---|---|---|---|---|"]
    for r in rep["rows"]:
        lines.append(f"| {r['engine']} | {r['workers']} | {r['episodes']} | {r['seconds']:.1f} | {r['episodes_per_hour']:.0f} |")
    same = "yes" if rep["identical_files"] else "NO"
    lines.append(f"\nRay / local: {rep['ray_over_local']:.2f}; episode files identical: {same}")
    return "\n".join(lines)
