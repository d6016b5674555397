"""Fault injection: kill -9 a training run at random instants, resume it each time, and check that
every resume starts from a complete checkpoint no older than one save interval.

    python recipes/kill_resume.py --kills 50                # prints a table; exit 1 if any resume failed

A tiny dataset (3 pick episodes) and the moo-tiny preset keep each piece short; saves every
``--save-every`` steps make a kill land inside a save often. The progress at the kill is the last
step in ``metrics.csv`` (written every step), the resumed step is the checkpoint's.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def last_logged(run: Path) -> int:
    try:
        with open(run / "metrics.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        return int(rows[-1]["step"]) if rows else 0
    except (OSError, KeyError, ValueError, IndexError):
        return 0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--kills", type=int, default=50)
    p.add_argument("--save-every", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--work", help="working folder (default: a temporary one)")
    args = p.parse_args()

    from openmoo import checkpoint
    from openmoo.data import collect, make_plan

    work = Path(args.work or tempfile.mkdtemp(prefix="kill-resume-"))
    data, run = work / "data", work / "run"
    if not (data / "dataset.json").exists():
        collect(data, make_plan(["pick"], "core", None, seed=4), 3, progress=False)
    cmd = [sys.executable, "-m", "openmoo.cli", "train", "--data", str(data), "--preset", "moo-tiny", "--history", "1", "--batch", "2",
           "--loader-workers", "0", "--detector", "oracle", "--log-every", "1", "--steps", "1000000",
           "--save-every", str(args.save_every), "--out", str(run)]
    env = dict(os.environ, HF_HUB_OFFLINE="1")
    rng = np.random.default_rng(args.seed)
    rows, failures, start, before = [], 0, 0, 0
    for i in range(args.kills):
        started = time.time()
        proc = subprocess.Popen(cmd + (["--resume"] if i else []), env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        while proc.poll() is None and last_logged(run) <= before and time.time() - started < 300:
            time.sleep(0.02)  # wait for the first step of this piece (start-up takes seconds)
        time.sleep(rng.uniform(0, 1.0))
        reached = last_logged(run)
        proc.send_signal(signal.SIGKILL)
        err = proc.communicate()[1].decode(errors="replace")
        reached = max(reached, last_logged(run))
        ok, note = True, ""
        if proc.returncode != -signal.SIGKILL:
            ok, note = False, f"exited {proc.returncode} before the kill: {err.strip().splitlines()[-1:] }"
        try:
            checkpoint.finish(run)
            if not (run / "config.json").exists() and not (run / "train_state.pt").exists() and reached < args.save_every:
                # killed before the first save: the next piece starts over, losing less than one interval
                rows.append((i + 1, start, reached, 0, "ok", "before the first save"))
                print(f"kill {i + 1:3d}: killed at step {reached} before the first save: ok (starts over)", flush=True)
                start, before = 0, reached
                continue
            meta = json.loads((run / "config.json").read_text())
            import torch

            state_step = torch.load(run / "train_state.pt", weights_only=False)["step"]
            step = int(meta["steps"])
            if state_step != step:
                ok, note = False, f"train_state at {state_step}, config at {step}"
            elif reached - step > args.save_every:
                ok, note = False, f"lost {reached - step} steps (> {args.save_every})"
        except (OSError, ValueError, KeyError) as e:
            ok, note, step = False, f"unreadable checkpoint: {e}", -1
        failures += not ok
        rows.append((i + 1, start, reached, step, "ok" if ok else "FAIL", note))
        print(f"kill {i + 1:3d}: resumed from {start:5d}, reached {reached:5d}, checkpoint {step:5d}  {'ok' if ok else 'FAIL ' + note}",
              flush=True)
        start, before = max(step, 0), reached
    lost = [r[2] - r[3] for r in rows if r[3] >= 0]
    print(f"\n{args.kills} kills, {args.kills - failures} clean resumes, {failures} failures; steps lost per kill: "
          f"max {max(lost) if lost else '-'}, mean {np.mean(lost) if lost else float('nan'):.1f} (save interval {args.save_every})")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
