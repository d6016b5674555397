import json
import os
import signal
import subprocess
import sys
import time
import zipfile

import numpy as np
import pytest

from openmoo.cli import main
from openmoo.data import Dataset, DatasetError, check, collect, make_plan
from openmoo.data.collect import record_episode
from openmoo.data.format import episode_path


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    root = tmp_path_factory.mktemp("ds") / "pick"
    plan = make_plan(["pick", "knock_over"], "train", None, seed=3)
    collect(root, plan, 3, workers=1, progress=False)
    return root, plan


def test_round_trip(small):
    root, plan = small
    ds = Dataset(root)
    assert len(ds) == 3
    m = ds.episode(1).meta
    assert m["success"] and m["skill"] in ("pick", "knock_over") and m["targets"] and m["target_names"]
    assert set(m) >= {"instruction", "seed", "objects", "reason", "detections", "format_version"}
    ep = ds.episode(1)
    assert ep.rgb(0).shape == (128, 128, 3) and ep.array("action").shape == (ep.steps, 7)
    assert ep.array("proprio").shape == (ep.steps, 8) and ep.array("terminate")[-1] == 1
    assert (ep.seg0() == 0).sum() > 0  # the target is visible in the first frame
    # The stored frames are exactly what the camera saw (lossless), for the slot's seed.
    from openmoo.episode import ExpertAgent
    from openmoo.sim import TabletopEnv

    skill, split = plan.slot(1)
    rec = record_episode(TabletopEnv(skill=skill, split=split, segmentation=False), ExpertAgent(), plan.episode_seed(1, 0))
    np.testing.assert_array_equal(rec.rgb[3], ep.rgb(3))
    np.testing.assert_array_equal(rec.action, ep.array("action"))


def test_windows_pad_at_episode_start(small):
    ds = Dataset(small[0])
    w = ds.window(0, 0, history=6)
    assert w["rgb"].shape == (6, 128, 128, 3) and w["pad"].tolist() == [True] * 5 + [False]
    assert all(np.array_equal(w["rgb"][k], w["rgb"][5]) for k in range(5))
    w = ds.window(0, 2, history=6)
    assert w["pad"].tolist() == [True, True, True, False, False, False]
    np.testing.assert_array_equal(w["action"][-1], ds.episode(0).array("action")[2])
    last = ds.episode(0).steps - 1
    assert not ds.window(0, last, history=6)["pad"].any()
    with pytest.raises(IndexError):
        ds.episode(0).rgb(last + 1)


def test_resume_after_crash_continues_without_duplicates(tmp_path):
    root = tmp_path / "r"
    plan = make_plan(["pick"], "train", None, seed=1)
    collect(root, plan, 2, progress=False)
    first = episode_path(root, 0).read_bytes()
    stale = episode_path(root, 2).with_suffix(".tmp999")
    stale.write_bytes(b"half an episode")  # a writer killed mid-episode
    episode_path(root, 1).unlink()  # and one episode that never finished
    st = collect(root, plan, 3, progress=False)
    assert st["slots"] == 2 and not stale.exists()
    assert episode_path(root, 0).read_bytes() == first  # untouched
    assert len(Dataset(root)) == 3 and check(root) == []


def test_resume_with_another_plan_is_refused(tmp_path):
    root = tmp_path / "r"
    collect(root, make_plan(["pick"], "train", None, seed=1), 1, progress=False)
    with pytest.raises(DatasetError, match="different plan"):
        collect(root, make_plan(["pick"], "train", None, seed=2), 1, progress=False)


def test_kill_minus_nine_midway_leaves_a_valid_dataset(tmp_path):
    root = tmp_path / "k"
    cmd = [sys.executable, "-m", "openmoo.cli", "collect", "--out", str(root), "--skills", "pick", "--episodes", "40", "--seed", "5"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and len(list((root / "episodes").glob("*.zip"))) < 2:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    n = len(list((root / "episodes").glob("*.zip")))
    assert 2 <= n < 40
    Dataset(root)  # every finished file is complete
    assert main(["collect", "--out", str(root), "--skills", "pick", "--episodes", str(n + 1), "--seed", "5"]) == 0
    assert len(Dataset(root)) == n + 1 and check(root) == []


def test_corrupt_files_are_named(tmp_path, small):
    import shutil

    root = tmp_path / "c"
    shutil.copytree(small[0], root)
    bad = episode_path(root, 1)
    data = bad.read_bytes()
    bad.write_bytes(data[: len(data) // 2])  # truncated
    with pytest.raises(DatasetError, match="000001.zip"):
        Dataset(root)
    probs = check(root)
    assert len(probs) == 1 and "000001.zip" in probs[0]
    bad.write_bytes(data)
    # flip bytes inside a stored frame: the directory is fine, the CRC is not
    info = zipfile.ZipFile(bad).getinfo("rgb/0002.png")
    raw = bytearray(data)
    off = info.header_offset + 30 + len(info.filename) + 40
    raw[off : off + 8] = b"\x00" * 8
    bad.write_bytes(bytes(raw))
    assert any("000001.zip" in p and "corrupt" in p for p in check(root))
    hdr = json.loads((root / "dataset.json").read_text())
    hdr["format_version"] = 99
    (root / "dataset.json").write_text(json.dumps(hdr))
    with pytest.raises(DatasetError, match="format version 99"):
        Dataset(root)


def test_paper_mix_shape():
    plan = make_plan(None, "train", "paper", seed=0)
    slots = [plan.slot(k) for k in range(3000)]
    diverse = sum(s == ("pick", "diverse") for s in slots) / len(slots)
    assert abs(diverse - 13239 / 59051) < 0.03
    assert {s for s, sp in slots if sp == "core"} == {"pick", "move_near", "knock_over", "place_upright", "place_into"}
    assert all(sp == "core" for s, sp in slots if s != "pick")


def test_cli_stats_show_check(small, tmp_path, capsys):
    root = str(small[0])
    assert main(["dataset", "stats", root, "--plot", str(tmp_path / "s.png"), "--json"]) == 0
    st = json.loads(capsys.readouterr().out)
    assert st["episodes"] == 3 and sum(st["per_skill"].values()) == 3 and (tmp_path / "s.png").stat().st_size > 1000
    assert main(["dataset", "show", root, "--episode", "2", "--out", str(tmp_path / "e.gif")]) == 0
    assert (tmp_path / "e.gif").stat().st_size > 1000
    assert main(["dataset", "show", root, "--episode", "9"]) == 2
    assert main(["dataset", "check", root]) == 0


def test_open_episode_files_are_bounded(small, monkeypatch):
    """A large dataset opened by the trainer and its loader must not run out of file handles."""
    from openmoo.data import format as fmt

    monkeypatch.setattr(fmt, "MAX_OPEN", 2)
    ds = Dataset(small[0])
    assert len(ds) > 2
    frames = [ds.episode(i).rgb(0) for i in range(len(ds))] + [ds.episode(0).rgb(1)]
    assert len(fmt._open_files) <= 2 and all(f.shape == (128, 128, 3) for f in frames)


def test_near_noise_is_part_of_the_plan_and_the_meta(tmp_path):
    """An expert dataset without near-object noise keeps the header it had before the option
    existed; one with it records it, and resuming it with another value is refused."""
    assert "noise_near" not in make_plan(["pick"], "train", None, seed=1).comparable()
    root = tmp_path / "dart"
    plan = make_plan(["pick"], "train", None, seed=1, noise=0.01, noise_near=0.003)
    collect(root, plan, 1, progress=False)
    assert json.loads((root / "dataset.json").read_text())["plan"]["noise_near"] == 0.003
    assert Dataset(root).episode(0).meta["noise_near"] == 0.003
    with pytest.raises(DatasetError, match="different plan"):
        collect(root, make_plan(["pick"], "train", None, seed=1, noise=0.01, noise_near=0.002), 1, progress=False)


def test_descent_slope_is_part_of_the_plan_and_the_meta(tmp_path):
    """The default slope keeps the header as it was; another is recorded in the header and each
    episode, and resuming with a third is refused."""
    assert "descent_slope" not in make_plan(["pick"], "train", None, seed=1).comparable()
    root = tmp_path / "shallow"
    plan = make_plan(["pick"], "train", None, seed=1, descent_slope=1.5)
    collect(root, plan, 1, progress=False)
    assert json.loads((root / "dataset.json").read_text())["plan"]["descent_slope"] == 1.5
    assert Dataset(root).episode(0).meta["descent_slope"] == 1.5
    with pytest.raises(DatasetError, match="different plan"):
        collect(root, make_plan(["pick"], "train", None, seed=1, descent_slope=2.0), 1, progress=False)


def test_upright_yaw_is_part_of_the_plan_and_of_place_upright_metas_only(tmp_path):
    """The default keeps the header as it was; "top" is recorded in the header and in each
    place-upright episode (the one skill it changes: other skills' episodes stay byte for byte as
    the default collects them); resuming with the default is refused."""
    assert "upright_yaw" not in make_plan(["pick"], "train", None, seed=1).comparable()
    root = tmp_path / "top"
    collect(root, make_plan(["pick", "place_upright"], "train", None, seed=3, upright_yaw="top"), 4, progress=False)
    assert json.loads((root / "dataset.json").read_text())["plan"]["upright_yaw"] == "top"
    metas = [Dataset(root).episode(k).meta for k in range(4)]
    assert {m["skill"] for m in metas} == {"pick", "place_upright"}
    for m in metas:
        assert m.get("upright_yaw") == ("top" if m["skill"] == "place_upright" else None)
    with pytest.raises(DatasetError, match="different plan"):
        collect(root, make_plan(["pick", "place_upright"], "train", None, seed=3), 4, progress=False)


def test_false_close_is_part_of_the_plan_and_the_meta(tmp_path):
    """A dataset without premature closes keeps the header it had before the option existed; one
    with them records the share in the header and, in each episode, whether its jaw closed early."""
    assert "false_close" not in make_plan(["pick"], "train", None, seed=1).comparable()
    root = tmp_path / "fc"
    collect(root, make_plan(["pick"], "train", None, seed=1, false_close=1.0), 2, progress=False)
    assert json.loads((root / "dataset.json").read_text())["plan"]["false_close"] == 1.0
    metas = [Dataset(root).episode(i).meta for i in range(2)]
    assert all(m["false_close"] == 1.0 and isinstance(m["false_closed"], bool) for m in metas)
    assert any(m["false_closed"] for m in metas)
    with pytest.raises(DatasetError, match="different plan"):
        collect(root, make_plan(["pick"], "train", None, seed=1, false_close=0.5), 2, progress=False)


def test_generated_split_collects_procedural_objects(tmp_path):
    """--split generated: the instruction's objects are the plan's procedural objects (new names and
    shapes beyond the catalog), the count is part of the plan, and the bad combinations are refused."""
    from openmoo.catalog import load_catalog
    from openmoo.data.collect import generated_catalog

    cat = generated_catalog(40)
    first = cat.split("generated")[0]
    assert len(cat) == len(load_catalog()) + 40 and first.split == "generated" and first.id.startswith("gen")
    assert generated_catalog(5).split("generated") == cat.split("generated")[:5]  # object k is the same for every N
    assert load_catalog().split("generated") == []  # the default catalog holds none

    root = tmp_path / "gen"
    plan = make_plan(["pick", "move_near"], "generated", None, seed=2, generated=40)
    assert plan.comparable()["generated"] == 40 and "generated" not in make_plan(["pick"], "train", None).comparable()
    collect(root, plan, 3, progress=False)
    ds = Dataset(root)
    pool = {o.id: o.name for o in cat.split("generated")}
    for m in ds.metas:
        assert m["success"] and m["split"] == "generated"
        assert all(t in pool for t in m["targets"]) and pool[m["targets"][0]] in m["instruction"]
    with pytest.raises(DatasetError, match="different plan"):
        collect(root, make_plan(["pick", "move_near"], "generated", None, seed=2, generated=41), 3, progress=False)
    with pytest.raises(ValueError, match="needs --generated"):
        make_plan(["pick"], "generated", None)
    with pytest.raises(ValueError, match="needs --split generated"):
        make_plan(["pick"], "train", None, generated=10)
    with pytest.raises(ValueError, match="not with --mix"):
        make_plan(None, "train", "paper", generated=10)
    with pytest.raises(ValueError, match="knock_over cannot use --split generated"):
        make_plan(["knock_over"], "generated", None, generated=10)
    from openmoo.sim.env import TabletopEnv

    with pytest.raises(ValueError, match="exist only in scenes of `moo collect`"):  # e.g. moo bench-expert --splits generated
        TabletopEnv(skill="pick", split="generated", segmentation=False).reset(seed=0)


def test_generated_kinds_choose_the_procedural_shapes():
    """--generated-kinds draws the pool from the named kinds only, is part of the plan (so a resume
    with other kinds is refused), and a bad or left-out kind is refused by name."""
    from openmoo.data.collect import generated_catalog

    pool = generated_catalog(60, "cylinder,bottle").split("generated")
    assert len(pool) == 60 and {o.category for o in pool} == {"generated_cylinder", "generated_bottle"}
    every = {o.category for o in generated_catalog(200).split("generated")}
    assert {"generated_rod", "generated_dumbbell"} <= every  # the default draws every kind ...
    assert not every & {"generated_peg", "generated_goblet"}  # ... but the left-out ones
    plan = make_plan(["pick"], "generated", None, generated=60, generated_kinds="cylinder,bottle")
    assert plan.comparable()["generated_kinds"] == "cylinder,bottle"
    assert "generated_kinds" not in make_plan(["pick"], "generated", None, generated=60).comparable()
    with pytest.raises(ValueError, match="unknown procedural kind 'cube'"):
        make_plan(["pick"], "generated", None, generated=60, generated_kinds="cylinder,cube")
    with pytest.raises(ValueError, match="goblet is left out"):
        make_plan(["pick"], "generated", None, generated=60, generated_kinds="goblet")
    with pytest.raises(ValueError, match="goes with --split generated"):
        make_plan(["pick"], "train", None, generated_kinds="rod")


def test_stats_chart_stays_readable_for_a_large_pool(tmp_path, monkeypatch):
    """A generated pool has 1,000 objects: the chart draws only the PLOT_OBJECTS with the most episodes."""
    from PIL import Image

    from openmoo.data import dataset as dataset_mod

    per = {f"gen_{i:04d}": 1 + i % 7 for i in range(300)}
    stats = {"episodes": sum(per.values()), "per_object": dict(sorted(per.items(), key=lambda kv: -kv[1])),
             "per_skill": {"pick": sum(per.values())}, "per_object_skill": {o: {"pick": n} for o, n in per.items()}}
    wide = Image.open(dataset_mod.plot_stats(stats, tmp_path / "all.png")).size[0]
    monkeypatch.setattr(dataset_mod, "PLOT_OBJECTS", 100)
    narrow = Image.open(dataset_mod.plot_stats(stats, tmp_path / "top.png")).size[0]
    assert narrow < 0.6 * wide  # 100 bars instead of 200
