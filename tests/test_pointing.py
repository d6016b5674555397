"""Pointing (issue 14): a simulated person's arm drawn into a gesture frame of the first state, a
resolver that reads the pointed object from that picture alone, and `moo eval --modality pointing`."""

import json
import math

import numpy as np
import pytest
from PIL import Image

from openmoo.episode import PolicyAgent, modality_of, modality_queries, query_label, run_episode
from openmoo.evaluate import evaluate
from openmoo.mask import Click
from openmoo.pointing import (SKIN, Gesture, PointedClick, PointingQueries, draw_resolution, label, measure, point_at,
                              render_gesture, resolve, resolve_gesture)
from openmoo.policy import make_policy, preset, save_policy
from openmoo.sim import TabletopEnv
from test_modalities import MaskSpy  # the smallest mask-reading policy

TABLE = (184, 153, 115)  # about the default table's rendered colour


def _rendered_skin(value: float = 1.0) -> tuple[int, int, int]:
    return tuple(int(round(255 * value * c)) for c in SKIN)


def _synthetic(arm_to: int = 60, objects=()) -> np.ndarray:
    """A 128 x 128 table with a skin-coloured arm from the left border along row 64 to column
    ``arm_to`` (thick, then a thin finger), and coloured squares (x0, y0, x1, y1, rgb)."""
    f = np.empty((128, 128, 3), np.uint8)
    f[:] = TABLE
    for x0, y0, x1, y1, rgb in objects:
        f[y0:y1, x0:x1] = rgb
    f[58:71, : arm_to - 12] = _rendered_skin(0.9)
    f[63:66, arm_to - 12 : arm_to] = _rendered_skin(1.0)
    return f


def _in_box(pixels: np.ndarray, x: float, y: float) -> bool:
    ys, xs = np.nonzero(pixels)
    return bool(xs.min() <= x <= xs.max() and ys.min() <= y <= ys.max())


# ------------------------------------------------------------------ default rendering is untouched
def test_the_default_frames_are_the_same_with_the_hook_and_after_a_gesture_frame():
    env = TabletopEnv(skill="move_near", split="seen")
    obs, _ = env.reset(seed=7)
    first, proprio = obs["rgb"], obs["proprio"]
    assert np.array_equal(env.render_rgb(), first)
    assert np.array_equal(env.render_rgb(decorate=None), first)
    assert np.array_equal(env.render_rgb(decorate=lambda scene: None), first)
    gesture, _ = render_gesture(env, 0)
    changed = (gesture != first).any(-1)
    assert changed.sum() > 150  # the arm is in the gesture frame ...
    assert np.array_equal(env.render_rgb(), first) and np.array_equal(env.render_seg(), obs["seg"])  # ... and nowhere after it
    empty = env.render_without_objects()
    assert empty.shape == first.shape and not np.array_equal(empty, first)
    assert np.array_equal(env.render_rgb(), first) and np.array_equal(env.proprio(), proprio)  # the episode is untouched


def test_an_episode_reset_after_pointing_gives_the_same_frames_as_without():
    env = TabletopEnv(skill="pick", split="unseen_category")
    plain = [env.reset(seed=s)[0]["rgb"] for s in (3, 4)]
    again = []
    for s in (3, 4):
        obs, _ = env.reset(seed=s)
        PointingQueries()(env, obs)
        again.append(env.render_rgb())
    assert all(np.array_equal(a, b) for a, b in zip(plain, again))


# ------------------------------------------------------------------ the person
def test_the_gesture_is_seeded_and_its_noise_is_a_parameter():
    env = TabletopEnv(skill="pick", split="seen")
    env.reset(seed=11)
    a = point_at(env, 0, np.random.default_rng(5))
    b = point_at(env, 0, np.random.default_rng(5))
    assert np.array_equal(a.tip, b.tip) and np.array_equal(a.direction, b.direction)
    corners = env.world.obj(0).corners()
    centre = (corners.min(0) + corners.max(0)) / 2

    def miss_deg(arm):  # the angle between the finger's direction and the line from the tip to the object's centre
        to = (centre - arm.tip) / np.linalg.norm(centre - arm.tip)
        return math.degrees(math.acos(min(1.0, float(to @ arm.direction))))

    exact = [miss_deg(point_at(env, 0, np.random.default_rng(s), Gesture(angle_noise_deg=0))) for s in range(20)]
    noisy = [miss_deg(point_at(env, 0, np.random.default_rng(s), Gesture(angle_noise_deg=5))) for s in range(200)]
    assert max(exact) < 1e-5
    assert 3 < np.median(noisy) < 10  # two 5-degree normal components: a Rayleigh median of ~5.9 degrees at the tip
    for arm in (a, *(point_at(env, 0, np.random.default_rng(s)) for s in range(20))):
        aim = (centre - arm.tip) / np.linalg.norm(centre - arm.tip)
        gap = np.linalg.norm(centre - arm.tip) - float(((corners - centre) @ aim).max())
        assert 0.03 - 1e-9 <= gap <= 0.10 + 1e-9  # the fingertip stops some cm short of the object's box
        assert np.sign(arm.direction[0]) == (1 if arm.side == "left" else -1)  # from the person's side of the table


def test_gesture_settings_are_checked():
    for kw, msg in [({"angle_noise_deg": -1}, "angle_noise_deg"), ({"angle_noise_deg": float("nan")}, "angle_noise_deg"),
                    ({"tip_gap": (0.1, 0.05)}, "tip_gap"), ({"tip_gap": (-0.01, 0.05)}, "tip_gap"),
                    ({"shoulder_x": (0.2, 0.3)}, "beside the table"), ({"sides": ("above",)}, "sides")]:
        with pytest.raises(ValueError, match=msg):
            Gesture(**kw)


# ------------------------------------------------------------------ the resolver, on pictures made by hand
def test_the_ray_takes_the_first_object_ahead_of_the_finger_and_skips_what_the_arm_passes_over():
    red, blue, green = (200, 30, 30), (30, 40, 200), (40, 160, 60)
    frame = _synthetic(60, [(80, 58, 90, 70, red), (105, 58, 115, 70, blue), (20, 50, 30, 56, green)])
    res = resolve_gesture(frame)
    assert res.click == Click(85, 64) and res.box == (80, 58, 90, 70), res  # the box in pixel edges, as a detector's
    assert res.tip[0] == pytest.approx(59, abs=1.5) and res.direction[0] == pytest.approx(1, abs=1e-3)
    # what lies under the arm, behind its fingertip, is not what it points at
    under = _synthetic(60, [(45, 50, 68, 78, green), (105, 58, 115, 70, blue)])  # green reaches past the tip, under the arm
    assert resolve(under) == Click(110, 64)
    img = draw_resolution(frame, res)
    assert img.size == (256, 256) and img.getpixel((85 * 2, 64 * 2)) == (255, 40, 40)


def test_no_arm_or_a_ray_that_meets_nothing_gives_none():
    assert resolve(np.full((128, 128, 3), TABLE, np.uint8)) is None
    res = resolve_gesture(_synthetic(60))
    assert res.click is None and "meet no object" in res.reason and res.tip is not None
    # an object off the ray by more than the fan of rays is not taken
    assert resolve(_synthetic(60, [(80, 5, 90, 15, (200, 30, 30))])) is None
    env = TabletopEnv(skill="pick")
    obs, _ = env.reset(seed=0)
    res = resolve_gesture(obs["rgb"], env.render_without_objects())  # the plain first frame: nobody points
    assert res.click is None and res.reason.startswith("no arm in the gesture frame")


def test_bad_gesture_frames_are_refused():
    ok = _synthetic()
    bad_frames = [(ok.astype(np.float32), "uint8 RGB"), (ok[..., 0], "uint8 RGB"), (ok[..., :2], "uint8 RGB"),
                  (ok[:8, :8], "at least 16")]
    for bad, msg in bad_frames:
        with pytest.raises(ValueError, match=msg):
            resolve(bad)
    with pytest.raises(ValueError, match="empty-table frame"):
        resolve(ok, empty=ok[:64])


def test_label_numbers_the_8_connected_components():
    m = np.zeros((6, 7), bool)
    m[0, 0] = m[1, 1] = True  # diagonal neighbours: one component
    m[4:6, 4:7] = True
    m[0, 6] = True
    lab = label(m)
    assert lab[0, 0] == lab[1, 1] and len({lab[0, 0], lab[4, 4], lab[0, 6]}) == 3 and lab.max() == 3 and (lab[~m] == 0).all()


# ------------------------------------------------------------------ the resolver on rendered gesture frames
def test_the_resolver_finds_the_pointed_object_in_most_rendered_scenes():
    """60 gestures (10 scenes per pick / move_near x seen / unseen_category). Measured: 57/60 (95 %);
    on 450 gestures (75 scenes per cell) 437 (97.1 %). The misses are a distractor on the finger's line
    in the picture, in front of the target or under the fingertip."""
    result = measure(scenes=10)
    assert result["total"]["gestures"] == 60
    assert result["total"]["rate"] >= 0.85, result
    assert all(c["rate"] >= 0.7 for c in result["cells"].values()), result["cells"]


def test_pointing_queries_make_the_masks_dots_in_role_order():
    env = TabletopEnv(skill="move_near", split="seen")
    spy = MaskSpy()
    queries = PointingQueries()
    r = run_episode(env, PolicyAgent(spy, queries=queries), seed=2)
    assert r.grounding.modality == "pointing" and not r.not_found
    assert [q.split(" (")[1].startswith("pointed at ") for q in r.grounding.queries] == [True, True]
    obs, _ = env.reset(seed=2)  # the episode has moved on: judge the dots on its first frame again
    mask = spy.masks[0]

    def box_of(y, x):  # which instruction object's ground-truth box holds the dot
        return [i for i in (0, 1) if _in_box(obs["seg"] == i, x, y)]

    dots = {float(mask[y, x]): box_of(y, x) for y, x in zip(*np.nonzero(mask))}
    assert dots == {1.0: [0], 0.5: [1]}  # the first object's dot is 1.0, the second's 0.5, each in its object's box
    assert len(queries.resolutions) == 2 and all(res.click is not None for res in queries.resolutions)


def test_pointed_clicks_are_named_as_such():
    assert modality_of([PointedClick(3, 4), None]) == "pointing"
    assert modality_of([Click(3, 4)]) == "click" and modality_of(["red apple"]) == "text" and modality_of([None]) == "none"
    assert query_label(PointedClick(3, 4.5), "red apple") == "red apple (pointed at 3, 4.5)"
    assert isinstance(modality_queries("pointing", "miniowl", None), PointingQueries)
    with pytest.raises(ValueError, match="no-mask control"):
        modality_queries("pointing", "none")


# ------------------------------------------------------------------ `moo eval --modality pointing`
def test_evaluate_with_pointing_saves_the_gesture_frames_and_records_the_modality(tmp_path):
    ckpt = tmp_path / "tiny"
    save_policy(make_policy(preset("moo-tiny", "moo", history=2)), ckpt)
    out = tmp_path / "ev"
    summary = evaluate(str(ckpt), ["move_near"], ["seen"], episodes=1, out=out, videos=0, progress=False, modality="pointing")
    assert summary["settings"]["modality"] == "pointing"
    assert json.loads((out / "eval.json").read_text())["modality"] == "pointing"
    (rec,) = [json.loads(x) for x in (out / "episodes.jsonl").read_text().splitlines()]
    assert len(rec["queries"]) == 2 and all("(pointed at " in q for q in rec["queries"]), rec
    frames = sorted((out / "gestures").glob("*.png"))
    assert [f.name for f in frames] == [f"move_near-seen-seed{rec['seed']}.{i}.png" for i in (0, 1)]
    assert Image.open(frames[0]).size == (128, 128)
    with pytest.raises(ValueError, match="modality 'pointing' now 'click'"):
        evaluate(str(ckpt), ["move_near"], ["seen"], episodes=1, out=out, videos=0, progress=False, modality="click")
