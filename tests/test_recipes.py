"""The analysis recipes read `moo eval` records as documented."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from openmoo.data.dataset import tall_objects

ROOT = Path(__file__).resolve().parents[1]


def _records(folder: Path, outcomes: dict[tuple, tuple[bool, str]]) -> Path:
    folder.mkdir(parents=True)
    lines = [json.dumps({"skill": s, "split": sp, "variant": "default", "seed": seed, "target": t, "success": ok})
             for (s, sp, seed), (ok, t) in outcomes.items()]
    (folder / "episodes.jsonl").write_text("\n".join(lines) + "\n")
    return folder


def test_compare_results_splits_grasps_by_the_first_objects_height(tmp_path):
    tall = tall_objects()
    assert tall("green_water_bottle") and not tall("green_apple")  # a bottle stands 10 cm or more, an apple does not
    base = {("pick", "seen", 0): (False, "green_water_bottle"), ("pick", "seen", 1): (True, "green_apple"),
            ("knock_over", "seen", 0): (True, "green_water_bottle"),  # knock-over is not a grasp: never counted
            ("move_near", "seen", 0): (False, "green_water_bottle")}
    other = dict(base)
    other[("pick", "seen", 0)] = (True, "green_water_bottle")
    a, b = _records(tmp_path / "a", base), _records(tmp_path / "b", other)
    out = subprocess.run([sys.executable, str(ROOT / "recipes" / "compare_results.py"), str(a), str(b), "--by-height"],
                         capture_output=True, text=True, check=True).stdout
    rows = {tuple(c.strip() for c in line.strip("|").split("|")[:2]): line for line in out.splitlines() if line.startswith("| tall") or line.startswith("| other")}
    assert "0 / 2 (0 %)" in rows[("tall (>= 10 cm)", "seen")] and "1 / 2 (50 %)" in rows[("tall (>= 10 cm)", "seen")]
    assert rows[("other", "seen")].count("1 / 1 (100 %)") == 2


def test_compare_results_pools_folders_joined_with_plus(tmp_path):
    script = str(ROOT / "recipes" / "compare_results.py")
    seed0 = {("pick", "seen", 0): (True, "green_apple"), ("pick", "seen", 1): (False, "green_apple")}
    seed1 = {("pick", "seen", 0): (False, "green_apple"), ("pick", "seen", 1): (False, "green_apple")}
    fresh = {("pick", "seen", 9): (True, "green_apple")}  # another episode set: joined, not averaged
    base = {**{k: (False, t) for k, (_, t) in seed0.items()}, ("pick", "seen", 9): (False, "green_apple")}
    a0, a1, af = (_records(tmp_path / n, r) for n, r in (("a0", seed0), ("a1", seed1), ("af", fresh)))
    b = _records(tmp_path / "b", base)
    out = subprocess.run([sys.executable, script, str(b), f"{a0}+{a1}+{af}"], capture_output=True, text=True, check=True).stdout
    assert f"{a0}+{a1}+{af}: 3 episodes (2 averaged over 2 folders, 1 averaged over 1 folder)" in out
    pick = next(line for line in out.splitlines() if line.startswith("| pick"))
    assert "| 0 % |" in pick and "50 % (+50," in pick  # (1 + 0) / 2, (0 + 0) / 2 and 1: a mean of 0.5
    twice = subprocess.run([sys.executable, script, str(b), f"{a0}+{a0}"], capture_output=True, text=True)
    assert twice.returncode != 0 and "a folder appears twice" in twice.stderr


def test_lift_check_measures_the_lifted_boxes_against_the_experts_grasps(tmp_path):
    from openmoo.data.collect import collect, make_plan

    root = tmp_path / "d"
    collect(root, make_plan(["pick"], "core", None, seed=2), 2, progress=False)
    out = subprocess.run([sys.executable, str(ROOT / "recipes" / "lift_check.py"), "--val-data", str(root), "--detector", "oracle"],
                         capture_output=True, text=True, check=True).stdout
    header = out.splitlines()[0]
    n = int(header.split(": ")[1].split(" grasps")[0])
    assert n == 2  # every pick closes the jaw once, on an object the oracle finds
    lift = next(line for line in out.splitlines() if line.startswith("| lift"))
    ray = next(line for line in out.splitlines() if line.startswith("| dot ray at 3 cm"))
    assert lift.count(" cm |") == 6 and ray.count(" cm |") == 3  # the row names its height, then two distances


def test_main_job_seeds_counts_each_seeds_verdict():
    out = subprocess.run([sys.executable, str(ROOT / "recipes" / "main_job_seeds.py"), "--policy", "expert", "--seeds", "2"],
                         capture_output=True, text=True, check=True).stdout
    verdicts = [line.split()[2] for line in out.splitlines() if line.startswith("seed ")]
    assert len(verdicts) == 2 and set(verdicts) <= {"SUCCESS", "failure"}
    k = verdicts.count("SUCCESS")
    assert f"'pick purple eggplant' with expert: {k} of 2 seeds succeed" in out
    bad = subprocess.run([sys.executable, str(ROOT / "recipes" / "main_job_seeds.py"), "--seeds", "0"], capture_output=True, text=True)
    assert bad.returncode == 2 and "--seeds must be at least 1" in bad.stderr


def test_results_chart_draws_separate_evaluations_of_the_same_episodes(tmp_path):
    """One chart from evaluations run apart; evaluations of other episodes are refused, naming the folder."""
    def folder(name, wins, seeds=(0, 1)):
        f = tmp_path / name
        f.mkdir()
        rows = [{"skill": s, "split": sp, "variant": "default", "seed": k, "target": "green_apple", "success": (s, sp, k) in wins,
                 "not_found": False} for s in ("pick", "knock_over") for sp in ("seen", "unseen_category") for k in seeds]
        (f / "episodes.jsonl").write_text("\n".join(map(json.dumps, rows)) + "\n")
        return f

    a, b = folder("a", {("pick", "seen", 0)}), folder("b", set())
    chart = tmp_path / "chart.png"
    run = [sys.executable, str(ROOT / "recipes" / "results_chart.py")]
    subprocess.run(run + [f"{a}=MOO", f"{b}=RT-1", "--out", str(chart)], capture_output=True, text=True, check=True)
    assert chart.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from PIL import Image

    assert Image.open(chart).size[0] < 1200  # two panels (splits) of two skills and the mean, as moo eval draws them
    other = folder("c", set(), seeds=(0, 2))
    r = subprocess.run(run + [str(a), str(other), "--out", str(chart)], capture_output=True, text=True)
    assert r.returncode != 0 and f"{other} holds other episodes" in r.stderr
    r = subprocess.run(run + [str(tmp_path), "--out", str(chart)], capture_output=True, text=True)
    assert r.returncode != 0 and "no episodes.jsonl" in r.stderr


def test_user_catalog_objects_counts_every_scene_once_per_object_and_detector(capsys):
    """Six scenes of the example catalog's six objects: one row per object, and for each detector
    its found / wrong box / not found add up to the row's scenes; a bad catalog or an empty
    detector list is a one-line error."""
    sys.path.insert(0, str(ROOT / "recipes"))
    try:
        import user_catalog_objects
    finally:
        sys.path.pop(0)
    assert user_catalog_objects.main(["--detectors", "miniowl,miniowl-v5", "--catalog", str(ROOT / "tests/data/user_catalog.yaml"),
                                      "--scenes", "6"]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| An image of")]
    assert 1 <= len(rows) <= 6
    total = 0
    for line in rows:
        cells = [c.strip() for c in line.strip("|").split("|")[1:]]
        scenes = int(cells[0])
        assert len(cells) == 3 and all(sum(map(int, c.split(" / "))) == scenes for c in cells[1:])
        total += scenes
    assert total <= 6
    with pytest.raises(SystemExit, match="nope.yaml"):
        user_catalog_objects.main(["--catalog", "nope.yaml", "--scenes", "2"])
    with pytest.raises(SystemExit):
        user_catalog_objects.main(["--detectors", ",", "--catalog", str(ROOT / "tests/data/user_catalog.yaml")])
    assert "names no detector" in capsys.readouterr().err


def test_not_found_check_rebuilds_the_missed_scene_and_scores_the_object_it_names(tmp_path, capsys):
    """A one-episode evaluation whose reason names the missed object: its scene is rebuilt from the
    record's skill, split and seed, and the named object gets one row (one episode, missed once, its
    best box scored); a folder without records is a one-line error."""
    sys.path.insert(0, str(ROOT / "recipes"))
    try:
        import not_found_check
    finally:
        sys.path.pop(0)
    folder = tmp_path / "moo"
    folder.mkdir()
    record = {"skill": "pick", "split": "unseen_object", "variant": "default", "k": 22, "seed": 2000022,
              "instruction": "pick black soda can", "target": "black_soda_can", "queries": [], "success": False,
              "reason": "object not found: black soda can was not found in the image; no mask can be made", "not_found": True}
    (folder / "episodes.jsonl").write_text(json.dumps(record) + "\n")
    (folder / "eval.json").write_text(json.dumps({"policy": "moo", "detector": "miniowl-v5"}))
    assert not_found_check.main([str(folder), "--per-object", "3"]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| black soda can")]
    assert len(rows) == 1
    cells = [c.strip() for c in rows[0].strip("|").split("|")]
    assert cells[1:3] == ["1", "1"] and 0.0 <= float(cells[3].split()[0]) <= 1.0 and cells[4] in ("0", "1")
    with pytest.raises(SystemExit, match="episodes.jsonl does not exist"):
        not_found_check.main([str(tmp_path / "nowhere")])
    with pytest.raises(SystemExit, match="miniowl"):
        not_found_check.main([str(folder), "--detector", "owlvit"])
    (folder / "eval.json").write_text(json.dumps({"policy": "moo", "detector": "miniowl-v5", "modality": "image"}))
    with pytest.raises(SystemExit, match="text queries only"):
        not_found_check.main([str(folder)])
