"""The training loop end to end at toy size, single process and DDP (2 processes, gloo)."""

import csv
import json
import subprocess
import sys

import pytest

from openmoo.data import collect, make_plan
from openmoo.policy import load_policy


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("train") / "d"
    collect(root, make_plan(["pick", "move_near"], "core", None, seed=2), 3, progress=False)
    return root


def _train_cmd(data, out, *extra):
    return [sys.executable, "-m", "openmoo.train", "--data", str(data), "--preset", "moo-tiny", "--steps", "4", "--batch", "2",
            "--history", "2", "--log-every", "2", "--save-every", "2", "--loader-workers", "0", "--out", str(out), *extra]


@pytest.mark.parametrize("kind", ["moo", "rt1", "vima_like"])
def test_train_writes_checkpoint_metrics_and_resumes(data, tmp_path, kind):
    out = tmp_path / kind
    subprocess.run(_train_cmd(data, out, "--policy", kind, "--augment", "--detector", "oracle"), check=True, capture_output=True)
    meta = json.loads((out / "config.json").read_text())
    assert meta["steps"] == 4 and meta["config"]["kind"] == kind and meta["dataset_episodes"] == 3
    rows = list(csv.DictReader(open(out / "metrics.csv")))
    assert [int(r["step"]) for r in rows] == [2, 4] and all(float(r["loss"]) > 0 for r in rows)
    p = load_policy(out)
    assert p.config.history == 2
    subprocess.run(_train_cmd(data, out, "--policy", kind, "--resume", "--detector", "oracle") + ["--steps", "6"], check=True, capture_output=True)
    resumed = json.loads((out / "config.json").read_text())
    assert resumed["steps"] == 6 and resumed["train_seconds"] > meta["train_seconds"] >= meta["train_seconds_this_run"]
    assert "--resume" in resumed["command"] and resumed["command"].startswith("moo train --data")
    rows = list(csv.DictReader(open(out / "metrics.csv")))
    assert [int(r["step"]) for r in rows] == [2, 4, 6]  # one row per step, none repeated by the resume
    if kind != "rt1":  # masks were computed once from the first frame and cached beside the dataset
        assert len(list((data / "detections" / "oracle-1").glob("*.json"))) == 3


def test_ddp_two_processes_on_gloo_with_the_detector_in_the_loop(data, tmp_path):
    out = tmp_path / "ddp"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_port", "29533"]
    res = subprocess.run(cmd + _train_cmd(data, out)[1:], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    meta = json.loads((out / "config.json").read_text())
    assert meta["steps"] == 4 and meta["detector"] == "miniowl"
    cached = list((data / "detections").glob("miniowl-*/*.json"))
    assert len(cached) == 3 and all(json.loads(f.read_text())["queries"] for f in cached)
