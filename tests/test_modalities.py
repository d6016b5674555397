"""The paper's other ways to say which object: exemplar crops (image queries) and clicks, through
PolicyAgent's one grounding path, `moo run --image-query/--click` and `moo eval --modality`."""

import json
from types import SimpleNamespace

import numpy as np
import pytest
from PIL import Image

from openmoo.cli import main
from openmoo.detect import DetectorError, ImageQuery
from openmoo.episode import Click, ExemplarQueries, PolicyAgent, click_queries, fixed_queries, ground, run_episode
from openmoo.mask import box_centre
from openmoo.policy import make_policy, preset, save_policy
from openmoo.sim import TabletopEnv


@pytest.fixture(scope="module")
def tiny_ckpt(tmp_path_factory):
    """An untrained moo-tiny checkpoint: it reads image + mask + verb, so every episode goes through
    the grounding; training it would change nothing these tests look at."""
    folder = tmp_path_factory.mktemp("modalities") / "tiny"
    save_policy(make_policy(preset("moo-tiny", "moo", history=2)), folder)
    return folder


class MaskSpy:
    """The smallest mask-reading policy: keeps the mask it is given and terminates at once."""

    uses_mask = True

    def __init__(self):
        self.config = SimpleNamespace(kind="spy", image_size=128)
        self.masks = []

    def reset(self, instruction, mask):
        self.masks.append(mask)

    def act(self, obs):
        return np.zeros(7, np.float32), True


def _dots(mask) -> dict:
    return {(int(r), int(c)): float(mask[r, c]) for r, c in zip(*np.nonzero(mask))}


# ------------------------------------------------------------------ image queries
def test_an_exemplar_from_another_scene_finds_the_object_with_the_shipped_miniowl(tmp_path, monkeypatch):
    env = TabletopEnv(skill="pick", split="train")
    obs, _ = env.reset(seed=0)
    (query,) = ExemplarQueries(tmp_path)(env, obs)
    own = ExemplarQueries().crop(obs["rgb"], obs["seg"], 0)
    assert query.name == f"exemplar of {env.episode.instruction.objects[0]}"
    assert query.image.shape != own.shape or not np.array_equal(query.image, own)  # another scene's picture, not this frame's
    (box,) = ground("miniowl", obs["rgb"], [query])
    assert box is not None
    cx, cy = box_centre(box)
    assert obs["seg"][int(cy), int(cx)] == 0  # the dot lands on the instruction's object
    # the crop is kept as a PNG and read back (by another worker, on resume) instead of rendering a scene again
    assert len(list(tmp_path.glob("pick-train-*.png"))) == 1
    monkeypatch.setattr(ExemplarQueries, "_render", lambda *a: pytest.fail("rendered although cached"))
    np.testing.assert_array_equal(ExemplarQueries(tmp_path)(env, obs)[0].image, query.image)


def test_image_queries_need_a_learned_detector_and_clicks_are_not_mixed_with_detections():
    rgb = np.zeros((128, 128, 3), np.uint8)
    seg = np.full((128, 128), -1, np.int32)
    with pytest.raises(DetectorError, match="oracle resolves text queries only"):
        ground("oracle", rgb, [ImageQuery(np.zeros((8, 8, 3), np.uint8))], seg=seg)
    with pytest.raises(ValueError, match="clicks name every object of an episode or none"):
        ground("miniowl", rgb, [Click(3, 4), "blue plastic bowl"])


# ------------------------------------------------------------------ clicks
def test_clicks_are_the_masks_dots_without_a_detector(blind_detector):
    spy = MaskSpy()
    agent = PolicyAgent(spy, detector=blind_detector, queries=fixed_queries([Click(40.7, 52.2), Click(90, 20)]))
    r = run_episode(TabletopEnv(skill="move_near", segmentation=False), agent, seed=1)
    assert not r.not_found and r.grounding.modality == "click"  # the detector that finds nothing was never asked
    assert r.grounding.boxes == [(40.7, 52.2, 40.7, 52.2), (90, 20, 90, 20)]
    assert _dots(spy.masks[0]) == {(52, 40): 1.0, (20, 90): 0.5}


def test_clicking_the_ground_truth_box_centres_gives_the_oracles_mask():
    env = TabletopEnv(skill="move_near")
    spy = MaskSpy()
    run_episode(env, PolicyAgent(spy, detector="oracle"), seed=3)
    clicked = run_episode(env, PolicyAgent(spy, queries=click_queries), seed=3)
    assert len(_dots(spy.masks[1])) == 2 and _dots(spy.masks[1]) == _dots(spy.masks[0])
    assert clicked.grounding.queries[0].startswith(f"{clicked.grounding.names[0]} (click at ")


# ------------------------------------------------------------------ `moo run`
def test_moo_run_refuses_bad_image_queries_and_clicks_naming_the_flag(tmp_path, tiny_ckpt, moo):
    notes, dot = tmp_path / "notes.txt", tmp_path / "dot.png"
    notes.write_text("not a picture")
    Image.new("RGB", (2, 2)).save(dot)
    run = ["run", "pick red soda can", "--policy", str(tiny_ckpt)]
    cases = [
        (["--image-query", str(tmp_path / "missing.png")], f"argument --image-query: '{tmp_path / 'missing.png'}': no such file"),
        (["--image-query", str(notes)], f"argument --image-query: '{notes}' is not an image PIL can read"),
        (["--image-query", str(dot)], f"argument --image-query: '{dot}' is 2 x 2 pixels"),
        (["--click", "40"], "argument --click: expected a pixel X,Y"),
        (["--click=-1,5"], "argument --click: expected a pixel X,Y"),
        (["--click", "128,5"], "--click 128,5 is outside the 128 x 128 first frame"),
        (["--click", "4,5", "--click", "6,7"], "names 1 object(s) (red soda can); give --click once for each"),
        (["--click", "4,5", "--image-query", str(tmp_path / "exq.png")], "not both"),
        (["--click", "4,5", "--detector", "none"], "--detector none is the no-mask control"),
    ]
    Image.new("RGB", (12, 10), (200, 30, 30)).save(tmp_path / "exq.png")
    for extra, message in cases:
        code, err = moo(run + extra)
        assert code == 2 and message in err, (extra, err)
    code, err = moo(["run", "pick red soda can", "--policy", "expert", "--click", "4,5"])
    assert code == 2 and "the expert reads privileged state, not a mask" in err, err


def test_moo_run_with_an_image_query_and_with_a_click(tmp_path, capsys, tiny_ckpt):
    env = TabletopEnv(skill="pick", split="train")
    obs, _ = env.reset(seed=0, options={"objects": ["blue_lego_brick"]})
    crop = tmp_path / "brick.png"
    Image.fromarray(ExemplarQueries().crop(obs["rgb"], obs["seg"], 0)).save(crop)
    run = ["run", "pick blue lego brick", "--policy", str(tiny_ckpt), "--seed", "5", "--json"]
    main([*run, "--image-query", str(crop)])
    res = json.loads(capsys.readouterr().out)
    assert res["modality"] == "image" and res["queries"] == ["blue lego brick (image query brick.png)"]
    assert res["detector"] == "miniowl" and list(res["detections"]) == ["blue lego brick"]
    main([*run, "--click", "64,80"])
    res = json.loads(capsys.readouterr().out)
    assert res["modality"] == "click" and res["clicks"] == {"blue lego brick": [64.0, 80.0]} and "detections" not in res
    assert not res["not_found"] and res["steps"] >= 1


# ------------------------------------------------------------------ `moo eval --modality`
@pytest.mark.parametrize("modality", ["image", "click"])
def test_moo_eval_records_the_modality_and_refuses_to_resume_with_another(tmp_path, capsys, tiny_ckpt, modality, moo):
    out = tmp_path / "ev"
    args = ["eval", "--policy", str(tiny_ckpt), "--skills", "pick", "--splits", "seen", "--episodes", "1", "--videos", "0",
            "--out", str(out), "--modality", modality]
    assert main(args) == 0
    folder = out / "tiny"
    assert json.loads((folder / "eval.json").read_text())["modality"] == modality
    assert json.loads((folder / "results.json").read_text())["settings"]["modality"] == modality
    assert f"modality `{modality}`" in (folder / "results.md").read_text().splitlines()[0]
    (rec,) = [json.loads(x) for x in (folder / "episodes.jsonl").read_text().splitlines()]
    assert rec["queries"][0].startswith(f"{rec['instruction'][len('pick '):]} ({'image query exemplar of' if modality == 'image' else 'click at'} ")
    assert (len(list((folder / "exemplars").glob("*.png"))) == 1) == (modality == "image")
    capsys.readouterr()
    other = "click" if modality == "image" else "text"
    code, err = moo(args[:-1] + [other])
    assert code == 2 and f"modality {modality!r} now {other!r}" in err, err


def test_moo_eval_modality_needs_a_policy_that_reads_a_mask(tmp_path, moo):
    code, err = moo(["eval", "--policy", "expert", "--modality", "click", "--out", str(tmp_path / "ev")])
    assert code == 2 and "modality click names the objects through the mask; expert" in err, err
    code, err = moo(["eval", "--policy", "expert", "--modality", "voice", "--out", str(tmp_path / "ev")])
    assert code == 2 and "argument --modality: invalid choice: 'voice'" in err, err
    assert not (tmp_path / "ev").exists()
