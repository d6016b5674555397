"""DAgger: a tiny policy's rollouts are labelled by the expert in the states the policy visited,
kept as a dataset, and trained on beside the demonstrations."""

import json

import numpy as np
import pytest

from openmoo.cli import main
from openmoo.data import Dataset, collect, make_plan
from openmoo.policy import make_policy, preset, save_policy
from openmoo.sim import TabletopEnv
from openmoo.sim.expert import Expert


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    root = tmp_path_factory.mktemp("dagger")
    ckpt = save_policy(make_policy(preset("moo-tiny", history=2)), root / "policy", {"command": "test"})
    demos = root / "demos"
    collect(demos, make_plan(["pick"], "core", None, seed=4), 2, progress=False)
    return root, ckpt, demos


def test_relabelled_labels_are_the_experts_action_in_the_visited_state(setup, capsys):
    root, ckpt, _ = setup
    out = root / "round1"
    assert main(["dagger", "--policy", str(ckpt), "--out", str(out), "--episodes", "2", "--skills", "pick", "--split", "core",
                 "--detector", "oracle"]) == 0
    assert "relabelled rollouts" in capsys.readouterr().out
    ds = Dataset(out)
    assert len(ds) == 2
    for i in range(len(ds)):
        ep = ds.episode(i)
        m = ep.meta
        assert m["policy"] == str(ckpt) and m["beta"] == 0.0 and "policy_success" in m
        executed, labels = ep.array("executed"), ep.array("action")
        # replay what the policy did; at each visited state the stored label is what the expert says there
        env = TabletopEnv(skill=m["skill"], split=m["split"], segmentation=False)
        obs, _ = env.reset(seed=m["seed"])
        np.testing.assert_array_equal(obs["rgb"], ep.rgb(0))
        expert = Expert()
        for t in range(ep.steps):
            np.testing.assert_array_equal(expert.act(env).action, labels[t])
            np.testing.assert_array_equal(obs["proprio"], ep.array("proprio")[t])
            obs, *_ = env.step({"action": executed[t], "terminate": 0})
        assert not np.array_equal(executed, labels)  # an untrained policy does not act like the expert


def test_training_reads_demonstrations_and_a_dagger_round_together(setup, tmp_path):
    root, _, demos = setup
    rollouts = root / "round1"
    if not rollouts.exists():
        pytest.skip("needs the rollouts of the test above")
    out = tmp_path / "run"
    assert main(["train", "--data", str(demos), str(rollouts), "--data-share", "0.5", "0.5", "--preset", "moo-tiny", "--history", "2",
                 "--steps", "2", "--batch", "2", "--loader-workers", "0", "--detector", "oracle", "--out", str(out)]) == 0
    meta = json.loads((out / "config.json").read_text())
    assert meta["dataset"] == [str(demos), str(rollouts)] and meta["dataset_episodes"] == 4 and meta["data_share"] == [0.5, 0.5]
    assert main(["train", "--data", str(demos), "--data-share", "0.5", "0.5", "--preset", "moo-tiny", "--steps", "2",
                 "--out", str(tmp_path / "bad")]) == 2


def test_failed_steps_cuts_the_tails_of_failed_rollouts_only(setup, tmp_path, monkeypatch):
    import shutil

    import openmoo.windows as windows

    _, _, demos = setup
    failed = tmp_path / "failed"
    shutil.copytree(demos, failed)  # the same expert episodes, read below as rollouts the policy failed

    class Marked(Dataset):
        @property
        def metas(self):
            return [m | {"policy_success": False} if self.root == failed else m for m in super().metas]

    monkeypatch.setattr(windows, "Dataset", Marked)

    def windows_of(root, failed_steps):
        ds = Dataset(root)
        assert min(ds.episode(i).steps for i in range(len(ds))) > 3
        masks = [np.zeros((128, 128), np.float32)] * len(ds)
        src = windows.WindowSource([str(root)], 1, masks, np.zeros((len(ds), 384), np.float32), seed=0, augment=False,
                                   failed_steps=failed_steps)
        first_two = {ds.episode(i).array("proprio")[t].tobytes() for i in range(len(ds)) for t in range(2)}
        return [item["proprio"].numpy()[-1].tobytes() in first_two for _, item in zip(range(200), src)]

    assert all(windows_of(failed, 2))  # a failed rollout gives windows of its first 2 steps only
    assert not all(windows_of(failed, None))  # without the option, of every step
    assert not all(windows_of(demos, 2))  # demonstrations (no policy_success) are read whole


def test_bad_beta_or_policy_is_a_clear_error(setup, tmp_path, capsys):
    _, ckpt, _ = setup
    assert main(["dagger", "--policy", "no-such-policy", "--out", str(tmp_path / "x"), "--episodes", "1"]) == 2
    assert "neither a shipped policy" in capsys.readouterr().err and not (tmp_path / "x").exists()
    assert main(["dagger", "--policy", str(ckpt), "--beta", "1.5", "--out", str(tmp_path / "y"), "--episodes", "1"]) == 2
    assert "--beta" in capsys.readouterr().err and not (tmp_path / "y").exists()


def test_on_policy_recipe_reads_a_round_by_first_close_and_replays_it(setup, tmp_path):
    """recipes/on_policy_error.py --first-close counts every rollout once, by skill and outcome;
    --replay runs the failed ones again from their seeds (the states must come back as recorded);
    an expert dataset is refused by name."""
    import subprocess
    import sys
    from pathlib import Path

    _, ckpt, demos = setup
    out = tmp_path / "round"
    assert main(["dagger", "--policy", str(ckpt), "--out", str(out), "--episodes", "2", "--skills", "pick", "--split", "core",
                 "--detector", "oracle", "--seed", "9"]) == 0
    recipe = Path(__file__).resolve().parents[1] / "recipes" / "on_policy_error.py"

    def run(*args):
        return subprocess.run([sys.executable, str(recipe), *args], capture_output=True, text=True, timeout=300)

    r = run("--data", str(out), "--first-close")
    assert r.returncode == 0, r.stderr
    rows = [line.split(" | ") for line in r.stdout.splitlines() if line.startswith("| pick |")]
    assert sum(int(row[2]) for row in rows) == 2
    failed = sum(not Dataset(out).episode(i).meta["policy_success"] for i in range(2))
    r = run("--data", str(out), "--replay", "pick", "--episodes", "2")
    assert r.returncode == 0, r.stderr
    if failed:
        assert f"{failed} failed pick rollouts replayed" in r.stdout
    else:
        assert "no failed pick rollouts" in r.stdout
    r = run("--data", str(demos), "--first-close")
    assert r.returncode != 0 and "not a moo dagger folder" in r.stderr
