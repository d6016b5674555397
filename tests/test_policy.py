import dataclasses
import json

import numpy as np
import pytest
import torch

from openmoo.policy import POLICY_CLASSES, CheckpointError, PolicyConfig, load_policy, make_policy, preset, save_policy
from openmoo.policy.blocks import TransformerSpec
from openmoo.policy.tokenizer import ActionTokenizer

KINDS = list(POLICY_CLASSES)  # every registered policy kind
LANG = np.random.default_rng(0).normal(size=384).astype(np.float32)


def tiny(kind="moo", image=32, history=3, **kw):
    return PolicyConfig(kind=kind, image_size=image, history=history, width=0.25, depth=0.2, stages=3, vision_channels=32,
                        tokens=4, transformer=TransformerSpec(width=32, layers=1, heads=2), **kw)


def batch(cfg, b=2, seed=0):
    g = torch.Generator().manual_seed(seed)
    t, s = cfg.history, cfg.image_size
    mask = torch.zeros(b, s, s)
    mask[:, s // 3, s // 2] = 1.0
    return {
        "rgb": torch.randint(0, 256, (b, t, s, s, 3), generator=g, dtype=torch.uint8),
        "mask": mask,
        "lang": torch.randn(b, 384, generator=g),
        "proprio": torch.randn(b, t, 8, generator=g),
        "action": torch.randint(0, 256, (b, t, 7), generator=g),
        "terminate": torch.randint(0, 2, (b, t), generator=g),
        "valid": torch.ones(b, t, dtype=torch.bool),
    }


def test_tokenizer_round_trip_is_exact():
    tok = ActionTokenizer()
    tokens = np.random.default_rng(0).integers(0, 256, (1000, 7))
    np.testing.assert_array_equal(tok.encode(tok.decode(tokens)), tokens)
    a = np.random.default_rng(1).uniform(tok.low, tok.high, (1000, 7))
    assert np.all(np.abs(tok.decode(tok.encode(a)) - a) <= tok.step / 2 + 1e-7)
    np.testing.assert_array_equal(tok.decode(tok.encode(tok.low)), tok.low.astype(np.float32))
    np.testing.assert_array_equal(tok.encode([0, 0, 0, 0, 0, 0, 1.0])[-1], 255)
    with pytest.raises(ValueError):
        tok.decode(np.full(7, 256))


@pytest.mark.parametrize("kind", KINDS)
def test_shapes_and_loss_for_every_policy(kind):
    cfg = tiny(kind)
    p = make_policy(cfg)
    b = batch(cfg)
    if not p.uses_mask:
        b.pop("mask")
    out = p(b)
    assert out["loss"].ndim == 0 and torch.isfinite(out["loss"])
    out["loss"].backward()
    assert all(q.grad is not None for q in p.head.parameters())
    tok = p.encode(b["rgb"][:, 0], b.get("mask"), b["lang"], b["proprio"][:, 0])
    assert tok.shape == (2, p.frame_tokens, 32)
    assert p.frame_tokens == cfg.tokens + 1 + (2 if kind == "moo" else 0)  # + proprio, + one token per mask dot (MOO)
    a_logits, t_logits = p.logits(tok[:, None].expand(2, cfg.history, -1, -1), p.memory(b.get("mask"), b["lang"]))
    assert a_logits.shape == (2, cfg.history, 1, 7, 256) and t_logits.shape == (2, cfg.history, 2)


def _chunk_batch(cfg, b=2, seed=0):
    out = batch(cfg, b, seed)
    g = torch.Generator().manual_seed(seed + 1)
    out["action"] = torch.randint(0, 256, (b, cfg.history, cfg.chunk, 7), generator=g)
    out["action_valid"] = torch.ones(b, cfg.history, cfg.chunk, dtype=torch.bool)
    out["action_valid"][0, :, 2:] = False  # the first window ends two steps after its last frame
    return out


def test_chunked_loss_trains_every_step_of_the_chunk_and_ignores_steps_past_the_end():
    cfg = tiny("moo", chunk=4)
    p = make_policy(cfg)
    b = _chunk_batch(cfg)
    a_logits, _ = p.window_logits(b)
    assert a_logits.shape == (2, cfg.history, 4, 7, 256)
    loss = p(b, label_sigma=2.0)["loss"]
    changed = {**b, "action": b["action"].clone()}
    changed["action"][0, :, 2:] = (changed["action"][0, :, 2:] + 100) % 256  # labels past the end are padding
    assert torch.equal(loss, p(changed, label_sigma=2.0)["loss"])
    changed["action"][1, :, 3] = (changed["action"][1, :, 3] + 100) % 256  # a real label three steps ahead
    assert not torch.equal(loss, p(changed, label_sigma=2.0)["loss"])
    b1 = batch(cfg)  # one label per frame: only the chunk's first prediction is trained
    assert torch.isfinite(p(b1)["loss"])
    with pytest.raises(ValueError, match="chunks of 4 actions, this policy predicts 2"):
        make_policy(tiny("moo", chunk=2))(b)


def test_temporal_ensembling_weights_each_chunk_by_its_age():
    from openmoo.policy.base import TokenPolicy

    k = 3
    chunks = [np.full((k, 7), v, np.float32) + np.arange(k, dtype=np.float32)[:, None] for v in (0.0, 10.0, 20.0)]  # oldest first
    # the current step is row 2 of the oldest, row 1 of the middle, row 0 of the newest chunk
    rows = np.array([20.0, 11.0, 2.0])
    w = np.exp(-0.5 * np.arange(3))
    np.testing.assert_allclose(TokenPolicy.ensemble(chunks, 0.5), np.full(7, (rows * w).sum() / w.sum()), rtol=1e-6)
    np.testing.assert_array_equal(TokenPolicy.ensemble(chunks, float("inf")), chunks[-1][0])
    np.testing.assert_allclose(TokenPolicy.ensemble(chunks, 0.0), np.full(7, rows.mean()), rtol=1e-6)
    np.testing.assert_array_equal(TokenPolicy.ensemble(chunks[:1], 0.5), chunks[0][0])


def test_chunked_policy_acts_on_the_ensemble_and_resets_it_per_episode():
    cfg = tiny("moo", chunk=3)
    p, q = make_policy(cfg).eval(), make_policy(cfg).eval()
    q.load_state_dict(p.state_dict())
    obs = _episode(cfg, 4)
    firsts = []
    for _ in range(2):
        for pol in (p, q):
            pol.reset("pick red soda can", _mask(cfg, 10, 20), lang=LANG)
        for k, o in enumerate(obs):
            a, _ = p.act(o)
            b, _ = q.act_uncached(obs[: k + 1])
            np.testing.assert_array_equal(a, b)
            if k == 0:
                firsts.append(a)
        assert len(p._chunks) == 3
    np.testing.assert_array_equal(firsts[0], firsts[1])  # a new episode starts with no old chunks


@pytest.mark.parametrize("name,target", [("moo-2m", 2.37e6), ("moo-10m", 10.2e6), ("moo-111m", 111e6)])
def test_preset_sizes_match_the_paper(name, target):
    n = make_policy(name).num_parameters()
    assert abs(n - target) / target < 0.10, f"{name}: {n / 1e6:.2f}M"


def test_presets_are_data_for_every_kind():
    for kind in KINDS:
        assert preset("moo-cpu", kind).kind == kind
    with pytest.raises(ValueError, match="valid"):
        preset("moo-huge")
    with pytest.raises(ValueError, match="unknown policy kind 'act'; valid: moo, rt1, vima_like"):
        preset("moo-cpu", "act")
    with pytest.raises(ValueError, match="unknown policy kind"):
        make_policy(PolicyConfig(kind="act"))


def _episode(cfg, steps=5, seed=0):
    rng = np.random.default_rng(seed)
    return [{"rgb": rng.integers(0, 256, (cfg.image_size, cfg.image_size, 3), dtype=np.uint8),
             "proprio": rng.normal(size=8).astype(np.float32)} for _ in range(steps)]


TOKENS = {"gripper_token": True, "gripper_crop": 16, "proprio_bands": 2}  # every optional per-frame token


def _mask(cfg, r, c):
    m = np.zeros((cfg.image_size, cfg.image_size), np.float32)
    m[r, c] = 1.0
    return m


@pytest.mark.parametrize("extra", [{}, TOKENS], ids=["plain", "extra-tokens"])
@pytest.mark.parametrize("kind", KINDS)
def test_cached_and_uncached_inference_agree(kind, extra):
    cfg = tiny(kind, **extra)
    p = make_policy(cfg).eval()
    m = _mask(cfg, 10, 20) if p.uses_mask else None
    p.reset("pick red soda can", m, lang=LANG)
    obs = _episode(cfg, 5)
    for k, o in enumerate(obs):
        a, term = p.act(o)
        b, term2 = p.act_uncached(obs[: k + 1])
        np.testing.assert_array_equal(a, b)
        assert term == term2 and a.shape == (7,)


@pytest.mark.parametrize("extra", [{}, TOKENS], ids=["plain", "extra-tokens"])
@pytest.mark.parametrize("kind", KINDS)
def test_save_load_gives_identical_outputs(kind, extra, tmp_path):
    cfg = tiny(kind, **extra)
    p = make_policy(cfg).eval()
    save_policy(p, tmp_path / "ck", {"command": "test"})
    q = load_policy(tmp_path / "ck")
    b = batch(cfg)
    if not p.uses_mask:
        b.pop("mask")
    with torch.no_grad():
        assert torch.equal(p(b)["loss"], q(b)["loss"])
    assert json.loads((tmp_path / "ck" / "config.json").read_text())["command"] == "test"


def test_bad_checkpoints_are_clear_errors(tmp_path):
    p = make_policy(tiny())
    save_policy(p, tmp_path / "ck")
    meta = json.loads((tmp_path / "ck" / "config.json").read_text())
    bad = dict(meta, format_version=99)
    (tmp_path / "ck" / "config.json").write_text(json.dumps(bad))
    with pytest.raises(CheckpointError, match="format version 99"):
        load_policy(tmp_path / "ck")
    meta["config"]["vision_channels"] = 64  # config no longer matches the weights
    (tmp_path / "ck" / "config.json").write_text(json.dumps(meta))
    with pytest.raises(CheckpointError, match="do not match"):
        load_policy(tmp_path / "ck")
    with pytest.raises(CheckpointError, match="missing"):
        load_policy(tmp_path / "nothing")


def test_bad_inputs_are_clear_errors():
    cfg = tiny("moo")
    p = make_policy(cfg).eval()
    with pytest.raises(ValueError, match="needs an object mask"):
        p.reset("pick red soda can", None, lang=LANG)
    with pytest.raises(RuntimeError, match="reset"):
        make_policy(cfg).act(_episode(cfg, 1)[0])
    p.reset("pick red soda can", _mask(cfg, 3, 3), lang=LANG)
    with pytest.raises(ValueError, match="must be 32x32"):
        p.act({"rgb": np.zeros((64, 64, 3), np.uint8), "proprio": np.zeros(8, np.float32)})
    with pytest.raises(ValueError, match="takes no mask"):
        make_policy(tiny("rt1")).reset("pick red soda can", _mask(cfg, 3, 3), lang=LANG)


def test_changing_the_mask_changes_the_moo_output():
    cfg = tiny("moo")
    p = make_policy(cfg).eval()
    torch.manual_seed(0)
    for prm in p.encoder.films.parameters():  # FiLM starts as identity; give it some effect
        torch.nn.init.normal_(prm, std=0.1)
    obs = _episode(cfg, 1)[0]
    outs = []
    for r, c in ((4, 4), (28, 28)):
        p.reset("pick red soda can", _mask(cfg, r, c), lang=LANG)
        p._cache.clear()
        tok = p._encode_obs(obs)
        outs.append(p.logits(tok[None, None].expand(1, cfg.history, -1, -1), None)[0])
    assert not torch.allclose(outs[0], outs[1])


def _two_identical_objects(n, s, rng):
    """Two identical white squares; only the mask says which is the target. Label: move towards it."""
    rgb = np.zeros((n, 1, s, s, 3), np.uint8)
    mask = np.zeros((n, s, s), np.float32)
    left = rng.random(n) < 0.5
    for i in range(n):
        r1, r2 = rng.integers(4, s - 8, 2)
        c1, c2 = rng.integers(2, s // 2 - 6), rng.integers(s // 2 + 2, s - 6)
        rgb[i, 0, r1 : r1 + 5, c1 : c1 + 5] = 255
        rgb[i, 0, r2 : r2 + 5, c2 : c2 + 5] = 255
        r, c = (r1, c1) if left[i] else (r2, c2)
        mask[i, r + 2, c + 2] = 1.0
    action = np.full((n, 1, 7), 128)
    action[:, 0, 0] = np.where(left, 0, 255)  # dx: left or right
    return rgb, mask, action, left


def _train_mask_task(zero_mask: bool, steps=300, seed=0):
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    cfg = dataclasses.replace(tiny("moo", image=32, history=1), use_proprio=False, mask_dilation=7)
    p = make_policy(cfg)
    opt = torch.optim.Adam(p.parameters(), 2e-3)
    lang = torch.zeros(32, 384)
    for _ in range(steps):
        rgb, mask, action, _ = _two_identical_objects(32, 32, rng)
        m = torch.zeros(32, 32, 32) if zero_mask else torch.from_numpy(mask)
        b = {"rgb": torch.from_numpy(rgb), "mask": m, "lang": lang, "proprio": torch.zeros(32, 1, 8),
             "action": torch.from_numpy(action), "terminate": torch.zeros(32, 1, dtype=torch.long), "valid": torch.ones(32, 1, dtype=torch.bool)}
        loss = p(b)["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
    p.eval()
    rgb, mask, action, left = _two_identical_objects(400, 32, rng)
    m = torch.zeros(400, 32, 32) if zero_mask else torch.from_numpy(mask)
    with torch.no_grad():
        tok = p.encode(torch.from_numpy(rgb[:, 0]), m, torch.zeros(400, 384), None)
        a_logits, _ = p.logits(tok[:, None], None)
    pred_left = a_logits[:, 0, 0, 0, 0] > a_logits[:, 0, 0, 0, 255]
    return float((pred_left.numpy() == left).mean())


def test_moo_uses_its_mask_and_without_it_stays_at_chance():
    """Only the mask tells the two identical objects apart: MOO learns it, a zeroed mask cannot."""
    with_mask = _train_mask_task(zero_mask=False)
    without = _train_mask_task(zero_mask=True)
    assert with_mask > 0.9, with_mask
    assert 0.4 < without < 0.6, without


def test_mask_readout_finds_each_dot_and_pools_its_cell():
    from openmoo.policy.base import mask_readout

    mask = torch.zeros(2, 32, 32)
    mask[0, 0, 31] = 1.0  # first object top right
    mask[0, 31, 0] = 0.5  # second object bottom left
    mask[1, 16, 8] = 1.0  # one object only
    feats = torch.arange(2 * 1 * 4 * 4, dtype=torch.float32).view(2, 1, 4, 4)
    r = mask_readout(mask, feats)
    assert r.shape == (2, 2, 1 + 3)
    assert r[0, 0, 1:].tolist() == pytest.approx([1.0, -1.0, 1.0])  # x, y, present
    assert r[0, 1, 1:].tolist() == pytest.approx([-1.0, 1.0, 1.0])
    assert r[0, 0, 0] == feats[0, 0, 0, 3] and r[0, 1, 0] == feats[0, 0, 3, 0]  # pooled at the dot's cell
    assert r[1, 1].abs().sum() == 0  # absent second dot: zeros
    assert mask_readout(mask).shape == (2, 2, 3)


def test_gripper_token_reads_the_gripper_where_the_camera_sees_it():
    from openmoo.camera import project
    from openmoo.policy.base import gripper_readout

    s = 64
    tcp = np.array([[0.05, 0.02, 0.10], [-0.1, -0.05, 0.3]])
    proprio = torch.zeros(2, 8)
    proprio[:, :3] = torch.as_tensor(tcp, dtype=torch.float32)
    mask = torch.zeros(2, s, s)
    mask[:, 20, 30] = 1.0
    feats = torch.arange(2 * 4 * 8 * 8, dtype=torch.float32).view(2, 4, 8, 8)
    out = gripper_readout(proprio, mask, feats, s)
    assert out.shape == (2, 4 + 2 + 6)
    uv = project(tcp, s)
    np.testing.assert_allclose(out[:, 4:6].numpy(), (uv - 0.5) / (s - 1) * 2 - 1, atol=1e-5)
    dot = np.array([30, 20]) / (s - 1) * 2 - 1  # the dot at column 30, row 20
    np.testing.assert_allclose(out[:, 6:8].numpy(), dot - out[:, 4:6].numpy(), atol=1e-5)
    assert out[:, 8].tolist() == [1.0, 1.0] and out[:, 11].tolist() == [0.0, 0.0]  # first dot present, second absent
    cfg = tiny("moo", gripper_token=True)
    p = make_policy(cfg)
    assert p.frame_tokens == make_policy(tiny("moo")).frame_tokens + 1
    assert torch.isfinite(p(batch(cfg))["loss"])


def test_proprio_bands_resolve_millimetres_and_default_to_the_raw_numbers():
    """proprio_bands 0 passes the 8 numbers through (old checkpoints load as they were); with bands
    the TCP position and the jaw gap also come as sines and cosines, so 1 mm of height moves the
    finest band's phase by 2 pi * 1 mm / 2 cm, and a policy built with them trains and round-trips."""
    from openmoo.policy.base import PROPRIO_WAVELENGTH, proprio_features

    p = torch.zeros(2, 8)
    p[:, 2] = torch.tensor([0.030, 0.031])  # one millimetre apart in height
    assert torch.equal(proprio_features(p, 0), p)
    f = proprio_features(p, 6)
    assert f.shape == (2, 8 + 8 * 6) and torch.equal(f[:, :8], p)
    finest = PROPRIO_WAVELENGTH / 2**5
    phase = torch.atan2(f[:, 8 + 2 * 6 + 5], f[:, 8 + 4 * 6 + 2 * 6 + 5])  # z's sin and cos of the last band
    assert float(phase[1] - phase[0]) == pytest.approx(2 * np.pi * 0.001 / finest, rel=1e-3)
    assert PolicyConfig().proprio_bands == 0
    cfg = tiny("moo", gripper_token=True, proprio_bands=6)
    pol = make_policy(cfg)
    assert pol.proprio.in_features == 56 and torch.isfinite(pol(batch(cfg))["loss"])


def test_gripper_crop_reads_full_resolution_pixels_around_the_gripper():
    """crop_at returns the image's own pixels around a centre (one per pixel, zeros past the
    border); the crop token is centred where the camera sees the gripper, and a policy built with it
    trains (test_cached_and_uncached_inference_agree and test_save_load_gives_identical_outputs run
    it too); sizes that are not a multiple of 8 are refused."""
    from openmoo.camera import project
    from openmoo.policy.base import crop_at, gripper_xy

    s = 32
    img = torch.arange(s * s, dtype=torch.float32).view(1, 1, s, s)
    centre = torch.tensor([[13.0, 20.0]]) / (s - 1) * 2 - 1  # column 13, row 20 (a pixel centre)
    crop = crop_at(img, centre, 8)
    assert crop.shape == (1, 1, 8, 8)
    # an even crop is centred between pixels: bilinear halves of columns 9..17 x rows 16..24
    expected = (img[0, 0, 16:24, 9:17] + img[0, 0, 16:24, 10:18] + img[0, 0, 17:25, 9:17] + img[0, 0, 17:25, 10:18]) / 4
    np.testing.assert_allclose(crop[0, 0].numpy(), expected.numpy(), atol=1e-3)
    edge = crop_at(img, torch.tensor([[-1.0, -1.0]]), 8)  # centred on the top-left pixel: half the crop is outside
    assert float(edge[0, 0, :3].abs().sum()) == 0 and float(edge[0, 0, 4:, 4:].abs().min()) > 0
    tcp = np.array([[0.05, 0.02, 0.10]])
    proprio = torch.zeros(1, 8)
    proprio[:, :3] = torch.as_tensor(tcp, dtype=torch.float32)
    np.testing.assert_allclose(gripper_xy(proprio, 64).numpy(), (project(tcp, 64) - 0.5) / 63 * 2 - 1, atol=1e-5)
    for bad in (4, 12, 64):
        with pytest.raises(ValueError, match="gripper_crop"):
            tiny("moo", gripper_crop=bad)
    for kind in ("moo", "rt1"):
        cfg = tiny(kind, gripper_token=True, gripper_crop=16)
        pol = make_policy(cfg)
        assert pol.frame_tokens == make_policy(tiny(kind, gripper_token=True)).frame_tokens + 1
        assert pol.crop_encoder.body[0].in_channels == (4 if kind == "moo" else 3)  # RGB, + the mask for MOO
        assert torch.isfinite(pol(batch(cfg))["loss"])
    assert PolicyConfig().gripper_crop == 0


def test_object_crop_is_centred_on_the_first_objects_dot():
    """MOO's object crop token reads the full-resolution frame and mask around the 1.0 dot (not
    the 0.5 one), acts the same cached and uncached, trains, and is refused where there are no dots."""
    cfg = tiny("moo", object_crop=8)
    pol = make_policy(cfg).eval()
    assert pol.frame_tokens == make_policy(tiny("moo")).frame_tokens + 1
    seen = []
    pol.object_crop_encoder.register_forward_hook(lambda mod, inp, out: seen.append(inp[0]))
    m = _mask(cfg, 10, 20)
    m[25, 5] = 0.5
    pol.reset("move red soda can near green apple", m, lang=LANG)
    obs = _episode(cfg, 3)
    for k, o in enumerate(obs):
        np.testing.assert_array_equal(pol.act(o)[0], pol.act_uncached(obs[: k + 1])[0])
    crop = seen[0][0]  # (RGB + mask, 8, 8), an even crop centred between pixels: the dot's pixel is at row/column 3.5
    assert crop.shape == (4, 8, 8)
    rgb = torch.as_tensor(obs[0]["rgb"]).permute(2, 0, 1).float() / 255.0
    rgb = (rgb - pol.rgb_mean[0]) / pol.rgb_std[0]
    expected = (rgb[:, 6:14, 16:24] + rgb[:, 6:14, 17:25] + rgb[:, 7:15, 16:24] + rgb[:, 7:15, 17:25]) / 4
    torch.testing.assert_close(crop[:3], expected, atol=1e-4, rtol=1e-4)
    assert float(crop[3].max()) == 1.0 and float(crop[3].min()) == 0.0  # the dilated 1.0 dot, not the 0.5 one
    assert torch.isfinite(pol.train()(batch(cfg))["loss"])
    with pytest.raises(ValueError, match="object_crop"):
        make_policy(tiny("rt1", object_crop=8))
    with pytest.raises(ValueError, match="object_crop"):
        tiny("moo", object_crop=12)
    assert PolicyConfig().object_crop == 0


def test_box_tokens_read_the_box_sizes_cached_and_in_training():
    """MOO with box_tokens: the dot tokens read the boxes' sizes (different sizes, different
    actions), acting without them is a clear error, the cached step equals the uncached one, and a
    training batch without them is refused; policies without dot tokens cannot have them."""
    from openmoo.mask import box_sizes

    cfg = tiny("moo", box_tokens=True)
    p = make_policy(cfg).eval()
    assert p.reads_boxes and not make_policy(tiny("moo")).reads_boxes
    for kind in ("rt1", "vima_like"):  # no dot tokens to add the sizes to
        with pytest.raises(ValueError, match="MOO only"):
            make_policy(tiny(kind, box_tokens=True))
    m = _mask(cfg, 10, 20)
    with pytest.raises(ValueError, match="box_size"):
        p.reset("pick red soda can", m, lang=LANG)
    small = box_sizes([(16, 6, 24, 14)], cfg.image_size)
    np.testing.assert_allclose(small, [[0.5, 0.5], [0.0, 0.0]])
    tall = box_sizes([(16, 0, 24, 28)], cfg.image_size)
    obs = _episode(cfg, 4)
    with torch.no_grad():
        for size in (small, tall):
            p.reset("pick red soda can", m, lang=LANG, box_size=size)
            for k, o in enumerate(obs):
                a, _ = p.act(o)
                b, _ = p.act_uncached(obs[: k + 1])
                np.testing.assert_array_equal(a, b)
        logits = []
        for size in (small, tall):
            p.reset("pick red soda can", m, lang=LANG, box_size=size)
            logits.append(p.step_logits(obs[0])[0])
    assert not torch.equal(logits[0], logits[1])  # the token is read
    with pytest.raises(ValueError, match=r"box_size must be \(2, 2\)"):
        p.reset("pick red soda can", m, lang=LANG, box_size=np.zeros(2, np.float32))
    b = batch(cfg)
    with pytest.raises(ValueError, match="box_size"):
        p(b)
    b["box_size"] = torch.from_numpy(np.stack([small, tall]))
    assert p(b)["loss"] > 0
    with pytest.raises(ValueError, match="needs mask_tokens"):
        tiny("moo", box_tokens=True, mask_tokens=False)


def _projected_box(centre_xy, radius, height, size=128):
    """The 2D box (pixels) of an upright cylinder standing on the table, through the fixed camera."""
    from openmoo.camera import project

    a = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    ring = np.stack([centre_xy[0] + radius * np.cos(a), centre_xy[1] + radius * np.sin(a)], 1)
    pts = np.concatenate([np.c_[ring, np.zeros(64)], np.c_[ring, np.full(64, height)]])
    uv = project(pts, size)
    return (*uv.min(0), *uv.max(0))


def test_lift_objects_puts_short_and_tall_objects_where_they_stand():
    """A box lifted through the camera lands near the object's centre and top whatever its height
    (the same pixel is a different place for an apple and a bottle); a click stands on the table at
    its pixel; an absent dot gives zeros."""
    from openmoo.camera import project
    from openmoo.mask import Click, box_sizes, render_mask
    from openmoo.policy.base import dot_positions, lift_objects

    # (centre, radius, height, how close the centre must land): a fruit, a mug, soda cans, a 22 cm thermos
    cases = [((0.0, 0.0), 0.03, 0.04, 0.01), ((0.05, 0.02), 0.035, 0.07, 0.01), ((-0.12, 0.10), 0.033, 0.12, 0.01),
             ((0.15, 0.15), 0.033, 0.12, 0.01), ((0.10, -0.10), 0.04, 0.22, 0.03)]
    for xy, radius, height, tol in cases:
        box = _projected_box(xy, radius, height)
        mask = torch.from_numpy(render_mask([box], 128, 128))[None]
        got = lift_objects(dot_positions(mask), torch.from_numpy(box_sizes([box], 128))[None], 128)[0].numpy()
        assert np.linalg.norm(got[0, :2] - xy) < tol, (xy, height, got[0])
        assert abs(got[0, 3] - height) < 0.025 and got[0, 2] == pytest.approx(got[0, 3] / 2)
        np.testing.assert_array_equal(got[1], 0)  # no second object
    click = Click(70.5, 90.5)
    mask = torch.from_numpy(render_mask([click.box], 128, 128))[None]
    got = lift_objects(dot_positions(mask), torch.from_numpy(box_sizes([click.box], 128))[None], 128)[0, 0].numpy()
    assert got[3] == 0 and np.abs(project(np.array([[got[0], got[1], 0.0]]), 128)[0] - (70.5, 90.5)).max() < 0.01


def test_lift_tokens_read_where_the_objects_stand_cached_and_in_training():
    """MOO with lift_tokens reads its boxes (their sizes with the dots), in the dot tokens and, with
    the gripper token, relative to the TCP; cached and uncached steps agree; another box is another
    action; the MOO-only and mask_tokens rules hold as for box_tokens."""
    from openmoo.mask import box_sizes

    cfg = tiny("moo", lift_tokens=True, gripper_token=True)
    p = make_policy(cfg).eval()
    assert p.reads_boxes and p.config.lift_tokens and not p.config.box_tokens
    plain = make_policy(tiny("moo", gripper_token=True))
    assert p.mask_proj.in_features == plain.mask_proj.in_features + 4
    assert p.gripper_proj.in_features == plain.gripper_proj.in_features + 8
    for kind in ("rt1", "vima_like"):
        with pytest.raises(ValueError, match="MOO only"):
            make_policy(tiny(kind, lift_tokens=True))
    with pytest.raises(ValueError, match="needs mask_tokens"):
        tiny("moo", lift_tokens=True, mask_tokens=False)
    m = _mask(cfg, 10, 20)
    with pytest.raises(ValueError, match="box_size"):
        p.reset("pick red soda can", m, lang=LANG)
    short, tall = box_sizes([(16, 6, 24, 14)], cfg.image_size), box_sizes([(16, 0, 24, 28)], cfg.image_size)
    obs = _episode(cfg, 4)
    logits = []
    with torch.no_grad():
        for size in (short, tall):
            p.reset("pick red soda can", m, lang=LANG, box_size=size)
            assert p._episode["prep"]["box"] is None and p._episode["prep"]["lift"].shape == (1, 2, 4)
            for k, o in enumerate(obs):
                a, _ = p.act(o)
                b, _ = p.act_uncached(obs[: k + 1])
                np.testing.assert_array_equal(a, b)
            p.reset("pick red soda can", m, lang=LANG, box_size=size)
            logits.append(p.step_logits(obs[0])[0])
    assert not torch.equal(logits[0], logits[1])
    b = batch(cfg)
    with pytest.raises(ValueError, match="box_size"):
        p(b)
    b["box_size"] = torch.from_numpy(np.stack([short, tall]))
    assert p(b)["loss"] > 0


def test_box_sizes_of_boxes_clicks_and_missing_objects():
    from openmoo.mask import Click, box_sizes

    s = box_sizes([(10, 20, 42, 84), Click(5, 5).box], 128)
    np.testing.assert_allclose(s, [[0.5, 1.0], [0.0, 0.0]])  # a click's zero-size box has no size
    np.testing.assert_array_equal(box_sizes([None], 128), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="at most 2"):
        box_sizes([(0, 0, 1, 1)] * 3, 128)
