import numpy as np
import pytest

from openmoo.catalog import SKILLS
from openmoo.episode import ExpertAgent, run_episode
from openmoo.sim import TabletopEnv
from openmoo.sim.expert import Expert


@pytest.mark.parametrize("skill", list(SKILLS))
def test_expert_succeeds_on_a_seeded_sample(skill):
    env = TabletopEnv(skill=skill, segmentation=False)
    for split, seed in (("train", 0), ("train", 1), ("unseen_object", 2), ("unseen_category", 3)):
        r = run_episode(env, ExpertAgent(), seed, options={"split": split})
        assert r.success, f"{split} seed {seed}: {r.instruction}: {r.reason}"
        assert r.clipped == 0  # the expert stays within the action bounds


def test_expert_is_a_function_of_the_state():
    """No hidden phase: asking twice about the same state gives the same label."""
    env = TabletopEnv(skill="place_upright", segmentation=False)
    env.reset(seed=4)
    ex = Expert()
    for _ in range(12):
        a, b = ex.act(env), ex.act(env)
        np.testing.assert_array_equal(a.action, b.action)
        assert a.terminate == b.terminate
        env.step(a.action)


def test_noise_changes_execution_not_labels_and_expert_still_succeeds():
    env = TabletopEnv(skill="pick", segmentation=False)
    noisy, clean = Expert(noise=0.01, seed=0), Expert()
    env.reset(seed=5)
    differed = 0
    while True:
        s = noisy.act(env)
        np.testing.assert_array_equal(s.action, clean.act(env).action)
        differed += int(not np.array_equal(s.action, s.executed))
        _, _, term, trunc, info = env.step({"action": s.executed, "terminate": int(s.terminate)})
        if term or trunc:
            break
    assert differed >= 3 and info["success"], info["reason"]


def test_near_noise_perturbs_the_steps_far_noise_leaves_clean_and_the_expert_still_succeeds():
    """`noise_near` (DART-style) perturbs exactly the steps that the far-only noise leaves alone
    (near an object or holding it); labels stay the expert's clean action."""
    env = TabletopEnv(skill="pick", segmentation=False)
    far, both, clean = Expert(noise=0.01, seed=0), Expert(noise=0.01, noise_near=0.003, seed=0), Expert()
    env.reset(seed=5)
    near_steps = perturbed_near = 0
    while True:
        s, f = both.act(env), far.act(env)
        label = clean.act(env).action
        np.testing.assert_array_equal(s.action, label)
        if not both._far_from_objects(env.world):
            near_steps += 1
            np.testing.assert_array_equal(f.executed, label)  # the far-only noise never acts here
            perturbed_near += int(not np.array_equal(s.executed, label))
        _, _, term, trunc, info = env.step({"action": s.executed, "terminate": int(s.terminate)})
        if term or trunc:
            break
    assert near_steps >= 5 and perturbed_near == near_steps
    assert info["success"], info["reason"]


def test_negative_noise_is_refused():
    with pytest.raises(ValueError, match="noise_near"):
        Expert(noise_near=-0.001)


def test_descent_slope_sets_the_height_label_and_the_expert_still_succeeds():
    """With a shallower descent the expert's label near an object asks for less height per
    millimetre of horizontal error; the default is the module's slope, and an episode run with
    the shallow slope still succeeds (and leaves the next default-slope call unchanged)."""
    from openmoo.sim.expert import DESCENT_SLOPE

    env = TabletopEnv(skill="pick", segmentation=False)
    env.reset(seed=5)
    steep, shallow = Expert(), Expert(descent_slope=1.5)
    assert steep.descent_slope == DESCENT_SLOPE == 3.0
    first = steep.act(env).action.copy()
    lower = 0
    while True:
        s, d = shallow.act(env), steep.act(env)
        lower += int(s.action[2] < d.action[2] - 1e-4)
        _, _, term, trunc, info = env.step({"action": s.action, "terminate": int(s.terminate)})
        if term or trunc:
            break
    assert info["success"], info["reason"]
    assert lower >= 3  # it goes down sooner on several steps
    env.reset(seed=5)
    np.testing.assert_array_equal(Expert().act(env).action, first)  # nothing left behind by the shallow expert
    with pytest.raises(ValueError, match="descent_slope"):
        Expert(descent_slope=0.0)


def test_top_upright_yaw_makes_standing_up_the_same_turn_every_time():
    """With upright_yaw="top" the place-upright grasp puts the object's top on the hand's +y side,
    so the first turn once it is held is always about the hand's +x (the jaw); with "nearest" the
    sign depends on which end is the top. Both succeed; other skills' labels are unchanged."""
    env = TabletopEnv(skill="place_upright", segmentation=False)
    signs = {"nearest": set(), "top": set()}
    for mode in signs:
        for seed in range(6):
            ex = Expert(upright_yaw=mode)
            env.reset(seed=seed)
            for _ in range(100):
                s = ex.act(env)
                w = env.world
                if w.is_grasped(0) and np.degrees(np.linalg.norm(s.action[3:5])) > 2 and len(signs[mode]) <= seed:
                    r = w.tcp_rot.T @ s.action[3:6]  # the turn in the hand's frame
                    assert abs(r[0]) > 3 * abs(r[1])  # about the jaw
                    signs[mode].add((seed, np.sign(r[0])))
                _, _, term, trunc, info = env.step({"action": s.action, "terminate": int(s.terminate)})
                if term or trunc:
                    break
            assert info["success"], f"{mode} seed {seed}: {info['reason']}"
    assert {sg for _, sg in signs["top"]} == {1.0} and len(signs["top"]) == 6
    assert {sg for _, sg in signs["nearest"]} == {1.0, -1.0}
    pick = TabletopEnv(skill="pick", segmentation=False)
    for _ in range(2):
        pick.reset(seed=5)
        np.testing.assert_array_equal(Expert(upright_yaw="top").act(pick).action, Expert().act(pick).action)
    with pytest.raises(ValueError, match="upright_yaw"):
        Expert(upright_yaw="up")


def _run_with_false_close(skill: str, seed: int, false_close: float = 1.0):
    """One episode driven by ``Expert(false_close=...)``; per step (label, clean label, executed)."""
    env = TabletopEnv(skill=skill, segmentation=False)
    env.reset(seed=seed)
    ex, clean = Expert(seed=seed, false_close=false_close), Expert()
    steps = []
    while True:
        s = ex.act(env)
        steps.append((s.action, clean.act(env).action, s.executed))
        _, _, term, trunc, info = env.step({"action": s.executed, "terminate": int(s.terminate)})
        if term or trunc:
            return ex, steps, info


@pytest.mark.parametrize("mode", ["high", "low"])
def test_false_close_shuts_the_executed_jaw_early_and_keeps_the_labels_clean(mode, monkeypatch):
    """With false_close=1 and one mode forced, the executed jaw closes while the label still says
    open, before the first grasp; every label is the clean expert's label of the state it was given
    in (the perturbation is in execution only); and in an episode the expert recovers from, the
    labels open the jaw again after the early close."""
    from openmoo.sim import expert as expert_mod

    monkeypatch.setattr(expert_mod, "FALSE_CLOSE_MODES", {m: (1.0 if m == mode else 0.0, r)
                                                          for m, (_, r) in expert_mod.FALSE_CLOSE_MODES.items()})
    recovered = 0
    for seed in range(4):
        ex, steps, info = _run_with_false_close("pick", seed)
        assert ex._close_mode == mode
        for label, clean, _ in steps:
            np.testing.assert_array_equal(label, clean)
        early = [i for i, (label, _, executed) in enumerate(steps) if executed[6] > 0.5 and label[6] < 0.5]
        if not ex.false_closed:  # the hand stepped past this plan's distance: execution untouched
            assert not early and all(np.array_equal(label, executed) for label, _, executed in steps)
            continue
        assert early, f"seed {seed}: a false close planned and fired, but no executed close before the label's"
        shut_on_label_open = [i for i in range(early[0], len(steps)) if steps[i][2][6] > 0.5 and steps[i][0][6] < 0.5]
        reopened = any(steps[i][2][6] < 0.5 for i in range(shut_on_label_open[-1] + 1, len(steps)))
        recovered += int(info["success"] and reopened)
    assert recovered >= 1, f"no {mode} false close in seeds 0-3 was recovered from by opening again"


def test_false_close_zero_and_knock_over_execute_the_labels():
    """false_close=0 leaves execution alone; knock-over, whose label pushes with the jaw shut and
    never opens it before a grasp, has no premature close to make."""
    ex, steps, _ = _run_with_false_close("pick", 2, false_close=0.0)
    assert not ex.false_closed and all(np.array_equal(label, executed) for label, _, executed in steps)
    ex, steps, _ = _run_with_false_close("knock_over", 2)
    assert not ex.false_closed and all(np.array_equal(label, executed) for label, _, executed in steps)


def test_false_close_draws_per_episode_from_its_own_stream():
    """The share is per episode (about half of them at 0.5), and a seed's execution noise is the same
    with and without false closes on every step before the first one."""
    env = TabletopEnv(skill="pick", segmentation=False)
    hits = 0
    for seed in range(12):
        env.reset(seed=seed)
        ex = Expert(seed=seed, false_close=0.5)
        ex.act(env)
        hits += int(ex._close_planned)
    assert 2 <= hits <= 10
    env.reset(seed=3)
    plain, closing = Expert(noise=0.01, seed=3), Expert(noise=0.01, seed=3, false_close=1.0)
    compared = 0
    while True:
        a, b = plain.act(env), closing.act(env)
        if closing.false_closed:
            break
        np.testing.assert_array_equal(a.executed, b.executed)
        compared += 1
        env.step({"action": b.executed, "terminate": int(b.terminate)})
    assert compared >= 3


def test_false_close_out_of_range_is_refused():
    with pytest.raises(ValueError, match="false_close"):
        Expert(false_close=1.5)
