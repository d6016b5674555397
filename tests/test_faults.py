"""Faults and bad files: a kill at any instant of a save, caches that must follow the data, labels
that must be numbers, and refusals instead of silent overwrites or mixes."""

import io
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import zipfile

import numpy as np
import pytest
import torch

from openmoo import checkpoint
from openmoo.cli import main
from openmoo.data import Dataset, DatasetError, check, collect, make_plan
from openmoo.policy import CheckpointError, load_policy, make_policy, save_policy


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("faults") / "d"
    collect(root, make_plan(["pick"], "core", None, seed=4), 3, progress=False)
    return root


def _copy(data, tmp_path):
    dst = tmp_path / "d"
    shutil.copytree(data, dst, ignore=shutil.ignore_patterns("cache", "detections"))
    return dst


def _rewrite_member(path, name, payload: bytes):
    """The episode zip with one member replaced (as a user's tool might write it)."""
    with zipfile.ZipFile(path) as z:
        members = {n: z.read(n) for n in z.namelist()}
    members[name] = payload
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_STORED) as z:
        for n, b in members.items():
            z.writestr(n, b)


def _npy(a):
    buf = io.BytesIO()
    np.save(buf, a)
    return buf.getvalue()


TRAIN = ["--preset", "moo-tiny", "--history", "1", "--batch", "2", "--loader-workers", "0", "--detector", "oracle", "--log-every", "1"]


# ------------------------------------------------------------------------------ checkpoints
class _Kill(BaseException):
    """Stands for kill -9: nothing after it runs, no cleanup."""


def test_a_save_killed_at_any_instant_leaves_the_previous_or_the_new_checkpoint(tmp_path, monkeypatch):
    old, new = make_policy("moo-tiny"), make_policy("moo-tiny")
    with torch.no_grad():
        for p in new.parameters():
            p.add_(1.0)
    folder = tmp_path / "run"
    save_policy(old, folder, {"steps": 1})
    fingerprints = {1: checkpoint.weights_digest(folder)}
    ops = {"n": 0, "kill_at": None}
    real_replace, real_fsync = os.replace, checkpoint._fsync

    def counted(fn):
        def wrapper(*a, **k):
            ops["n"] += 1
            if ops["n"] == ops["kill_at"]:
                raise _Kill
            return fn(*a, **k)
        return wrapper

    monkeypatch.setattr(checkpoint.os, "replace", counted(real_replace))
    monkeypatch.setattr(checkpoint, "_fsync", counted(real_fsync))
    kill_at, outcomes = 1, set()
    while True:
        ops.update(n=0, kill_at=kill_at)
        try:
            save_policy(new, folder, {"steps": 2})
            completed = True
        except _Kill:
            completed = False
        ops["kill_at"] = None
        loaded = load_policy(folder)  # a reader after the kill: previous or new, never a mix
        step = loaded.meta["steps"]
        fingerprints.setdefault(2, checkpoint.weights_digest(folder)) if step == 2 else None
        ref = old if step == 1 else new
        assert all(torch.equal(a, b) for a, b in zip(loaded.state_dict().values(), ref.state_dict().values())), kill_at
        outcomes.add(step)
        checkpoint.finish(folder)  # the next writer's first act: complete or discard
        assert not list(folder.glob("*.next")) and not (folder / checkpoint.COMMIT).exists()
        assert load_policy(folder).meta["steps"] == step
        if completed:
            break
        save_policy(old, folder, {"steps": 1})  # back to the previous checkpoint for the next instant
        kill_at += 1
    assert kill_at > 5 and outcomes == {1, 2}  # instants before and after the commit were both hit


def test_damaged_checkpoint_files_are_named(tmp_path):
    folder = tmp_path / "p"
    save_policy(make_policy("moo-tiny"), folder, {"steps": 1})
    (folder / "config.json").write_text("")
    with pytest.raises(CheckpointError, match="config.json.*unreadable"):
        load_policy(folder)
    save_policy(make_policy("moo-tiny"), folder, {"steps": 1})
    w = folder / "model.safetensors"
    w.write_bytes(w.read_bytes()[: w.stat().st_size // 2])
    with pytest.raises(CheckpointError, match="model.safetensors.*truncated"):
        load_policy(folder)
    assert main(["run", "pick red apple", "--policy", str(folder), "--video", str(tmp_path / "v.mp4")]) == 2


def test_train_killed_during_saves_resumes_every_time(data, tmp_path):
    """Real kill -9 at random instants of a run that saves every step; each resume continues."""
    out = tmp_path / "run"
    rng = np.random.default_rng(0)
    cmd = [sys.executable, "-m", "openmoo.cli", "train", "--data", str(data), *TRAIN, "--steps", "400", "--save-every", "1",
           "--out", str(out)]
    env = dict(os.environ, HF_HUB_OFFLINE="1")
    last = 0
    for i in range(3):
        proc = subprocess.Popen(cmd + (["--resume"] if i else []), env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        deadline = time.time() + 120
        while time.time() < deadline and not (out / "train_state.pt").exists():
            time.sleep(0.05)
        start = json.loads(checkpoint.member(out, "config.json").read_text())["steps"] if i else 0
        while time.time() < deadline:  # let it make some progress past where it resumed
            cfg = checkpoint.member(out, "config.json")
            try:
                if json.loads(cfg.read_text())["steps"] >= start + 3:
                    break
            except (OSError, json.JSONDecodeError, KeyError):
                pass
            time.sleep(0.02)
        time.sleep(rng.uniform(0, 0.3))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        assert proc.returncode == -signal.SIGKILL
        checkpoint.finish(out)
        step = load_policy(out).meta["steps"]
        assert step >= last and torch.load(out / "train_state.pt", weights_only=False)["step"] == step
        last = step
    res = subprocess.run(cmd[:-6] + ["--steps", str(last + 2), "--save-every", "1", "--out", str(out), "--resume"],
                         env=env, capture_output=True, text=True, timeout=300, check=False)
    assert res.returncode == 0, res.stderr[-2000:]
    assert load_policy(out).meta["steps"] == last + 2


# ------------------------------------------------------------------------------ refusals
def test_train_refuses_to_overwrite_or_contradict_a_run(data, tmp_path, capsys):
    out = str(tmp_path / "run")
    assert main(["train", "--data", str(data), *TRAIN, "--steps", "2", "--out", out]) == 0
    capsys.readouterr()
    assert main(["train", "--data", str(data), *TRAIN, "--steps", "2", "--out", out]) == 2
    assert "already holds a training run" in capsys.readouterr().err
    assert main(["train", "--data", str(data), *TRAIN, "--steps", "3", "--policy", "rt1", "--out", out, "--resume"]) == 2
    err = capsys.readouterr().err
    assert "--policy rt1 (the run is moo)" in err
    assert main(["train", "--data", str(data), "--history", "2", "--steps", "3", "--out", out, "--resume"]) == 2
    assert "--history 2 (the run has 1)" in capsys.readouterr().err
    # flags left out are taken from the run
    assert main(["train", "--data", str(data), "--batch", "2", "--loader-workers", "0", "--detector", "oracle", "--steps", "3",
                 "--out", out, "--resume"]) == 0
    assert load_policy(out).meta["steps"] == 3 and load_policy(out).config.history == 1
    assert main(["train", "--data", str(data), *TRAIN, "--steps", "1", "--out", out, "--overwrite"]) == 0
    assert load_policy(out).meta["steps"] == 1


def test_eval_refuses_to_resume_with_other_weights(data, tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", "--data", str(data), *TRAIN, "--steps", "1", "--out", str(run)]) == 0
    args = ["eval", "--policy", str(run), "--skills", "pick", "--split", "seen", "--episodes", "1", "--videos", "0",
            "--detector", "oracle", "--out", str(tmp_path / "ev")]
    assert main(args) == 0
    assert main(["train", "--data", str(data), *TRAIN, "--steps", "2", "--out", str(run), "--resume"]) == 0
    capsys.readouterr()
    assert main(args) == 2
    assert "other settings (weights" in capsys.readouterr().err


# ------------------------------------------------------------------------------ labels
@pytest.mark.parametrize("name,value,message", [
    ("action", np.nan, "non-finite"),
    ("action", 0.5, "outside the action bounds"),
    ("terminate", -1, "expected 0 or 1"),
    ("terminate", np.nan, "non-finite"),
    ("terminate", "x", "expected numbers"),
])
def test_bad_labels_are_rejected_by_check_and_training(data, tmp_path, name, value, message, capsys):
    root = _copy(data, tmp_path)
    path = sorted((root / "episodes").glob("*.zip"))[1]
    ep = Dataset(root).episode(1)
    a = ep.array(name).copy()
    if isinstance(value, str):
        a = a.astype(str)
        a[0] = value
    else:
        a = a.astype(np.float32) if np.isnan(value) else a.astype(np.float32 if name == "action" else np.int64)
        a[(0, 0) if a.ndim == 2 else 0] = value
    ep.close()
    _rewrite_member(path, f"{name}.npy", _npy(a))
    problems = check(root)
    assert len(problems) == 1 and str(path) in problems[0] and message in problems[0]
    assert main(["train", "--data", str(root), *TRAIN, "--steps", "1", "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and message in err
    assert not (tmp_path / "run" / "model.safetensors").exists()


def test_a_non_finite_loss_stops_training_without_saving(data, tmp_path, capsys):
    assert main(["train", "--data", str(data), *TRAIN, "--steps", "2", "--lr", "inf", "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "not finite" in err and "nothing was saved" in err
    assert not (tmp_path / "run" / "model.safetensors").exists()


# ------------------------------------------------------------------------------ files in the dataset
def test_stray_or_duplicated_episode_files_are_refused(data, tmp_path):
    root = _copy(data, tmp_path)
    stray = root / "episodes" / "000001 (copy).zip"
    shutil.copy(root / "episodes" / "000001.zip", stray)
    with pytest.raises(DatasetError, match="not an episode slot name"):
        Dataset(root)
    assert any("not an episode slot name" in p for p in check(root))
    stray.rename(root / "episodes" / "000007.zip")
    with pytest.raises(DatasetError, match="the same episode as"):
        Dataset(root)
    assert any("the same episode as" in p for p in check(root))


def test_caches_follow_the_episode_files_they_were_made_from(data, tmp_path):
    """Swapping two episode files (same step count or not) rebuilds the frame store and detections."""
    from openmoo.windows import episode_masks

    root = _copy(data, tmp_path)
    ds = Dataset(root)
    frames, offsets = ds.frame_store(progress=False)
    masks = episode_masks(ds, "oracle", 128)
    first0 = frames[offsets[0]].copy()
    a, b = root / "episodes" / "000000.zip", root / "episodes" / "000002.zip"
    a.rename(root / "tmp.zip")
    b.rename(a)
    (root / "tmp.zip").rename(b)
    ds2 = Dataset(root)
    frames2, offsets2 = ds2.frame_store(progress=False)
    assert np.array_equal(frames2[offsets2[2]], first0)  # episode 0's frames now belong to slot 2
    assert len(list((root / "cache").glob("frames-*.npy"))) == 1  # the store of the old contents is gone
    masks2 = episode_masks(ds2, "oracle", 128)
    assert np.array_equal(masks2[2], masks[0]) and np.array_equal(masks2[0], masks[2])
    assert json.loads((root / "detections" / "oracle-1" / "000002.json").read_text())["episode"] == ds2.episode(2).fingerprint


def test_the_mask_progress_bar_counts_only_the_episodes_the_detector_runs_on(data, tmp_path, capsys):
    from openmoo.windows import episode_masks

    root = _copy(data, tmp_path)
    ds = Dataset(root)
    first = episode_masks(ds, "oracle", 128)
    assert f"0/{len(ds)}" in capsys.readouterr().err  # a fresh dataset: every episode is detected
    (root / "detections" / "oracle-1" / "000001.json").unlink()
    again = episode_masks(ds, "oracle", 128)
    assert "0/1" in capsys.readouterr().err  # only the one whose record is gone
    assert all((a is None and b is None) or np.array_equal(a, b) for a, b in zip(first, again))
    episode_masks(ds, "oracle", 128)
    assert "masks" not in capsys.readouterr().err  # all cached: no bar
