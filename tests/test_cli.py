import json

from openmoo.cli import main


def test_catalog_table_and_json(capsys):
    assert main(["catalog"]) == 0
    out = capsys.readouterr().out
    assert "red_soda_can" in out and "unseen_category 25" in out
    assert main(["catalog", "--json", "--split", "unseen_category"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert len(d["objects"]) == 25 and all("unseen_category" in o["splits"] for o in d["objects"])


def test_catalog_sheet(tmp_path):
    out = tmp_path / "sheet.png"
    assert main(["catalog", "--split", "open_world", "--sheet", str(out)]) == 0
    assert out.stat().st_size > 1000


def test_run_expert_writes_video_and_first_frame(tmp_path, capsys):
    video = tmp_path / "run.gif"
    assert main(["run", "knock red soda can over", "--policy", "expert", "--seed", "1", "--video", str(video), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["success"] and res["skill"] == "knock_over" and res["ending"] == "success"
    assert video.stat().st_size > 10_000 and (tmp_path / "run.png").exists()


def test_run_with_the_shipped_policy_and_detector(tmp_path, capsys):
    """The README's main job: shipped MOO policy + shipped miniowl detector, one seed, a video."""
    video = tmp_path / "run.mp4"
    code = main(["run", "pick purple eggplant", "--seed", "0", "--video", str(video), "--json"])
    res = json.loads(capsys.readouterr().out)
    assert code == (0 if res["success"] else 1)
    from openmoo.episode import policy_detector

    assert res["policy"] == "moo" and res["detector"] == policy_detector("moo") and res["steps"] > 0
    assert res["detections"]["purple eggplant"] is not None
    assert video.stat().st_size > 10_000 and (tmp_path / "run.png").exists()


def test_run_bad_input_is_a_clear_error(capsys):
    assert main(["run", "juggle the banana"]) == 2
    assert "matches none of the templates" in capsys.readouterr().err
    assert main(["run", "pick purple egplant"]) == 2
    assert "closest: purple eggplant" in capsys.readouterr().err


def test_bench_expert_tiny(capsys):
    assert main(["bench-expert", "--episodes", "1", "--skills", "pick", "--splits", "train", "--speed-steps", "20", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["success"]["pick/train"]["episodes"] == 1
    assert rep["speed"]["steps_per_s_rgb_seg"] > 0


def test_bench_expert_with_noise_says_so_and_refuses_a_negative_one(capsys):
    args = ["bench-expert", "--episodes", "1", "--skills", "pick", "--splits", "train", "--speed-steps", "5"]
    assert main(args + ["--noise", "0.01", "--noise-near", "0.003"]) == 0
    assert "0.01 m away from objects, 0.003 m near them" in capsys.readouterr().out
    assert main(args + ["--noise-near", "-0.1"]) == 2
    assert "--noise-near" in capsys.readouterr().err
    assert main(args + ["--descent-slope", "1.5"]) == 0
    assert "descent slope: 1.5" in capsys.readouterr().out
    assert main(args + ["--descent-slope", "0"]) == 2
    assert "--descent-slope" in capsys.readouterr().err
    assert main(args + ["--upright-yaw", "up"]) == 2
    assert "--upright-yaw is one of nearest, top" in capsys.readouterr().err
    assert main(args + ["--false-close", "1"]) == 0
    assert "premature closes: in a share 1.0 of episodes" in capsys.readouterr().out
    assert main(args + ["--false-close", "-0.5"]) == 2
    assert "--false-close is a share of episodes, in [0, 1]" in capsys.readouterr().err


def test_detect_draws_boxes(tmp_path, capsys):
    import numpy as np
    from PIL import Image

    from openmoo.sim import TabletopEnv

    env = TabletopEnv(skill="pick")
    obs, info = env.reset(seed=2, options={"objects": ["red soda can"]})
    Image.fromarray(obs["rgb"]).save(tmp_path / "f.png")
    assert main(["detect", str(tmp_path / "f.png"), "red soda can", "--out", str(tmp_path / "b.png")]) == 0
    out = capsys.readouterr().out
    assert "'red soda can': box" in out and (tmp_path / "b.png").exists()
    box = [float(v) for v in out.split("box (")[1].split(")")[0].split(",")]
    cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
    assert obs["seg"][int(cy), int(cx)] == 0  # on the can
    assert np.asarray(Image.open(tmp_path / "b.png")).shape[0] == 384
