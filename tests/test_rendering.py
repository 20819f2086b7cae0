"""Rendered frames: a light background, the targets as markers, and no effect on the physics."""

import gymnasium as gym
import numpy as np
import pytest

import ghc_gym  # noqa: F401

ENV_IDS = sorted(ghc_gym.envs.registration.ENV_SPECS)
#: Every test here renders: skipped without an OpenGL backend, except under CI=true (see conftest).
pytestmark = pytest.mark.usefixtures("opengl")


def _frame(env_id, **kwargs):
    env = gym.make(env_id, render_mode="rgb_array", width=320, height=240, **kwargs)
    env.reset(seed=0)
    return env, env.render()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_frames_show_the_markers_on_a_light_background(env_id):
    env, frame = _frame(env_id)
    base = env.unwrapped
    assert frame.shape == (240, 320, 3) and frame[:10].mean() > 200  # light sky at the top
    bare = base.sim.render(320, 240, markers=())
    changed = np.any(frame != bare, axis=2)
    assert changed.sum() > 10  # the markers are drawn
    red = (frame[..., 0] > 150) & (frame[..., 1] < 80) & (frame[..., 2] < 80)
    assert (red & changed).sum() > 3  # the end-effector target, red
    if "Lemniscate" in env_id:
        blue = (frame[..., 2] > 120) & (frame[..., 0] < 100) & changed
        assert blue.sum() > 30  # the path
    env.close()


def test_markers_do_not_change_the_physics():
    a = gym.make("ghc_gym/KukaObstacle-v1", render_mode="rgb_array", width=64, height=48)
    b = gym.make("ghc_gym/KukaObstacle-v1")
    oa, _ = a.reset(seed=2)
    ob, _ = b.reset(seed=2)
    action = a.unwrapped.encode_action("1>2>3")
    for _ in range(3):
        a.render()
        oa, *_ = a.step(action)
        ob, *_ = b.step(action)
    np.testing.assert_array_equal(oa, ob)
    assert a.unwrapped.sim.model.ngeom == b.unwrapped.sim.model.ngeom
