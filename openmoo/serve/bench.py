"""How fast the web app answers, measured through its own HTTP API (in-process client, the real
child process that owns the renderer): a scene's first frame, and a run from the request to its
verdict and video. Clicking on the frame itself is drawn by the page without a request.

    python -m openmoo.serve.bench --runs 3      # a table of seconds per request (needs the serve extra)
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time

from openmoo.argtypes import positive_int


def measure(runs: int = 3, instruction: str = "pick purple eggplant", click: str = "38,57") -> dict[str, list[float]]:
    """Seconds per request: ``scene`` (a new first frame) and ``text`` / ``click`` (a run from its
    request to the verdict, polled every 50 ms). ``click`` is x,y in pixels of the policy's first
    frame (the eggplant of seed 0; on other seeds it may miss, which changes the episode, not the timing)."""
    from starlette.testclient import TestClient

    from openmoo.serve import create_app

    out: dict[str, list[float]] = {"scene": [], "text": [], "click": [], "text steps": [], "click steps": []}
    with tempfile.TemporaryDirectory() as work, TestClient(create_app(workdir=work)) as client:
        client.post("/api/scene", json={"instruction": instruction, "seed": 0})  # warm: the policy and detector load once
        for k in range(runs):
            t = time.perf_counter()
            r = client.post("/api/scene", json={"instruction": instruction, "seed": k})
            r.raise_for_status()
            scene = r.json()
            client.get(scene["image"]).raise_for_status()
            out["scene"].append(time.perf_counter() - t)
            forms = {"text": {"scene": scene["scene"], "modality": "text"},
                     "click": {"scene": scene["scene"], "modality": "click", "clicks": click}}
            for name, form in forms.items():
                t = time.perf_counter()
                r = client.post("/api/run", data=form)
                r.raise_for_status()
                run = r.json()["run"]
                while (state := client.get(f"/api/runs/{run}").json())["state"] == "running":
                    time.sleep(0.05)
                out[name].append(time.perf_counter() - t)
                out[f"{name} steps"].append(float((state.get("verdict") or {}).get("steps") or 0))
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m openmoo.serve.bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=positive_int, default=3, help="scenes (seeds 0..N-1), each run once with text and once with a click")
    args = p.parse_args(argv)
    res = measure(args.runs)
    print("| request | median s | max s | n | episode steps (median) |\n|---|---|---|---|---|")
    for name, label in (("scene", "new scene -> first frame shown"), ("text", "run (text) -> verdict and video"),
                        ("click", "run (click) -> verdict and video")):
        v = res[name]
        steps = f"{statistics.median(res[name + ' steps']):.0f}" if name != "scene" else "-"
        print(f"| {label} | {statistics.median(v):.2f} | {max(v):.2f} | {len(v)} | {steps} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
