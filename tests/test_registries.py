"""One contract test per registry, over every registered entry (as mujoco_playground tests every
registered environment): skills, variants, detectors, policy kinds, presets, shape builders, mixes.
A new entry is one line in its registry and is tested here without editing this file."""

import numpy as np
import pytest
import torch

from openmoo.catalog import SKILLS as CATALOG_SKILLS
from openmoo.catalog import load_catalog
from openmoo.catalog.shapes import BUILDERS, build_shape
from openmoo.data.collect import MIXES, make_plan
from openmoo.detect import DETECTORS, DetectorError, QueryResult, make_detector
from openmoo.instruction import TEMPLATES, make
from openmoo.policy import POLICY_CLASSES, PRESETS, make_policy, preset
from openmoo.sim import TabletopEnv
from openmoo.sim.skills import SKILLS
from openmoo.sim.variants import VARIANTS


# ------------------------------------------------------------------ skills
@pytest.mark.parametrize("name", list(SKILLS))
def test_skill_contract(name):
    skill = SKILLS[name]
    assert skill.name == name and skill.template == TEMPLATES[name]
    assert len(skill.roles) == skill.template.count("{") and skill.max_steps > 0
    assert make(name, *[f"x{i}" for i in range(len(skill.roles))]).skill == name


def test_skill_names_are_one_list():
    assert tuple(SKILLS) == tuple(TEMPLATES) == CATALOG_SKILLS


# ------------------------------------------------------------------ variants
@pytest.fixture(scope="module")
def default_frame():
    return TabletopEnv(skill="pick").reset(seed=3)[0]["rgb"]


@pytest.mark.parametrize("name", list(VARIANTS))
def test_variant_builds_renders_and_changes_the_scene(name, default_frame):
    env = TabletopEnv(skill="pick", variant=name)
    obs, info = env.reset(seed=3)
    assert obs["rgb"].shape == (128, 128, 3) and (obs["seg"] == 0).sum() >= 20  # the target is visible
    diff = np.abs(obs["rgb"].astype(int) - default_frame).mean()
    obs, *_ = env.step(np.zeros(7, np.float32))
    assert np.isfinite(obs["proprio"]).all()
    assert (diff == 0) if name == "default" else (diff > 2), f"{name}: mean pixel difference {diff:.2f}"
    if VARIANTS[name].object_split:
        assert load_catalog().get(info["targets"][0]).split == VARIANTS[name].object_split
    env.close()


# ------------------------------------------------------------------ detectors
@pytest.mark.parametrize("name", list(DETECTORS))
def test_detector_contract_or_a_clear_offline_error(name):
    """Every backend either detects (one ranked result per query, boxes inside the image) or, when
    its weights are not on this machine, says so at once with a DetectorError."""
    try:
        det = make_detector(name)
    except DetectorError as e:
        assert "download" in str(e) or "weights" in str(e), str(e)
        return
    img = TabletopEnv(skill="pick").reset(seed=1, options={"objects": ["red soda can"]})[0]["rgb"]
    res = det.detect(img, ["An image of a red soda can", "An image of a purple eggplant"])
    assert [r.query for r in res] == [0, 1] and all(isinstance(r, QueryResult) for r in res)
    for r in res:
        assert [d.score for d in r.detections] == sorted((d.score for d in r.detections), reverse=True)
        for d in r.detections:
            x0, y0, x1, y1 = d.box_xyxy
            assert 0 <= x0 <= x1 <= 128 and 0 <= y0 <= y1 <= 128
    assert det.name and det.version


# ------------------------------------------------------------------ policy kinds and presets
@pytest.mark.parametrize("kind", list(POLICY_CLASSES))
def test_policy_kind_trains_and_acts(kind):
    p = make_policy(preset("moo-tiny", kind, history=2, image_size=32))
    s, b, t = 32, 2, 2
    mask = torch.zeros(b, s, s)
    mask[:, 10, 12] = 1.0
    batch = {"rgb": torch.randint(0, 256, (b, t, s, s, 3), dtype=torch.uint8), "mask": mask, "lang": torch.randn(b, 384),
             "proprio": torch.randn(b, t, 8), "action": torch.randint(0, 256, (b, t, 7)), "terminate": torch.randint(0, 2, (b, t)),
             "valid": torch.ones(b, t, dtype=torch.bool)}
    if not p.uses_mask:
        batch.pop("mask")
    loss = p(batch)["loss"]
    loss.backward()
    assert torch.isfinite(loss) and all(q.grad is not None for q in p.encoder.parameters() if q.requires_grad)
    p.eval().reset("pick red soda can", mask[0].numpy() if p.uses_mask else None, lang=np.zeros(384, np.float32))
    a, term = p.act({"rgb": np.zeros((s, s, 3), np.uint8), "proprio": np.zeros(8, np.float32)})
    assert a.shape == (7,) and np.isfinite(a).all() and isinstance(term, bool)


@pytest.mark.parametrize("name", [n for n in PRESETS if n != "moo-111m"])  # 111M is built by test_preset_sizes_match_the_paper
def test_preset_builds_every_kind(name):
    for kind in POLICY_CLASSES:
        p = make_policy(preset(name, kind))
        assert p.config.kind == kind and p.num_parameters() > 0


# ------------------------------------------------------------------ shape builders
@pytest.mark.parametrize("name", list(BUILDERS))
def test_builder_is_used_by_the_catalog_and_builds(name):
    users = [o for o in load_catalog() if o.builder == name]
    assert users, f"builder {name!r} is registered but no catalog object uses it"
    o = users[0]
    shape = build_shape(o.builder, o.params, o.scale)
    assert shape.geoms and all(np.all(np.asarray(g.size) > 0) for g in shape.geoms)


# ------------------------------------------------------------------ collection mixes
@pytest.mark.parametrize("name", list(MIXES))
def test_mix_names_registered_skills_and_splits(name):
    plan = make_plan(None, "train", name)
    assert abs(sum(w for _, _, w in plan.entries) - 1) < 1e-9
    for skill, split, _ in plan.entries:
        assert skill in SKILLS and load_catalog().split(split)
