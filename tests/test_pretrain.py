"""Encoder pretraining on simulator renders (`moo pretrain-encoder`) and `moo train --init-encoder`."""

import json
import sys
import subprocess
from argparse import Namespace

import numpy as np
import pytest
import torch

from openmoo import pretrain as pt
from openmoo.cli import main
from openmoo.data import collect, make_plan
from openmoo.policy import ENCODER_CONFIG, ENCODER_WEIGHTS, CheckpointError, load_encoder, load_policy, make_policy, preset


@pytest.fixture(scope="module")
def renders(tmp_path_factory):
    root = tmp_path_factory.mktemp("renders") / "r"
    frames = pt.render(root, episodes=4, workers=1, seed=3, every=3, progress=False, shard_size=2)
    return root, frames


def _args(renders, out, **kw):
    return Namespace(**{"renders": str(renders), "episodes": 4, "every": 3, "workers": 1, "policy": "moo", "preset": "moo-tiny",
                        "steps": 4, "batch": 4, "lr": 1e-3, "threads": 0, "seed": 3, "log_every": 1, "save_every": 2,
                        "out": str(out), "resume": False, "shard_size": 2} | kw)


def test_renders_carry_labels_that_agree_with_the_frames(renders):
    root, frames = renders
    shards = sorted(root.glob("shard-*.npz"))
    assert len(shards) == 2 and frames == sum(len(np.load(p)["held"]) for p in shards) > 0
    r = dict(np.load(shards[0]))
    n = len(r["held"])
    assert r["rgb"].shape == (n, 128, 128, 3) and r["seg"].shape == (n, 128, 128) and r["pos"].shape == (n, 2, 3)
    np.testing.assert_allclose(np.linalg.norm(r["up"], axis=1), 1.0, atol=1e-4)
    # the first masked object's box is where the segmentation shows object 0 in the first kept frame
    x0, y0, x1, y1 = r["boxes"][0, 0].astype(int)
    ys, xs = np.nonzero(r["seg"][0] == 0)
    assert (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1) == (x0, y0, x1, y1)
    # a second object's position and box exist exactly where the skill has a second role
    assert np.array_equal(~np.isnan(r["pos"][:, 1]).any(1), r["two"])
    # the labels are the frame's own state: object 0, where the labels put it, projects onto its pixels
    # in that frame's segmentation (the hand's position from the same frame's proprioception)
    from openmoo.camera import project

    for t in range(n):
        u, v = project((r["proprio"][t, :3] + r["pos"][t, 0])[None])[0]
        ys, xs = np.nonzero(r["seg"][t] == 0)
        if len(xs) > 40:  # well in view, not hidden by the hand
            assert xs.min() - 2 <= u <= xs.max() + 3 and ys.min() - 2 <= v <= ys.max() + 3, t
    # a held object is in the hand (its base within a few centimetres of the TCP); one that is not is on the table
    held = np.concatenate([np.load(p)["held"] for p in shards])
    pos = np.concatenate([np.load(p)["pos"] for p in shards])
    assert 0 < held.sum() < len(held)
    assert np.linalg.norm(pos[held, 0], axis=1).max() < 0.08


def test_seg_targets_map_object_indices_to_the_mask_s_classes():
    seg = np.full((2, 128, 128), -1, np.int8)
    seg[:, :8, :8] = 0  # cell (0, 0): object 0
    seg[:, :8, 8:16] = 1  # cell (0, 1): object 1, the second masked object only where the skill has two
    seg[:, 8:16, :8] = 4  # cell (1, 0): another object
    t = pt.seg_targets(seg, np.array([True, False]))
    assert t.shape == (2, pt.SEG_GRID, pt.SEG_GRID)
    assert t[0, 0, 0] == 1 and t[0, 0, 1] == 2 and t[0, 1, 0] == 3 and t[0, 5, 5] == 0
    assert t[1, 0, 1] == 3


def test_a_killed_pretraining_resumes_exactly(renders, tmp_path, monkeypatch):
    root, _ = renders
    whole = tmp_path / "whole"
    pt.pretrain(_args(root, whole, steps=4))
    killed = tmp_path / "killed"
    real, calls = pt.measure, []

    def dies_at_the_second_save(*a, **kw):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt  # killed between step 4's measurement and its save: the last save is step 2's
        return real(*a, **kw)

    monkeypatch.setattr(pt, "measure", dies_at_the_second_save)
    with pytest.raises(KeyboardInterrupt):
        pt.pretrain(_args(root, killed, steps=4))
    monkeypatch.setattr(pt, "measure", real)
    assert json.loads((killed / ENCODER_CONFIG).read_text())["steps"] == 2
    pt.pretrain(_args(root, killed, steps=4, resume=True))
    from safetensors.torch import load_file

    a, b = load_file(str(whole / ENCODER_WEIGHTS)), load_file(str(killed / ENCODER_WEIGHTS))
    assert all(torch.equal(a[k], b[k]) for k in a)  # the same state, schedule and frames as the run never killed
    steps = [line.split(",")[0] for line in (killed / "metrics.csv").read_text().splitlines()[1:]]
    assert steps == ["1", "2", "3", "4"]  # rows after the last save were dropped, not written twice
    # FiLM read no language: its language weights are still zero, so fine-tuning starts with FiLM reading none
    assert all(not a[k].any() for k in a if k.startswith("films.") and k.endswith("proj.weight"))


def test_pretrain_saves_an_encoder_that_train_starts_from_and_resumes(renders, tmp_path):
    root, _ = renders
    out = tmp_path / "enc"
    pt.pretrain(_args(root, out, steps=2))
    meta = json.loads((out / ENCODER_CONFIG).read_text())
    assert meta["steps"] == 2 and set(meta["validation"]) == {"seg_iou", "pos_cm", "up_deg", "held_acc"}
    with pytest.raises(pt.PretrainError, match="--resume"):
        pt.pretrain(_args(root, out, steps=2))
    with pytest.raises(pt.PretrainError, match="other steps_total"):
        pt.pretrain(_args(root, out, steps=6, resume=True))  # a schedule of another length is another run
    pt.pretrain(_args(root, out, steps=2, resume=True))  # already done: nothing to add
    rows = (out / "metrics.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in rows[1:]] == ["1", "2"]

    policy = make_policy(preset("moo-tiny"))
    before = {k: v.clone() for k, v in policy.encoder.state_dict().items()}
    load_encoder(policy, out)
    from safetensors.torch import load_file

    saved = load_file(str(out / ENCODER_WEIGHTS))
    assert all(torch.equal(v, saved[k]) for k, v in policy.encoder.state_dict().items())
    assert any(not torch.equal(v, before[k]) for k, v in saved.items() if v.is_floating_point())
    with pytest.raises(CheckpointError, match="width"):
        load_encoder(make_policy(preset("moo-cpu")), out)


def test_pretrain_refuses_renders_made_otherwise_and_bad_episode_counts(renders, tmp_path):
    root, _ = renders
    with pytest.raises(pt.PretrainError, match="other settings"):
        pt.render(root, episodes=4, workers=1, seed=4, every=3, progress=False, shard_size=2)
    with pytest.raises(pt.PretrainError, match="multiple of"):
        pt.render(tmp_path / "x", episodes=5, workers=1, progress=False, shard_size=2)
    (tmp_path / "dataset").mkdir()
    (tmp_path / "dataset" / "dataset.json").write_text("{}")
    with pytest.raises(pt.PretrainError, match="not a render folder"):
        pt.render(tmp_path / "dataset", episodes=4, workers=1, progress=False, shard_size=2)
    (tmp_path / "file").write_text("")
    with pytest.raises(pt.PretrainError, match="is a file"):
        pt.render(tmp_path / "file", episodes=4, workers=1, progress=False, shard_size=2)
    with pytest.raises(CheckpointError, match="no pretrained encoder"):
        load_encoder(make_policy(preset("moo-tiny")), tmp_path / "dataset")


def test_train_init_encoder_starts_from_it_and_a_resume_refuses_it(renders, tmp_path, capsys):
    root, _ = renders
    enc = tmp_path / "enc"
    pt.pretrain(_args(root, enc, steps=2))
    data = tmp_path / "d"
    collect(data, make_plan(["pick"], "core", None, seed=2), 2, progress=False)
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "openmoo.train", "--data", str(data), "--preset", "moo-tiny", "--steps", "3", "--lr", "0.1", "--batch", "2",
           "--history", "1", "--save-every", "1", "--loader-workers", "0", "--detector", "oracle", "--init-encoder", str(enc),
           "--out", str(out)]
    subprocess.run(cmd, check=True, capture_output=True)
    meta = json.loads((out / "config.json").read_text())
    assert meta["init_encoder"] == str(enc)
    r = subprocess.run(cmd + ["--resume"], capture_output=True, text=True)
    assert r.returncode == 2 and "--init-encoder starts a new run" in r.stderr
    # an encoder of another size is refused before any training, naming what differs
    assert main(["train", "--data", str(data), "--preset", "moo-cpu", "--history", "1", "--detector", "oracle", "--steps", "1",
                 "--init-encoder", str(enc), "--out", str(tmp_path / "other")]) == 2
    assert "pretrained for another architecture" in capsys.readouterr().err
    assert load_policy(out).config.history == 1
    # the retention recipe reads the pretraining heads through both encoders and says how far each moved
    from pathlib import Path

    recipe = Path(__file__).resolve().parents[1] / "recipes" / "pretrain_retention.py"
    r = subprocess.run([sys.executable, str(recipe), "--renders", str(root), "--encoder", str(enc), "--run", str(out),
                        "--baseline", str(out)], capture_output=True, text=True, check=True)
    res = json.loads(r.stdout)
    assert set(res["pretrained"]) == set(res["fine-tuned"]) == {"seg_iou", "pos_cm", "up_deg", "held_acc"}
    assert res["moved_from_pretrained"] > 0 and res["baseline_moved_from_random"] > 0
