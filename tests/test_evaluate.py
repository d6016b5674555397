"""Closed-loop evaluation: statistics, the tiny end-to-end run through the CLI (collect, train,
evaluate every skill), result files and their schema, resume, parallel workers, not-found."""

import json

import pytest

from openmoo.cli import main
from openmoo.reports import format_endings, summarize, wilson

SKILLS = ["pick", "move_near", "knock_over", "place_upright", "place_into"]


def test_wilson_interval_matches_the_formula_and_stays_in_0_1():
    lo, hi = wilson(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-3) and hi == pytest.approx(0.7634, abs=1e-3)
    assert wilson(0, 10)[0] == 0.0 and wilson(0, 10)[1] == pytest.approx(0.2775, abs=1e-3)
    assert wilson(10, 10)[1] == 1.0 and wilson(10, 10)[0] == pytest.approx(0.7225, abs=1e-3)
    assert wilson(0, 0) == (0.0, 1.0)


def test_summarize_counts_cells_objects_and_split_means():
    recs = [
        {"skill": "pick", "split": "seen", "target": "a", "success": True, "not_found": False},
        {"skill": "pick", "split": "seen", "target": "b", "success": False, "not_found": True},
        {"skill": "knock_over", "split": "seen", "target": "a", "success": True, "not_found": False},
    ]
    s = summarize(recs)
    assert s["cells"]["pick/seen"]["success"] == 1 and s["cells"]["pick/seen"]["not_found"] == 1
    assert s["cells"]["pick/seen"]["rate"] == 0.5 and s["cells"]["knock_over/seen"]["rate"] == 1.0
    assert s["split_mean"]["seen"] == 0.75  # the mean over skills, not over episodes
    assert s["per_object"]["a"]["episodes"] == 2 and s["per_object"]["b"]["success"] == 0
    assert s["endings"] == {"pick": {"failures": 1, "time_limit": 0, "kinds": {"not recorded": 1}}}  # a record from before endings


def test_endings_count_each_skills_failures_by_kind_most_frequent_first():
    def rec(skill, ending, time_limit=False):
        return {"skill": skill, "split": "seen", "target": "a", "success": ending == "success", "not_found": ending == "object not found",
                "ending": ending, "time_limit": time_limit}

    recs = [rec("pick", "dropped"), rec("pick", "never grasped", True), rec("pick", "never grasped"), rec("pick", "success"),
            rec("place_upright", "upside down"), rec("knock_over", "success")]
    s = summarize(recs)
    assert s["endings"]["pick"] == {"failures": 3, "time_limit": 1, "kinds": {"never grasped": 2, "dropped": 1}}
    assert list(s["endings"]) == ["pick", "place_upright"]  # a skill without failures has no row
    md = format_endings(s, ["pick", "knock_over", "place_upright"])
    assert "| pick | 3 | never grasped 2, dropped 1 | 1 |" in md and "| place_upright | 1 | upside down 1 | 0 |" in md
    assert "knock_over" not in md


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A handful of episodes and a few training steps, through the CLI."""
    root = tmp_path_factory.mktemp("e2e")
    data, ckpt = root / "data", root / "policy"
    assert main(["collect", "--out", str(data), "--skills", ",".join(SKILLS), "--split", "core", "--episodes", "5", "--seed", "3"]) == 0
    assert main(["train", "--data", str(data), "--preset", "moo-tiny", "--steps", "3", "--batch", "2", "--history", "2",
                 "--loader-workers", "0", "--detector", "oracle", "--keep-every", "2", "--out", str(ckpt)]) == 0
    return root, ckpt


def test_end_to_end_eval_writes_tables_chart_videos_and_resumes(trained, capsys):
    root, ckpt = trained
    out = root / "eval"
    args = ["eval", "--policy", str(ckpt), "--skills", "all", "--splits", "seen", "--episodes", "1", "--detector", "oracle",
            "--out", str(out)]
    assert main(args) == 0
    folder = out / "policy"
    res = json.loads((folder / "results.json").read_text())
    assert set(res["cells"]) == {f"{s}/seen" for s in SKILLS}
    for c in res["cells"].values():
        assert c["episodes"] == 1 and 0 <= c["ci95"][0] <= c["rate"] <= c["ci95"][1] <= 1
    assert res["settings"]["detector"] == "oracle" and res["settings"]["seeds"] == [2_000_000, 2_000_000]
    assert res["policy"]["kind"] == "moo" and res["policy"]["dataset"] == str(root / "data") and res["code_version"]
    assert sum(o["episodes"] for o in res["per_object"].values()) == 5
    md = (folder / "results.md").read_text()
    assert "| place_into |" in md and "mean over skills" in md
    lines = (folder / "episodes.jsonl").read_text().splitlines()
    assert len(lines) == 5 and {json.loads(x)["skill"] for x in lines} == set(SKILLS)
    from openmoo.sim.skills import ENDINGS

    for x in map(json.loads, lines):  # every episode says how it ended
        assert (x["ending"] == "success") == x["success"] and (x["success"] or x["ending"] in ENDINGS)
        assert isinstance(x["time_limit"], bool)
    if not all(json.loads(x)["success"] for x in lines):
        assert "How the failures ended" in md
    videos = list((folder / "videos").glob("*.mp4"))
    assert len(videos) == 5 and all(v.stat().st_size > 1000 for v in videos)
    assert (folder / "chart.png").stat().st_size > 5000
    capsys.readouterr()
    # an interrupted run continues: only the missing episodes are run again
    log = folder / "episodes.jsonl"
    log.write_text("\n".join(lines[:2]) + "\n")
    assert main(args) == 0
    again = log.read_text().splitlines()
    assert len(again) == 5 and again[:2] == lines[:2]
    assert {(json.loads(x)["skill"], json.loads(x)["k"]) for x in again} == {(s, 0) for s in SKILLS}
    # other settings in the same folder are refused rather than mixed in
    assert main(args[:-2] + ["--seed", "7", "--out", str(out)]) == 2
    assert "other settings" in capsys.readouterr().err


def test_learning_curve_evaluates_every_kept_checkpoint(trained, capsys):
    _, ckpt = trained
    assert main(["learning-curve", str(ckpt), "--episodes", "1", "--detector", "oracle"]) == 0
    curve = json.loads((ckpt / "curve" / "curve.json").read_text())
    assert [p["step"] for p in curve["points"]] == [2, 3]
    assert all(p["cells"]["pick/seen"]["episodes"] == 1 and p["train_minutes"] >= 0 for p in curve["points"])
    assert (ckpt / "curve" / "curve.png").exists() and "| 3 |" in capsys.readouterr().out


def test_parallel_workers_compare_policies(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["eval", "--policy", "expert", "--skills", "pick", "--splits", "seen,unseen_category", "--episodes", "2",
                 "--workers", "2", "--videos", "0", "--out", str(out)]) == 0
    res = json.loads((out / "expert" / "results.json").read_text())
    assert res["cells"]["pick/seen"]["success"] == 2 and res["cells"]["pick/unseen_category"]["episodes"] == 2
    assert not (out / "expert" / "videos").exists()


def test_unknown_skill_policy_or_variant_is_a_clear_error(tmp_path, capsys):
    out = ["--out", str(tmp_path / "ev")]
    assert main(["eval", "--policy", "expert", "--skills", "juggle", *out]) == 2
    assert "unknown skill juggle" in capsys.readouterr().err
    assert main(["eval", "--policy", "nonexistent-policy", "--skills", "pick", *out]) == 2
    assert "neither a shipped policy" in capsys.readouterr().err
    assert main(["eval", "--policy", "expert", "--skills", "pick", "--variant", "moon_base", *out]) == 2
    assert "moon_base" in capsys.readouterr().err
    assert not (tmp_path / "ev").exists()


def test_detector_that_finds_nothing_is_reported_not_crashed(trained, tmp_path, capsys, blind_detector):
    _, ckpt = trained
    video = tmp_path / "run.mp4"
    assert main(["run", "pick red soda can", "--policy", str(ckpt), "--detector", blind_detector, "--video", str(video), "--json"]) == 1
    res = json.loads(capsys.readouterr().out)
    assert res["not_found"] and "object not found" in res["reason"] and res["detections"] == {"red soda can": None}
    assert (tmp_path / "run.png").exists() and not video.exists()
    assert main(["eval", "--policy", str(ckpt), "--skills", "pick", "--splits", "seen", "--episodes", "1", "--detector", blind_detector,
                 "--out", str(tmp_path / "ev"), "--json"]) == 0
    cell = json.loads(capsys.readouterr().out)["policy"]["cells"]["pick/seen"]
    assert cell["not_found"] == 1 and cell["success"] == 0


def test_eval_without_a_detector_uses_the_one_the_policy_trained_with(trained):
    root, ckpt = trained  # trained on oracle masks
    out = root / "eval-own"
    assert main(["eval", "--policy", str(ckpt), "--skills", "pick", "--splits", "seen", "--episodes", "1", "--videos", "0",
                 "--out", str(out)]) == 0
    assert json.loads((out / "policy" / "results.json").read_text())["settings"]["detector"] == "oracle"
    assert json.loads((out / "policy" / "eval.json").read_text())["detector"] == "oracle"
