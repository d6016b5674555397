import json

import numpy as np
import pytest
import torch

from openmoo.cli import main
from openmoo.policy import CheckpointError, load_policy, make_policy, save_policy
from openmoo.policy.ensemble import PolicyEnsemble, save_ensemble
from tests.test_policy import LANG, _episode, _mask, tiny


def _members(n=2, kind="moo", **kw):
    out = []
    for seed in range(n):
        torch.manual_seed(seed)
        out.append(make_policy(tiny(kind, **kw)).eval())
    return out


def _run(policy, cfg, obs, mask):
    policy.reset("pick red soda can", mask, lang=LANG)
    return [policy.act(o) for o in obs]


@pytest.mark.parametrize("kind", ["moo", "rt1"])
def test_ensemble_acts_on_the_members_averaged_probabilities(kind):
    members = _members(2, kind)
    cfg = members[0].config
    ens = PolicyEnsemble(members)
    m = _mask(cfg, 10, 20) if members[0].uses_mask else None
    obs = _episode(cfg, 4)
    got = _run(ens, cfg, obs, m)
    # the same average computed by hand from each member's own step logits
    for p in members:
        p.reset("pick red soda can", m, lang=LANG)
    for k, o in enumerate(obs):
        a = [p.step_logits(o) for p in members]
        probs = torch.stack([x[0].softmax(-1) for x in a]).mean(0)
        term = torch.stack([x[1].softmax(-1) for x in a]).mean(0)
        want = members[0].tokenizer.decode(probs.argmax(-1).numpy())[0]
        np.testing.assert_array_equal(got[k][0], want)
        assert got[k][1] == bool(term[1] > term[0])


def test_an_ensemble_of_identical_members_acts_as_the_member():
    p = _members(1)[0]
    q = make_policy(p.config).eval()
    q.load_state_dict(p.state_dict())
    ens = PolicyEnsemble([p, q])
    cfg = p.config
    obs = _episode(cfg, 5)
    m = _mask(cfg, 10, 20)
    ens_steps = _run(ens, cfg, obs, m)
    solo = make_policy(cfg).eval()
    solo.load_state_dict(p.state_dict())
    for (a, t), (b, u) in zip(ens_steps, _run(solo, cfg, obs, m)):
        np.testing.assert_array_equal(a, b)
        assert t == u


def test_ensemble_saves_as_one_folder_and_loads_back(tmp_path):
    members = _members(2)
    for i, p in enumerate(members):
        save_policy(p, tmp_path / f"m{i}", extra={"steps": 10 + i, "dataset": "data/x", "train_seconds": 60.0})
    loaded = [load_policy(tmp_path / f"m{i}") for i in range(2)]
    save_ensemble(loaded, tmp_path / "ens", sources=["m0", "m1"])
    meta = json.loads((tmp_path / "ens" / "config.json").read_text())
    assert [r["source"] for r in meta["members"]] == ["m0", "m1"] and [r["steps"] for r in meta["members"]] == [10, 11]
    assert meta["dataset"] == "data/x" and "steps" not in meta and meta["train_seconds"] == 120.0
    ens = load_policy(tmp_path / "ens")
    assert isinstance(ens, PolicyEnsemble) and ens.num_parameters() == 2 * members[0].num_parameters()
    cfg = members[0].config
    obs, m = _episode(cfg, 3), _mask(cfg, 5, 7)
    for (a, t), (b, u) in zip(_run(ens, cfg, obs, m), _run(PolicyEnsemble(members), cfg, obs, m)):
        np.testing.assert_array_equal(a, b)
        assert t == u


def test_ensemble_refuses_what_it_cannot_combine(tmp_path):
    with pytest.raises(ValueError, match="at least 2"):
        PolicyEnsemble(_members(1))
    a = make_policy(tiny("moo")).eval()
    b = make_policy(tiny("moo", history=2)).eval()
    with pytest.raises(ValueError, match="differs in history"):
        PolicyEnsemble([a, b])
    save_ensemble(_members(2), tmp_path / "ens")
    meta = json.loads((tmp_path / "ens" / "config.json").read_text())
    meta["members"] = meta["members"][:1]
    (tmp_path / "ens" / "config.json").write_text(json.dumps(meta))
    with pytest.raises(CheckpointError, match="2 or more members"):
        load_policy(tmp_path / "ens")


def test_moo_ensemble_command_writes_an_evaluable_folder_and_refuses_bad_arguments(tmp_path, capsys):
    for i, p in enumerate(_members(2)):
        save_policy(p, tmp_path / f"m{i}", extra={"steps": 5})
    out = tmp_path / "ens"
    args = ["ensemble", "--policy", str(tmp_path / "m0"), "--policy", str(tmp_path / "m1"), "--out", str(out)]
    assert main(args) == 0
    assert isinstance(load_policy(out), PolicyEnsemble)
    assert main(args) == 2  # already there
    assert "already holds a policy" in capsys.readouterr().err
    assert main([*args, "--overwrite"]) == 0
    assert main(["ensemble", "--policy", str(tmp_path / "m0"), "--out", str(tmp_path / "one")]) == 2
    assert "2 or more" in capsys.readouterr().err
    assert main(["ensemble", "--policy", str(tmp_path / "m0"), "--policy", str(out), "--out", str(tmp_path / "e2")]) == 2
    assert "itself an ensemble" in capsys.readouterr().err
    assert main(["ensemble", "--policy", str(tmp_path / "m0"), "--policy", str(tmp_path / "m1"), "--out", str(tmp_path / "m0")]) == 2
    assert "one of the members" in capsys.readouterr().err
    assert main(["ensemble", "--policy", str(tmp_path / "m0"), "--policy", str(tmp_path / "nope"), "--out", str(tmp_path / "e3")]) == 2
    assert "nope" in capsys.readouterr().err


def test_bench_policy_times_a_saved_ensemble(tmp_path, capsys):
    save_ensemble(_members(2), tmp_path / "ens")
    assert main(["bench-policy", "--presets", "none", "--policy", str(tmp_path / "ens")]) == 0
    row = capsys.readouterr().out.strip().splitlines()[-1]
    assert row.startswith(f"| {tmp_path / 'ens'} (2 members) | moo |") and "| - |" in row
