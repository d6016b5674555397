"""The one episode runner: agents, the on_step contract, not-found, and the video composer."""

import numpy as np
import pytest

from openmoo.episode import EpisodeVideo, ExpertAgent, PolicyAgent, run_episode
from openmoo.policy import make_policy, preset
from openmoo.sim import TabletopEnv


def tiny_policy(kind="moo"):
    return make_policy(preset("moo-tiny", kind, history=2)).eval()


def test_expert_episode_calls_on_step_for_every_observation_then_once_at_the_end():
    env = TabletopEnv(skill="knock_over", segmentation=False)
    calls = []
    r = run_episode(env, ExpertAgent(), seed=1, on_step=lambda e, o, s: calls.append((e.episode.steps, s)))
    assert r.success and r.agent == "expert" and r.grounding.boxes is None and not r.not_found
    assert [t for t, _ in calls] == list(range(r.steps + 1))  # before each step, and the final observation
    assert all(s is not None for _, s in calls[:-1]) and calls[-1][1] is None
    assert r.grounding.names == [o["name"] for o in r.objects[: len(r.targets)]]


def test_same_seed_same_episode():
    env = TabletopEnv(skill="pick", segmentation=False)
    a = [s.action.copy() for s in _steps(env, ExpertAgent(noise=0.01, seed=3), 5)]
    b = [s.action.copy() for s in _steps(env, ExpertAgent(noise=0.01, seed=3), 5)]
    np.testing.assert_array_equal(np.stack(a), np.stack(b))


def _steps(env, agent, seed):
    out = []
    run_episode(env, agent, seed, on_step=lambda e, o, s: out.append(s) if s is not None else None)
    return out


@pytest.mark.parametrize("kind", ["moo", "rt1", "vima_like"])
def test_policy_agent_detects_only_for_policies_that_read_a_mask(kind):
    env = TabletopEnv(skill="pick", segmentation=False)
    r = run_episode(env, PolicyAgent(tiny_policy(kind), detector="oracle"), seed=2)
    assert r.steps > 0 and not r.not_found
    if kind == "rt1":
        assert r.grounding.boxes is None
    else:
        assert len(r.grounding.boxes) == 1 and r.grounding.boxes[0] is not None


def test_policy_agent_gives_a_box_token_policy_the_sizes_of_the_boxes_it_detected():
    from openmoo.mask import box_sizes

    policy = make_policy(preset("moo-tiny", "moo", history=2, box_tokens=True)).eval()
    env = TabletopEnv(skill="move_near", segmentation=False)
    r = run_episode(env, PolicyAgent(policy, detector="oracle"), seed=2)
    assert r.steps > 0 and not r.not_found
    got = policy._episode["prep"]["box"][0].numpy()
    np.testing.assert_allclose(got, box_sizes(r.grounding.boxes, env.image_size))
    assert (got > 0).all()  # both objects' widths and heights
    run_episode(env, PolicyAgent(policy, detector="none"), seed=2)  # the no-grounding control: no boxes either
    assert float(policy._episode["prep"]["box"].abs().sum()) == 0.0


def test_policy_agent_gives_a_lift_token_policy_where_its_detected_objects_stand():
    import torch

    from openmoo.mask import box_sizes
    from openmoo.policy.base import lift_objects

    policy = make_policy(preset("moo-tiny", "moo", history=2, lift_tokens=True, gripper_token=True)).eval()
    env = TabletopEnv(skill="move_near", segmentation=False)
    r = run_episode(env, PolicyAgent(policy, detector="oracle"), seed=2)
    assert r.steps > 0 and not r.not_found
    prep = policy._episode["prep"]
    want = lift_objects(prep["dots"], torch.from_numpy(box_sizes(r.grounding.boxes, env.image_size))[None], env.image_size)
    torch.testing.assert_close(prep["lift"], want)
    assert (prep["lift"][0, :, 3] > 0).all()  # both objects stand above the table


def test_no_mask_control_gives_a_zero_mask():
    policy = tiny_policy()
    agent = PolicyAgent(policy, detector="none")
    env = TabletopEnv(skill="pick", segmentation=False)
    run_episode(env, agent, seed=0)
    assert float(policy._episode["mask"].abs().sum()) == 0.0


def test_not_found_ends_before_the_first_step_and_still_records_the_first_frame(tmp_path, blind_detector):
    env = TabletopEnv(skill="move_near", segmentation=False)
    video = EpisodeVideo()
    r = run_episode(env, PolicyAgent(tiny_policy(), detector=blind_detector), seed=0, on_step=video)
    assert r.not_found and not r.success and r.steps == 0 and r.reason.startswith("object not found")
    assert r.grounding.boxes == [None, None] and len(video.frames) == 1
    assert video.write(tmp_path / "nf.mp4", r).stat().st_size > 1000


def test_video_composer_layout(tmp_path):
    env = TabletopEnv(skill="pick", segmentation=False)
    video = EpisodeVideo()
    r = run_episode(env, PolicyAgent(tiny_policy(), detector="oracle"), seed=4, on_step=video)
    frames = video.compose(r)
    assert len(video.frames) == r.steps + 1
    assert len(frames) == 6 + (r.steps - 1) + 8  # intro (detections), steps 1..n-1, the verdict on the final state
    assert frames[0].shape == (256, 256, 3)
    assert not np.array_equal(frames[0], frames[-1])
    hq = EpisodeVideo(size=192)
    r = run_episode(env, ExpertAgent(), seed=4, on_step=hq)
    assert hq.frames[0].shape == (192, 192, 3) and hq.compose(r)[0].shape == (192, 192, 3)


def test_agent_and_env_image_sizes_must_agree():
    env = TabletopEnv(skill="pick", segmentation=False, image_size=64)
    with pytest.raises(ValueError, match="takes 128x128 images, the env renders 64"):
        run_episode(env, ExpertAgent(), seed=0)


def test_a_policy_runs_with_the_detector_it_trained_with_unless_told_otherwise(tmp_path, blind_detector):
    from openmoo.episode import make_agent, policy_detector
    from openmoo.policy import save_policy

    save_policy(tiny_policy(), tmp_path / "run", extra={"detector": blind_detector})
    assert policy_detector(str(tmp_path / "run")) == blind_detector
    assert make_agent(str(tmp_path / "run")).detector == blind_detector
    assert make_agent(str(tmp_path / "run"), detector="oracle").detector == "oracle"  # named: that one
    env = TabletopEnv(skill="pick", segmentation=False)
    assert run_episode(env, make_agent(str(tmp_path / "run")), seed=0).not_found  # the blind detector's masks: nothing found
    save_policy(tiny_policy(), tmp_path / "old")  # a checkpoint recording no detector, and the expert: miniowl
    assert policy_detector(str(tmp_path / "old")) == policy_detector("expert") == "miniowl"
    assert PolicyAgent(tiny_policy()).detector == "miniowl"
