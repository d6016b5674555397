import json
import time
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from openmoo.catalog import load_catalog
from openmoo.detect import DetectorError, ImageQuery, OracleDetector, first_frame_boxes, make_detector
from openmoo.detect.heldout import COLOUR_SYNONYMS, HELDOUT_OBJECTS, HELDOUT_PARAPHRASE, NOUN_SYNONYMS
from openmoo.mask import ObjectNotFound, displace_box, render_box_mask, render_gaussian_mask, render_mask, render_segmentation_mask


def _check_contract(results, n_queries, w, h):
    assert [r.query for r in results] == list(range(n_queries))
    for r in results:
        scores = [d.score for d in r.detections]
        assert scores == sorted(scores, reverse=True)
        assert r.found == bool(r.detections)
        for d in r.detections:
            x0, y0, x1, y1 = d.box_xyxy
            assert 0 <= x0 <= x1 <= w and 0 <= y0 <= y1 <= h


# ------------------------------------------------------------------ masks
def test_dot_mask_values_and_positions():
    m = render_mask([(10, 20, 30, 40), (100, 100, 110, 120)], size=128, image_size=128)
    assert m[30, 20] == 1.0 and m[110, 105] == 0.5 and m.sum() == 1.5 and m.dtype == np.float32
    half = render_mask([(10, 20, 30, 40)], size=64, image_size=128)
    assert half[15, 10] == 1.0


def test_mask_refuses_a_missing_object():
    with pytest.raises(ObjectNotFound, match="blue bowl"):
        render_mask([(0, 0, 4, 4), None], names=["red can", "blue bowl"])


def test_alternative_masks():
    b = [(10, 10, 20, 30)]
    assert render_box_mask(b).sum() == 10 * 20
    g = render_gaussian_mask(b, sigma=2)
    assert g.max() == pytest.approx(1.0, abs=0.05) and np.unravel_index(g.argmax(), g.shape) == (20, 15)
    seg = np.full((128, 128), -1)
    seg[5:9, 5:9] = 0
    assert render_segmentation_mask(seg, [0]).sum() == 16
    rng = np.random.default_rng(0)
    hit = seg == 0
    x, y, _, _ = displace_box((5, 5, 9, 9), hit, "on_object", rng)
    assert hit[int(y), int(x)]
    for mode, lo, hi in (("near", 2, 17), ("far", 17, 40)):
        x, y, _, _ = displace_box((5, 5, 9, 9), hit, mode, rng)
        assert lo <= np.hypot(x - 7, y - 7) <= hi


# ------------------------------------------------------------------ oracle
def test_oracle_contract_and_not_found():
    seg = np.full((64, 64), -1)
    seg[10:20, 30:40] = 0
    seg[40:50, 5:15] = 1
    det = OracleDetector(seg, {0: ["red soda can", "red can of soda"], 1: ["blue bowl"], 2: ["hidden thing"]})
    img = np.zeros((64, 64, 3), np.uint8)
    res = det.detect(img, ["An image of a red can of soda", "blue bowl", "hidden thing", "purple eggplant"])
    _check_contract(res, 4, 64, 64)
    assert res[0].best.box_xyxy == (30, 10, 40, 20) and res[1].best.centre == (10, 45)
    assert not res[2].found and not res[3].found
    assert first_frame_boxes("oracle", img, ["a", "b"], seg=seg)[1] == (5.0, 40.0, 15.0, 50.0)


def test_bad_inputs():
    det = OracleDetector(np.zeros((8, 8)), {0: ["x"]})
    with pytest.raises(DetectorError, match="uint8"):
        det.detect(np.zeros((8, 8, 3), np.float32), ["x"])
    with pytest.raises(DetectorError, match=r"\(H, W, 3\)"):
        det.detect(np.zeros((8, 8), np.uint8), ["x"])
    with pytest.raises(DetectorError, match="empty"):
        det.detect(np.zeros((8, 8, 3), np.uint8), ["  "])
    with pytest.raises(DetectorError, match="longer than"):
        det.detect(np.zeros((8, 8, 3), np.uint8), ["x" * 500])
    with pytest.raises(DetectorError, match="a list"):
        det.detect(np.zeros((8, 8, 3), np.uint8), "x")
    with pytest.raises(DetectorError, match="unknown detector 'yolo'"):
        make_detector("yolo")


# ------------------------------------------------------------------ OWL-ViT (tiny random config, offline tokenizer)
@pytest.fixture(scope="module")
def tiny_owl(tmp_path_factory):
    import torch
    from transformers import CLIPTokenizer, OwlViTConfig, OwlViTForObjectDetection, OwlViTProcessor

    # A character-level byte-BPE vocabulary (no merges), built here: no download needed.
    printable = [b for b in range(256) if chr(b).isprintable() and not chr(b).isspace()]
    chars = [chr(b) for b in printable] + [chr(256 + k) for k in range(256 - len(printable))]
    vocab = {c: i for i, c in enumerate(chars + [c + "</w>" for c in chars] + ["<|startoftext|>", "<|endoftext|>"])}
    tok = CLIPTokenizer(vocab=vocab, merges=[], pad_token="!", model_max_length=16)
    from transformers import OwlViTImageProcessor

    proc = OwlViTProcessor(OwlViTImageProcessor(size={"height": 64, "width": 64}, crop_size={"height": 64, "width": 64}), tok)
    cfg = OwlViTConfig(
        text_config=dict(vocab_size=len(vocab), hidden_size=32, intermediate_size=37, num_hidden_layers=2, num_attention_heads=2,
                         max_position_embeddings=16, bos_token_id=vocab["<|startoftext|>"], eos_token_id=vocab["<|endoftext|>"],
                         pad_token_id=vocab["!"]),
        vision_config=dict(hidden_size=32, intermediate_size=37, num_hidden_layers=2, num_attention_heads=2, image_size=64, patch_size=16),
        projection_dim=32,
    )
    torch.manual_seed(0)
    from openmoo.detect.owlvit import OwlViTDetector

    return OwlViTDetector(model_obj=OwlViTForObjectDetection(cfg), processor=proc, threshold=0.0, bf16=False)


def test_owlvit_text_and_image_queries(tiny_owl):
    img = np.random.default_rng(0).integers(0, 256, (96, 80, 3), dtype=np.uint8)
    res = tiny_owl.detect(img, ["An image of a red soda can", ImageQuery(img[10:40, 10:40]), "blue bowl"])
    _check_contract(res, 3, 80, 96)
    assert res[0].found and res[1].found and res[2].found  # threshold 0: random weights still rank boxes


def test_owlvit_offline_without_weights_fails_fast_and_says_how():
    from openmoo.detect.owlvit import OwlViTDetector

    t = time.time()
    with pytest.raises(DetectorError, match="not available here.*huggingface-cli download"):
        OwlViTDetector("google/owlvit-base-patch32-not-cached")
    assert time.time() - t < 10


# ------------------------------------------------------------------ miniowl (the shipped weights)
def test_heldout_vocabulary_never_appears_in_training_descriptions():
    from openmoo.detect.training.train import training_descriptions

    texts, index = training_descriptions(load_catalog())
    words = {w for d in texts for w in d.split()}
    assert len(words) > 100  # the catalog's words plus the training phrasings
    for syns in COLOUR_SYNONYMS.values():
        assert not set(syns) & words
    for syn in NOUN_SYNONYMS.values():
        assert not set(syn.split()) <= words
    assert len(HELDOUT_OBJECTS) >= 10 and all(load_catalog().get(o) for o in HELDOUT_OBJECTS)
    assert not set(HELDOUT_OBJECTS) & set(index)
    paraphrases = {o.descriptions[HELDOUT_PARAPHRASE] for o in load_catalog()}
    assert not paraphrases & set(texts)


def test_text_noise_keeps_unit_vectors_near_the_phrase():
    import torch

    from openmoo.detect.training.train import noisy_text

    emb = torch.nn.functional.normalize(torch.randn(64, 384), dim=-1)
    assert torch.equal(noisy_text(emb, 0.0), emb)
    out = noisy_text(emb, 0.5, torch.Generator().manual_seed(0))
    cos = (out * emb).sum(-1)
    assert torch.allclose(out.norm(dim=-1), torch.ones(64), atol=1e-5)
    assert 0.85 < cos.mean() < 0.93 and cos.min() < 0.999


def test_hard_distractors_share_colour_or_category():
    from openmoo.detect.training.scenes import hard_distractors

    cat = load_catalog()
    target = cat.get("red soda can")
    colour, category = hard_distractors(target, list(cat), np.random.default_rng(0))
    assert colour.color == "red" and colour.category != "soda_can"
    assert category.category == "soda_can" and category.id != target.id


def test_miniowl_shipped_weights_find_objects_in_rendered_scenes():
    from openmoo.detect.training.scenes import render_scene
    from openmoo.instruction import detector_prompt

    det = make_detector("miniowl")
    cat = load_catalog()
    rng = np.random.default_rng(123)
    hits = 0
    targets = ["red soda can", "yellow banana", "purple eggplant", "blue plastic bowl", "green tennis ball", "white mug"]
    for name in targets:
        rgb, seg, scene = render_scene(list(cat), rng, first=cat.get(name), n_range=(3, 4))
        res = det.detect(rgb, [detector_prompt(name), detector_prompt("pink teddy bear")])
        _check_contract(res, 2, 128, 128)
        if res[0].found:
            x, y = res[0].best.centre
            hits += int(seg[int(y), int(x)] == 0)
    assert hits >= len(targets) - 1, hits


def test_miniowl_weights_folder_errors(tmp_path):
    from openmoo.detect.miniowl import MiniOwlDetector

    with pytest.raises(DetectorError, match="missing config.json, model.safetensors"):
        MiniOwlDetector.load(tmp_path)


def test_detection_caches_are_keyed_by_the_weights_not_only_the_trainer_version(tmp_path):
    """Two runs of one trainer version write the same config version: their cached detections must not mix."""
    import shutil

    from safetensors.torch import load_file, save_file

    from openmoo.detect import detector_tag
    from openmoo.detect.miniowl import SHIPPED, MiniOwlDetector

    shipped = Path(str(resources.files("openmoo.detect").joinpath(SHIPPED)))
    a, b = tmp_path / "a", tmp_path / "b"
    shutil.copytree(shipped, a)
    shutil.copytree(shipped, b)
    state = load_file(str(b / "model.safetensors"))
    first = next(iter(state))
    state[first] = state[first] + 1e-3
    save_file(state, str(b / "model.safetensors"))
    tag_a, tag_b = detector_tag(MiniOwlDetector.load(a)), detector_tag(MiniOwlDetector.load(b))
    assert tag_a == detector_tag(MiniOwlDetector.load(shipped))  # the same weights: the same cache
    assert tag_a != tag_b and tag_a.startswith("miniowl-") and tag_b.startswith("miniowl-")
    assert detector_tag(MiniOwlDetector.load(a, threshold=1.0)) != tag_a  # another threshold finds other objects
    cfg = json.loads((a / "config.json").read_text())
    (a / "config.json").write_text(json.dumps({**cfg, "text_templates": ["{}", "a photo of a {}"]}))
    assert detector_tag(MiniOwlDetector.load(a)) != tag_a


def test_miniowl_text_templates_are_a_prompt_ensemble(tmp_path):
    import shutil

    import torch

    from openmoo.detect.miniowl import SHIPPED, MiniOwlDetector
    from openmoo.text import TextEncoder

    shipped = Path(str(resources.files("openmoo.detect").joinpath(SHIPPED)))
    shutil.copytree(shipped, tmp_path / "w")
    cfg = json.loads((tmp_path / "w" / "config.json").read_text())
    templates = ["{}", "a photo of a {}"]
    (tmp_path / "w" / "config.json").write_text(json.dumps({**cfg, "text_templates": templates}))
    det = MiniOwlDetector.load(tmp_path / "w")
    got = det._query_vectors(128, ["An image of a red soda can"])[0]
    emb = det.model.embed_text(torch.from_numpy(TextEncoder.shared().embed([t.format("red soda can") for t in templates])))
    want = torch.nn.functional.normalize(emb.mean(0), dim=-1)
    assert torch.allclose(got, want, atol=1e-6) and not torch.allclose(got, emb[0], atol=1e-3)
    plain = MiniOwlDetector.load(shipped)._query_vectors(128, ["red soda can"])[0]
    assert torch.equal(plain, MiniOwlDetector.load(shipped).model.embed_text(torch.from_numpy(TextEncoder.shared().embed(["red soda can"])))[0])
    (tmp_path / "w" / "config.json").write_text(json.dumps({**cfg, "text_templates": ["a photo of a"]}))
    with pytest.raises(DetectorError, match="text_templates"):
        MiniOwlDetector.load(tmp_path / "w")


def test_threshold_sweep_trades_hits_for_rejection_monotonically():
    from openmoo.detect.miniowl import MiniOwlDetector
    from openmoo.detect.training.bench import threshold_sweep

    det = MiniOwlDetector.load()
    before = det.threshold
    rows = threshold_sweep(det, [-3.0, 0.0, 3.0], scenes=4, progress=False)
    assert det.threshold == before  # restored
    assert [r["threshold"] for r in rows] == [-3.0, 0.0, 3.0]
    rej = [r["absent_rejected"] for r in rows]
    hits = [r["description"] for r in rows]
    assert rej == sorted(rej) and hits == sorted(hits, reverse=True)


def test_train_detector_smoke_run_with_lying_scenes(tmp_path):
    from openmoo.cli import main
    from openmoo.detect.miniowl import MiniOwlDetector

    out = tmp_path / "owl"
    assert main(["train-detector", "--steps", "2", "--batch", "2", "--render-workers", "0", "--scene-skills", "pick,place_upright",
                 "--out", str(out)]) == 0
    det = MiniOwlDetector.load(out)
    assert len(det.detect(np.zeros((128, 128, 3), np.uint8), ["An image of a red soda can"])) == 1


def test_bench_detector_compares_a_weights_folder_with_the_shipped_one(tmp_path, capsys):
    import json

    from openmoo.cli import main

    out = tmp_path / "owl"
    assert main(["train-detector", "--steps", "1", "--batch", "2", "--render-workers", "0", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["bench-detector", "--scenes", "2", "--detectors", f"miniowl,{out}", "--no-owlvit-timing", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert set(rep["results"]) == {"miniowl", str(out), "oracle"}
    for name in ("miniowl", str(out)):
        assert rep["results"][name]["description"]["total"] >= 1 and rep["results"][name]["lying_object"]["total"] >= 1


def test_train_detector_resumes_where_it_stopped_and_refuses_another_recipe(tmp_path, capsys):
    import json

    import torch

    from openmoo.cli import main

    out = tmp_path / "owl"
    base = ["train-detector", "--batch", "2", "--render-workers", "0", "--out", str(out)]
    assert main(base + ["--steps", "2"]) == 0
    first = torch.load(out / "train_state.pt", weights_only=False)
    assert first["step"] == 2
    assert main(base + ["--steps", "3"]) == 2  # the folder holds a run: continue it, or another --out
    assert "--resume" in capsys.readouterr().err
    assert main(base + ["--steps", "3", "--resume"]) == 0
    st = torch.load(out / "train_state.pt", weights_only=False)
    cfg = json.loads((out / "config.json").read_text())
    assert st["step"] == cfg["train"]["steps"] == 3 and st["images"] == 6 and st["seconds"] > first["seconds"]
    assert cfg["train"]["finished"] is True and cfg["train"]["budget"] == "3 steps"
    assert any(not torch.equal(v, first["model"][k]) for k, v in st["model"].items())  # the third step trained on
    assert st["optimizer"]["state"] and len(open(out / "metrics.csv").readline().split(",")) == 9
    # a run killed after its last save logged rows past it: the resume trains those steps again, and logs them once
    base_save = ["train-detector", "--batch", "2", "--render-workers", "0", "--save-every", "2", "--out", str(tmp_path / "log")]
    assert main(base_save + ["--steps", "20"]) == 0
    st = torch.load(tmp_path / "log" / "train_state.pt", weights_only=False)
    st["step"] = 2  # as if killed after logging step 20 with the last state saved at step 2
    torch.save(st, tmp_path / "log" / "train_state.pt")
    assert main(base_save + ["--steps", "40", "--resume"]) == 0
    steps = [int(line.split(",")[0]) for line in open(tmp_path / "log" / "metrics.csv").readlines()[1:]]
    assert steps == [20, 40]
    assert main(base + ["--steps", "4", "--resume", "--hard-share", "0.1"]) == 2
    err = capsys.readouterr().err
    assert "another recipe" in err and "--hard-share 0.5 -> 0.1" in err
    assert main(["train-detector", "--steps", "1", "--resume", "--out", str(tmp_path / "none")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_train_detector_init_starts_from_given_weights_and_resume_keeps_them(tmp_path, capsys):
    """--init fine-tunes: with no budget spent, the run's weights are exactly the ones it started from;
    the init is part of the recipe a --resume must share; a missing folder is named."""
    import json

    import torch
    from safetensors.torch import load_file

    from openmoo.cli import main
    from openmoo.detect.miniowl import MiniOwlDetector

    out = tmp_path / "owl"
    base = ["train-detector", "--batch", "2", "--render-workers", "0", "--out", str(out)]
    assert main(base + ["--minutes", "0", "--init", "miniowl"]) == 0
    shipped = MiniOwlDetector.load().model.state_dict()
    got = load_file(str(out / "model.safetensors"))
    assert set(got) == set(shipped) and all(torch.equal(got[k], shipped[k]) for k in shipped)
    assert json.loads((out / "config.json").read_text())["train"]["init"] == "miniowl"
    assert main(base + ["--steps", "1", "--resume"]) == 2  # the recipe started from the shipped weights
    assert "--init 'miniowl' -> None" in capsys.readouterr().err
    assert main(base + ["--steps", "1", "--resume", "--init", "miniowl"]) == 0
    assert main(["train-detector", "--steps", "1", "--init", str(tmp_path / "none"), "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert "--init" in err and "none" in err
    v2 = tmp_path / "v2"  # version 2 by name, kept beside the shipped weights
    assert main(["train-detector", "--batch", "2", "--render-workers", "0", "--minutes", "0", "--init", "miniowl-v2", "--out", str(v2)]) == 0
    assert json.loads((v2 / "config.json").read_text())["train"]["init"] == "miniowl-v2"
    want = make_detector("miniowl-v2").model.state_dict()
    got = load_file(str(v2 / "model.safetensors"))
    assert all(torch.equal(got[k], want[k]) for k in want)


def test_an_unfinished_detector_run_leaves_loadable_weights_marked_unfinished(tmp_path):
    import argparse
    import json

    from openmoo.detect.miniowl import MiniOwl, MiniOwlDetector
    from openmoo.detect.training.train import _write_weights, add_arguments

    p = argparse.ArgumentParser()
    add_arguments(p)
    args = p.parse_args(["--minutes", "180", "--out", str(tmp_path)])
    _write_weights(tmp_path, args, MiniOwl(), step=400, images=12800, seconds=600.0, finished=False)
    cfg = json.loads((tmp_path / "config.json").read_text())
    assert cfg["train"]["finished"] is False and cfg["train"]["steps"] == 400 and cfg["train"]["budget"] == "180 min"
    det = MiniOwlDetector.load(tmp_path)  # a run still training can be benchmarked at its last save
    assert len(det.detect(np.zeros((128, 128, 3), np.uint8), ["An image of a red soda can"])) == 1


def test_bf16_autocast_defaults_to_what_the_cpu_does_natively(monkeypatch):
    """Emulated bf16 is about 90x slower than fp32 on a CPU without bf16 instructions: the detector
    uses it only where it is native (OPENMOO_BF16 overrides the CPU's flags)."""
    from openmoo import hardware
    from openmoo.detect.miniowl import MiniOwlDetector

    try:
        for value, expected in (("0", False), ("1", True)):
            monkeypatch.setenv("OPENMOO_BF16", value)
            hardware.fast_bf16.cache_clear()
            assert hardware.fast_bf16() is expected
            assert MiniOwlDetector.load().bf16 is expected
        assert MiniOwlDetector.load(threshold=None).bf16 is True and MiniOwlDetector(MiniOwlDetector.load().model, {}, bf16=False).bf16 is False
    finally:
        monkeypatch.delenv("OPENMOO_BF16")
        hardware.fast_bf16.cache_clear()


def test_folding_batchnorm_into_the_convolutions_keeps_the_shipped_detector_s_outputs():
    """Inference runs a copy with each BatchNorm folded into its convolution: the same patch
    embeddings, boxes and logits as the network as trained (fp32), and no BatchNorm left in it."""
    import torch

    from openmoo.detect.miniowl import MiniOwlDetector, fold_batchnorm

    det = MiniOwlDetector.load()
    folded = fold_batchnorm(det.model)
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in folded.modules())
    assert any(isinstance(m, torch.nn.BatchNorm2d) for m in det.model.modules())  # the loaded network is left as it was
    rgb = torch.from_numpy(np.random.default_rng(0).integers(0, 256, (2, 3, 128, 128))).float()
    with torch.no_grad():
        a, b = det.model.image_features(rgb), folded.image_features(rgb)
    for key in ("emb", "box", "shift", "scale"):
        assert torch.allclose(a[key], b[key], atol=1e-4), key
    q = det.model.embed_text(torch.randn(3, 384))[None].expand(2, -1, -1)
    assert torch.allclose(det.model.logits(a, q), folded.logits(b, q), atol=1e-3)
