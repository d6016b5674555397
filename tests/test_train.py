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
    # MOO also with action chunking, Fourier proprio, the gripper and object crops, the auxiliary goal, the box sizes and lifts
    chunk = ["--chunk", "2", "--proprio-bands", "2", "--gripper-crop", "16", "--object-crop", "16", "--aux-goal", "0.1",
             "--box-tokens", "--lift-tokens"] if kind == "moo" else []
    chunk += ["--val-data", str(data), "--val-every", "2"] if kind != "rt1" else []  # teacher-forced validation at steps 2 and 4
    chunk += ["--colour-jitter", "0.3"] if kind == "moo" else []
    subprocess.run(_train_cmd(data, out, "--policy", kind, "--augment", "--detector", "oracle", *chunk), check=True, capture_output=True)
    meta = json.loads((out / "config.json").read_text())
    assert meta["steps"] == 4 and meta["config"]["kind"] == kind and meta["dataset_episodes"] == 3
    rows = list(csv.DictReader(open(out / "metrics.csv")))
    assert [int(r["step"]) for r in rows] == [2, 4] and all(float(r["loss"]) > 0 for r in rows)
    p = load_policy(out)
    assert p.config.history == 2 and p.config.chunk == (2 if kind == "moo" else 1)
    assert p.config.proprio_bands == (2 if kind == "moo" else 0) and p.config.gripper_crop == (16 if kind == "moo" else 0)
    assert p.config.object_crop == (16 if kind == "moo" else 0) and meta["colour_jitter"] == (0.3 if kind == "moo" else 0)
    assert p.config.aux_goal == (0.1 if kind == "moo" else 0) and (p.goal_head is not None) == (kind == "moo")
    assert p.config.box_tokens == p.config.lift_tokens == p.reads_boxes == (kind == "moo")
    assert all(float(r["goal_loss"]) > 0 for r in rows) if kind == "moo" else "goal_loss" not in rows[0]
    if kind != "rt1":  # every validation metric, over all steps and per skill, and the goal error where there is a goal head
        for r in rows:
            skills = {k.split("/")[0][4:] for k in r if k.startswith("val_") and "/" in k}
            assert skills and skills <= {"pick", "move_near"}
            for m in ("trans_cm", "trans_rel", "rot_deg", "grip_acc", "term_acc", *(f"{s}/trans_cm" for s in skills)):
                assert float(r[f"val_{m}"]) >= 0, m
            assert 0 <= float(r["val_grip_acc"]) <= 1
            goal = ["val_goal_cm", *(f"val_{s}/goal_cm" for s in skills)]
            assert all(float(r[k]) > 0 for k in goal) if kind == "moo" else not set(goal) & set(r)
    if kind == "moo":  # a model flag that contradicts the run is refused on --resume, naming it
        r = subprocess.run(_train_cmd(data, out, "--resume", "--detector", "oracle", "--proprio-bands", "3", "--gripper-crop", "8",
                                      "--aux-goal", "0.5", "--object-crop", "8", "--colour-jitter", "0.1"), capture_output=True, text=True)
        assert r.returncode != 0 and "--proprio-bands 3 (the run has 2)" in r.stderr and "--gripper-crop 8 (the run has 16)" in r.stderr
        assert "--aux-goal 0.5 (the run has 0.1)" in r.stderr and "--object-crop 8 (the run has 16)" in r.stderr
        assert "--colour-jitter 0.1 (the run has 0.3)" in r.stderr
    subprocess.run(_train_cmd(data, out, "--policy", kind, "--resume", "--detector", "oracle") + ["--steps", "6"], check=True, capture_output=True)
    resumed = json.loads((out / "config.json").read_text())
    assert resumed["steps"] == 6 and resumed["train_seconds"] > meta["train_seconds"] >= meta["train_seconds_this_run"]
    assert "--resume" in resumed["command"] and resumed["command"].startswith("moo train --data")
    rows = list(csv.DictReader(open(out / "metrics.csv")))
    assert [int(r["step"]) for r in rows] == [2, 4, 6]  # one row per step, none repeated by the resume
    if kind != "rt1":  # masks were computed once from the first frame and cached beside the dataset
        assert len(list((data / "detections" / "oracle-1").glob("*.json"))) == 3


def test_box_tokens_are_refused_for_policies_without_dot_tokens_and_on_a_resume_without_them(data, tmp_path, capsys):
    from openmoo.cli import main

    assert main(["train", *_train_cmd(data, tmp_path / "rt1", "--policy", "rt1", "--box-tokens")[3:]]) != 0  # `moo train ...`
    assert "MOO only" in capsys.readouterr().err
    out = tmp_path / "moo"
    subprocess.run(_train_cmd(data, out, "--detector", "oracle", "--steps", "2"), check=True, capture_output=True)
    r = subprocess.run(_train_cmd(data, out, "--detector", "oracle", "--resume", "--box-tokens"), capture_output=True, text=True)
    assert r.returncode != 0 and "--box-tokens (the run has none)" in r.stderr
    r = subprocess.run(_train_cmd(data, out, "--detector", "oracle", "--resume", "--lift-tokens"), capture_output=True, text=True)
    assert r.returncode != 0 and "--lift-tokens (the run has none)" in r.stderr


def test_a_resume_that_leaves_out_the_detector_keeps_the_run_s_masks(data, tmp_path):
    """Left out on --resume, --detector is the run's (not the default miniowl); another one is refused, naming both."""
    out = tmp_path / "moo"
    subprocess.run(_train_cmd(data, out, "--detector", "oracle", "--steps", "2"), check=True, capture_output=True)
    r = subprocess.run(_train_cmd(data, out, "--detector", "none", "--resume"), capture_output=True, text=True)
    assert r.returncode != 0 and "--detector none (the run trained with oracle)" in r.stderr
    subprocess.run(_train_cmd(data, out, "--resume"), check=True, capture_output=True)
    meta = json.loads((out / "config.json").read_text())
    assert meta["steps"] == 4 and meta["detector"] == "oracle"


def test_tall_weight_draws_episodes_of_tall_objects_more_often(data, tmp_path):
    import numpy as np

    from openmoo.data import Dataset
    from openmoo.sim import TabletopEnv
    from openmoo.data.dataset import TALL_M, tall_targets
    from openmoo.windows import WindowSource

    ds = Dataset(data)
    tall = tall_targets(ds)
    for i, meta in enumerate(ds.metas):  # the catalog's shape says what the scene shows: the object's top above the table
        env = TabletopEnv(skill=meta["skill"], split=meta["split"], segmentation=False, image_size=32)
        env.reset(seed=meta["seed"])
        assert tall[i] == (env.world.obj(0).top_z >= TALL_M), meta["targets"][0]
    env, both = TabletopEnv(skill="pick", split="core", segmentation=False, image_size=32), set()
    for seed in range(30):  # and so on the core objects' scenes, tall and not (a quarter of them are tall)
        env.reset(seed=seed)
        shape = env.world.objects[0].spec.shape
        assert (shape.hi[2] - shape.lo[2] >= TALL_M) == (env.world.obj(0).top_z >= TALL_M), env.world.objects[0].spec.id
        both.add(bool(env.world.obj(0).top_z >= TALL_M))
    assert both == {True, False}
    masks = [np.zeros((128, 128), np.float32)] * len(ds)
    langs = np.repeat(np.arange(len(ds), dtype=np.float32)[:, None], 384, 1)  # the window's lang names its episode
    steps = np.array([ds.episode(i).steps for i in range(len(ds))], float)
    weights = np.array([4.0] + [1.0] * (len(ds) - 1))
    for w in (None, weights):
        source = WindowSource([str(data)], 1, masks, langs, seed=0, augment=False, weights=w)
        drawn = np.bincount([int(item["lang"][0]) for _, item in zip(range(3000), source)], minlength=len(ds)) / 3000
        want = steps * (1 if w is None else w)
        np.testing.assert_allclose(drawn, want / want.sum(), atol=0.03)
    with pytest.raises(ValueError, match="finite and above 0"):
        WindowSource([str(data)], 1, masks, langs, seed=0, augment=False, weights=np.zeros(len(ds)))
    with pytest.raises(ValueError, match="one per episode"):
        WindowSource([str(data)], 1, masks, langs, seed=0, augment=False, weights=np.ones(len(ds) + 1))
    # only grasps of an object as it stands: knock-over and place-upright objects are tall in their own frame but not grasped so
    from openmoo.catalog import load_catalog

    tall_ids = [o.id for o in load_catalog() if o.shape.hi[2] - o.shape.lo[2] >= TALL_M]

    class Metas:
        metas = [{"skill": s, "targets": [tall_ids[0]]} for s in ("pick", "move_near", "place_into", "knock_over", "place_upright")]

        def __len__(self):
            return len(self.metas)

    assert tall_targets(Metas()).tolist() == [True, True, True, False, False]
    out = tmp_path / "moo"  # recorded in the run, and a resume that would change the data order is refused
    r = subprocess.run(_train_cmd(data, out, "--detector", "oracle", "--steps", "2", "--tall-weight", "3"), check=True, capture_output=True,
                       text=True)
    assert f"--tall-weight 3: {int(tall.sum())} of {len(ds)} episodes have a tall first object" in r.stderr  # the weights train() built
    assert json.loads((out / "config.json").read_text())["tall_weight"] == 3.0
    r = subprocess.run(_train_cmd(data, out, "--detector", "oracle", "--resume", "--tall-weight", "2"), capture_output=True, text=True)
    assert r.returncode != 0 and "--tall-weight 2 (the run has 3)" in r.stderr
    r = subprocess.run(_train_cmd(data, out, "--detector", "oracle", "--tall-weight", "0", "--overwrite"), capture_output=True, text=True)
    assert r.returncode != 0 and "--tall-weight: expected a finite number > 0" in r.stderr


def test_skill_weight_draws_one_skills_episodes_more_often_and_is_recorded(tmp_path):
    import numpy as np

    from openmoo.data import Dataset
    from openmoo.data.dataset import skill_weights
    from openmoo.windows import WindowSource

    data = tmp_path / "d"  # seed 1's first two slots: a pick and a move-near
    collect(data, make_plan(["pick", "move_near"], "core", None, seed=1), 2, progress=False)
    ds = Dataset(data)
    skills = [m["skill"] for m in ds.metas]
    assert set(skills) == {"pick", "move_near"}
    weights = skill_weights(ds, {"move_near": 3.0, "knock_over": 5.0})  # a skill the data lacks changes nothing
    assert weights.tolist() == [3.0 if s == "move_near" else 1.0 for s in skills]
    masks = [np.zeros((128, 128), np.float32)] * len(ds)
    langs = np.repeat(np.arange(len(ds), dtype=np.float32)[:, None], 384, 1)  # the window's lang names its episode
    source = WindowSource([str(data)], 1, masks, langs, seed=0, augment=False, weights=weights)
    drawn = np.bincount([int(item["lang"][0]) for _, item in zip(range(3000), source)], minlength=len(ds)) / 3000
    want = np.array([ds.episode(i).steps for i in range(len(ds))], float) * weights
    np.testing.assert_allclose(drawn, want / want.sum(), atol=0.03)

    out = tmp_path / "moo"  # the weights train() built, recorded in the run; a resume that would change them is refused
    r = subprocess.run(_train_cmd(data, out, "--detector", "oracle", "--steps", "2", "--skill-weight", "move_near=3"), check=True,
                       capture_output=True, text=True)
    assert f"--skill-weight: move_near x3 ({skills.count('move_near')} episodes)" in r.stderr
    assert json.loads((out / "config.json").read_text())["skill_weight"] == {"move_near": 3.0}
    r = subprocess.run(_train_cmd(data, out, "--detector", "oracle", "--resume", "--skill-weight", "move_near=2"), capture_output=True,
                       text=True)
    assert r.returncode != 0 and "--skill-weight move_near=2 (the run has move_near=3)" in r.stderr
    subprocess.run(_train_cmd(data, out, "--resume"), check=True, capture_output=True)  # left out: the run's
    meta = json.loads((out / "config.json").read_text())
    assert meta["steps"] == 4 and meta["skill_weight"] == {"move_near": 3.0}
    for bad, said in ((["fly=2"], "unknown skill 'fly'"), (["pick=0"], "expected a finite number > 0 after pick="),
                      (["pick"], "expected SKILL=W"), (["pick=2", "pick=3"], "names pick twice"),
                      (["place_upright=2"], "the data holds no episode of it")):
        r = subprocess.run(_train_cmd(data, tmp_path / "bad", "--detector", "oracle", "--overwrite", "--skill-weight", *bad),
                           capture_output=True, text=True)
        assert r.returncode != 0 and said in r.stderr and "Traceback" not in r.stderr, (bad, r.stderr[-500:])


def test_box_sizes_in_training_are_the_ones_the_agent_gives_when_acting_in_the_same_scene(data):
    """Training reads box sizes from the cached first-frame detections; acting, from PolicyAgent's
    detection on the first frame: the same scene must give the same sizes (oracle boxes)."""
    import numpy as np

    from openmoo.data import Dataset
    from openmoo.episode import PolicyAgent
    from openmoo.policy import make_policy, preset
    from openmoo.sim import TabletopEnv
    from openmoo.windows import ValidationSet

    policy = make_policy(preset("moo-tiny", "moo", history=2, box_tokens=True)).eval()
    val = ValidationSet(data, policy, "oracle")
    ds = Dataset(data)
    for i, meta in enumerate(ds.metas):
        env = TabletopEnv(skill=meta["skill"], split=meta["split"], segmentation=False)
        obs, _ = env.reset(seed=meta["seed"])
        PolicyAgent(policy, detector="oracle").begin(env, obs)
        acting = policy._episode["prep"]["box"][0].numpy()
        np.testing.assert_allclose(acting, val.box_sizes[i], atol=1e-6)
        assert (acting[: len(meta["target_names"])] > 0).all()


def test_chunked_windows_carry_the_next_actions_of_the_same_episode(data):
    import numpy as np

    from openmoo.data import Dataset
    from openmoo.policy.tokenizer import ActionTokenizer
    from openmoo.windows import WindowSource

    ds = Dataset(data)
    masks = [np.zeros((128, 128), np.float32)] * len(ds)
    source = WindowSource([str(data)], 2, masks, np.zeros((len(ds), 384), np.float32), seed=0, augment=False, chunk=4)
    tok = ActionTokenizer()
    labels = [tok.encode(ds.episode(i).array("action")) for i in range(len(ds))]
    seen_end = 0
    for _, item in zip(range(60), source):
        action, valid = item["action"].numpy(), item["action_valid"].numpy()
        assert action.shape == (2, 4, 7) and valid.shape == (2, 4)
        # the window's last frame is some step t of some episode: its chunk is that episode's t..t+3
        hits = [(i, t) for i, lab in enumerate(labels) for t in range(len(lab))
                if np.array_equal(lab[t], action[-1, 0]) and all(np.array_equal(lab[t + j], action[-1, j])
                                                                 for j in range(4) if t + j < len(lab))
                and [t + j < len(lab) for j in range(4)] == valid[-1].tolist()]
        assert hits, "a chunk that is not the next actions of one episode"
        seen_end += not valid[-1].all()
    assert seen_end  # windows near an episode's end mark the steps past it


def test_step_metrics_of_a_known_prediction():
    import numpy as np

    from openmoo.windows import step_metrics

    label = np.zeros((4, 7), np.float32)
    label[:, 0] = 0.02  # 2 cm per step
    label[2:, 6] = 1
    pred = label.copy()
    pred[0, 0] = 0.03  # 1 cm off on one step
    pred[3, 6] = 0  # the jaw wrong on one step
    m = step_metrics(pred, np.array([0, 0, 0, 0]), label, np.array([0, 0, 0, 1]), ["pick", "pick", "knock_over", "knock_over"])
    assert m["trans_cm"] == pytest.approx(0.25) and m["trans_rel"] == pytest.approx(0.125)
    assert m["pick/trans_cm"] == pytest.approx(0.5) and m["knock_over/trans_cm"] == pytest.approx(0)
    assert m["grip_acc"] == 0.75 and m["knock_over/grip_acc"] == 0.5 and m["term_acc"] == 0.75
    assert m["term_recall"] == 0 and np.isnan(m["pick/term_recall"])  # pick's steps hold no terminate label
    assert np.isnan(m["yaw_turn_acc"])  # no label turns the wrist
    label[:, 5], pred[:, 5] = [0.1, -0.1, 0.01, 0.1], [0.05, 0.05, -0.2, 0.0]
    m = step_metrics(pred, np.array([0, 0, 0, 0]), label, np.array([0, 0, 0, 1]), ["pick", "pick", "knock_over", "knock_over"])
    # turning steps: 0 (same way), 1 (the other way), 3 (not turned); step 2's label turns under 2 degrees
    assert m["yaw_turn_acc"] == pytest.approx(1 / 3) and m["pick/yaw_turn_acc"] == 0.5 and m["knock_over/yaw_turn_acc"] == 0


def test_goal_targets_point_at_the_hand_where_the_jaw_command_next_changes(data):
    import numpy as np

    from openmoo.data import Dataset
    from openmoo.windows import episode_labels, goal_targets

    ds = Dataset(data)
    labels = episode_labels(ds)
    offset = 0
    for i in range(len(ds)):
        ep = ds.episode(i)
        pos, closed = ep.array("proprio")[:, :3], ep.array("action")[:, 6] > 0.5
        changes = [s for s in range(1, ep.steps) if closed[s] != closed[s - 1]]
        assert changes, "every pick and move-near demonstration closes the jaw"
        for t in range(ep.steps):
            target = next((s for s in changes if s > t), ep.steps - 1)
            np.testing.assert_allclose(labels["goal"][offset + t], pos[target] - pos[t], atol=1e-6)
        assert np.abs(labels["goal"][offset + changes[0] - 1]).sum() > 0  # the step before the grasp still has a way to go
        offset += ep.steps
    # a hand-made episode: open, open, closed, closed, open; the last step is its own goal
    proprio = np.zeros((5, 8), np.float32)
    proprio[:, 0] = [0, 1, 2, 3, 4]
    action = np.zeros((5, 7), np.float32)
    action[2:4, 6] = 1
    np.testing.assert_allclose(goal_targets(proprio, action, np.array([0, 5]))[:, 0], [2, 1, 2, 1, 0])


def test_ddp_two_processes_on_gloo_with_the_detector_in_the_loop(data, tmp_path):
    out = tmp_path / "ddp"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_port", "29533"]
    res = subprocess.run(cmd + _train_cmd(data, out)[1:], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    meta = json.loads((out / "config.json").read_text())
    assert meta["steps"] == 4 and meta["detector"] == "miniowl"
    cached = list((data / "detections").glob("miniowl-*/*.json"))
    assert len(cached) == 3 and all(json.loads(f.read_text())["queries"] for f in cached)


def test_resuming_into_an_ensemble_folder_is_refused(data, tmp_path):
    from openmoo.policy import make_policy
    from openmoo.policy.ensemble import save_ensemble

    save_ensemble([make_policy("moo-tiny"), make_policy("moo-tiny")], tmp_path / "ens")
    r = subprocess.run(_train_cmd(data, tmp_path / "ens", "--resume"), capture_output=True, text=True)
    assert r.returncode != 0 and "holds an ensemble of 2 policies" in r.stderr


def test_encoder_lr_scale_gives_the_encoder_its_share_of_the_rate_and_a_resume_keeps_it(data, tmp_path):
    import torch

    out = tmp_path / "scaled"
    subprocess.run(_train_cmd(data, out, "--detector", "oracle", "--encoder-lr-scale", "0.1"), check=True, capture_output=True)
    groups = torch.load(out / "train_state.pt", weights_only=False)["optimizer"]["param_groups"]
    assert [g["lr_scale"] for g in groups] == [1.0, 0.1]
    assert groups[1]["lr"] == pytest.approx(0.1 * groups[0]["lr"])
    p = load_policy(out)
    assert len(groups[1]["params"]) == len(list(p.encoder.parameters())) and p.meta["encoder_lr_scale"] == 0.1
    r = subprocess.run(_train_cmd(data, out, "--encoder-lr-scale", "0.5", "--resume", "--steps", "6"), capture_output=True, text=True)
    assert r.returncode == 2 and "--encoder-lr-scale 0.5 (the run has 0.1)" in r.stderr
    subprocess.run(_train_cmd(data, out, "--resume", "--steps", "6"), check=True, capture_output=True)  # left out: the run's 0.1
    assert load_policy(out).meta["steps"] == 6


def test_colour_jitter_changes_the_light_not_the_windows(data):
    """--colour-jitter draws the same windows as without it (its own random stream), with one
    light per window: every frame scaled alike, the mask untouched; strengths outside [0, 1) are refused."""
    import numpy as np
    import torch

    from openmoo.data import Dataset
    from openmoo.windows import WindowSource, colour_jitter

    ds = Dataset(data)
    masks = [np.zeros((128, 128), np.float32)] * len(ds)
    langs = np.zeros((len(ds), 384), np.float32)
    plain = WindowSource([str(data)], 2, masks, langs, seed=3, augment=False)
    lit = WindowSource([str(data)], 2, masks, langs, seed=3, augment=False, colour_jitter=0.5)
    changed = 0
    for (_, a), (_, b) in zip(zip(range(20), plain), zip(range(20), lit)):
        for key in ("proprio", "action", "terminate", "mask", "valid"):
            assert torch.equal(a[key], b[key]), key
        changed += not torch.equal(a["rgb"], b["rgb"])
    assert changed >= 18
    rgb = np.full((2, 8, 8, 3), 100, np.uint8)
    out = colour_jitter(rgb, np.random.default_rng(0), 0.5)
    assert out.dtype == np.uint8 and out.shape == rgb.shape and np.array_equal(out[0], out[1]) and not np.array_equal(out, rgb)
    assert np.array_equal(colour_jitter(rgb, np.random.default_rng(0), 0.0), rgb)
    with pytest.raises(ValueError, match="colour_jitter"):
        WindowSource([str(data)], 2, masks, langs, seed=3, augment=False, colour_jitter=1.0)
