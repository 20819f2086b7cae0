"""The registered environments: API conformance, determinism, actions, errors, rendering."""

import re
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from helpers import in_order, layer_kwargs
from hypothesis import given, settings
from hypothesis import strategies as st

import ghc_gym  # noqa: F401 - registers the envs
from ghc_gym.controller import QPSolveError, parse_hierarchy, transition_alpha
from ghc_gym.envs import HierarchyActions
from ghc_gym.envs.actions import PriorityParametrization
from ghc_gym.envs.registration import ENV_CLASSES, ENV_SPECS

ENV_IDS = sorted(ENV_SPECS)


def make(env_id, **kwargs):
    return gym.make(env_id, **kwargs)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_and_sb3_env_checkers_pass_without_warnings(env_id):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # The render check re-creates the env in every render mode, and "human" opens a viewer
        # window, which needs a display; rgb_array rendering is tested below.
        check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped, warn=True)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_make_vec(env_id):
    envs = gym.make_vec(env_id, num_envs=2)
    obs, _ = envs.reset(seed=3)
    assert obs.shape == (2, *envs.single_observation_space.shape)
    obs, reward, term, trunc, info = envs.step(envs.action_space.sample())
    assert obs.shape[0] == 2 and reward.shape == (2,) and np.all(np.isfinite(obs))
    envs.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_same_seed_and_actions_give_identical_observations(env_id):
    envs = [make(env_id) for _ in range(2)]
    envs[0].action_space.seed(7)
    actions = [envs[0].action_space.sample() for _ in range(200)]
    obs = [e.reset(seed=11)[0] for e in envs]
    np.testing.assert_array_equal(obs[0], obs[1])
    for a in actions:
        out = [e.step(a) for e in envs]
        np.testing.assert_array_equal(out[0][0], out[1][0])
        assert out[0][1] == out[1][1]
        if out[0][2] or out[0][3]:
            break
    # A different seed gives a different start.
    assert not np.array_equal(envs[0].reset(seed=12)[0], envs[1].reset(seed=11)[0])


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_bad_actions_raise_and_out_of_range_is_clipped(env_id):
    env = make(env_id, **layer_kwargs(env_id, action="priorities", transition_time=None))
    env.reset(seed=0)
    n = env.action_space.shape[0]
    with pytest.raises(ValueError, match="NaN or infinite"):
        env.step(np.full(n, np.nan))
    with pytest.raises(ValueError, match="NaN or infinite"):
        env.step(np.full(n, np.inf))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(n + 1))
    _, _, _, _, info = env.step(np.full(n, 3.0))
    assert info["action_clipped"] is True
    np.testing.assert_allclose(info["alpha"], env.unwrapped.parametrization.decode(np.ones(n)))
    _, _, _, _, info = env.step(np.zeros(n))
    assert info["action_clipped"] is False


def test_unknown_keyword_arguments_are_errors():
    with pytest.raises(TypeError, match="not_an_option"):
        make("ghc_gym/KukaPrioritySwitch-v1", not_an_option=1)
    with pytest.raises(TypeError, match="bogus"):
        make("ghc_gym/KukaForce-v1", bogus=2)
    with pytest.raises(ValueError, match="action_mode"):
        make("ghc_gym/KukaPrioritySwitch-v1", action_mode="torque")
    with pytest.raises(ValueError, match="controller"):
        make("ghc_gym/KukaPrioritySwitch-v1", controller="lqr")


@pytest.mark.parametrize("kind", ["pairwise", "full"])
@pytest.mark.parametrize("text", ["1>2>3", "3>2>1", "2>1>3", "1>3", "2>3", "1>2, 1>3", "1"])
def test_encode_action_round_trip(kind, text):
    env = make("ghc_gym/KukaPrioritySwitch-v1", parametrization=kind).unwrapped
    alpha = parse_hierarchy(text, 3)
    if alpha[2, 2] != 0:  # posture cannot be deleted
        with pytest.raises(ValueError, match="cannot be deleted"):
            env.encode_action(alpha)
        return
    env.reset(seed=0)
    _, _, _, _, info = env.step(env.encode_action(alpha))
    np.testing.assert_allclose(info["alpha"], alpha, atol=1e-6)
    np.testing.assert_allclose(env.alpha, alpha, atol=1e-6)


@settings(max_examples=40)
@given(st.lists(st.floats(0, 1), min_size=9, max_size=9))
def test_pairwise_parametrization_properties(values):
    p = PriorityParametrization(["a", "b", "c", "d"], "pairwise", [True, True, True, False])
    alpha = p.decode(np.array(values))
    off = ~np.eye(4, dtype=bool)
    np.testing.assert_allclose((alpha + alpha.T)[off], 1.0)
    assert np.all(alpha >= 0) and np.all(alpha <= 1) and alpha[3, 3] == 0
    np.testing.assert_allclose(p.decode(p.encode(alpha)), alpha, atol=1e-9)


def test_action_sizes():
    sizes = {}
    for kind in ("pairwise", "full"):
        for deletion in (True, False):
            env = make("ghc_gym/KukaPrioritySwitch-v1", parametrization=kind, allow_deletion=deletion)
            sizes[(kind, deletion)] = env.action_space.shape[0]
    assert sizes == {("pairwise", True): 5, ("pairwise", False): 3, ("full", True): 8, ("full", False): 6}


def test_transition_follows_eq15_per_tick_and_restarts_from_current_alpha():
    env = make("ghc_gym/KukaPrioritySwitch-v1", transition_time=0.5).unwrapped
    env.reset(seed=0, options={"hierarchy": "1>2>3"})
    a0, a1 = parse_hierarchy("1>2>3", 3), parse_hierarchy("2>1>3", 3)
    env.step(env.encode_action(a1))  # starts at t = 0
    np.testing.assert_allclose(
        env.alpha, transition_alpha(a0, a1, env.time - env.sim.dt, 0.0, 0.5), atol=1e-12
    )
    for _ in range(4):
        env.step(env.encode_action(a1))  # the same command continues the transition
    np.testing.assert_allclose(
        env.alpha, transition_alpha(a0, a1, env.time - env.sim.dt, 0.0, 0.5), atol=1e-12
    )
    middle = env.alpha
    t_restart = env.time
    env.step(env.encode_action(a0))  # a new command restarts from the current alpha
    expected = transition_alpha(middle, a0, env.time - env.sim.dt, t_restart, t_restart + 0.5)
    np.testing.assert_allclose(env.alpha, expected, atol=1e-9)
    for _ in range(30):
        env.step(env.encode_action(a0))
    np.testing.assert_allclose(env.alpha, a0, atol=1e-12)


def test_alpha_rate_mode_integrates_and_clips():
    env = make("ghc_gym/KukaPrioritySwitch-v1", action_mode="alpha_rate", max_rate=2.0).unwrapped
    env.reset(seed=0, options={"hierarchy": "1>2>3"})
    a = np.zeros(5, dtype=np.float32)
    a[0] = 1.0  # alpha[ee, elbow] rises at 2 per second: 0 -> 1 in 0.5 s
    _, _, _, _, info = env.step(a)
    np.testing.assert_allclose(info["alpha"][0, 1], 2.0 * env.dt, atol=1e-9)
    np.testing.assert_allclose(info["alpha"][1, 0], 1 - 2.0 * env.dt, atol=1e-9)
    for _ in range(30):
        _, _, _, _, info = env.step(a)
    assert info["alpha"][0, 1] == 1.0  # clipped to [0, 1]


def test_qp_failure_applies_documented_safe_torque(monkeypatch):
    env = make("ghc_gym/KukaPrioritySwitch-v1", preset="real").unwrapped
    env.reset(seed=0)

    def fail(*args, **kwargs):
        raise QPSolveError("forced failure", problem=None, solver="piqp")

    monkeypatch.setattr(env.controller, "compute", fail)
    _, _, _, _, info = env.step(env.encode_action("1>2>3"))
    assert info["fallback"] is True and info["fallback_ticks"] == env.control_substeps
    assert info["solver_status"].startswith("failed")
    tau = info["tau"]
    assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= env.sim.limits.tau_max)
    # Gravity compensation: the arm barely moves in 20 ms under gravity with the safe torque.
    assert np.abs(env.sim.v).max() < 0.05


@pytest.mark.parametrize("controller", ["hqp", "weighted"])
def test_baseline_controllers_take_the_same_actions(controller):
    env = make("ghc_gym/KukaPrioritySwitch-v1", controller=controller, targets="paper")
    _, info0 = env.reset(seed=0)
    for _ in range(25):
        obs, reward, term, trunc, info = env.step(env.unwrapped.encode_action("2>1>3"))
    assert np.all(np.isfinite(obs)) and info["solver_status"] == "optimal" and not info["fallback"]
    np.testing.assert_array_equal(info["alpha"], parse_hierarchy("2>1>3", 3))
    # The elbow, now on top, converges: over 0.5 s from rest the PD's slow pole (-1.6 1/s) leaves
    # at most ~e^-0.8 = 0.45 of a free error, a lagging start more; below 0.7 means it is tracked.
    assert info["task_errors"]["elbow"] < 0.7 * info0["task_errors"]["elbow"]


def test_hierarchy_actions_wrapper_is_discrete_and_switches():
    env = HierarchyActions(
        make("ghc_gym/KukaPrioritySwitch-v1"), ["1>2>3", "2>1>3", "3>2>1"], transition_time=0.0
    )
    assert env.action_space == gym.spaces.Discrete(3)
    env.reset(seed=0)
    _, _, _, _, info = env.step(1)
    np.testing.assert_allclose(info["alpha"], parse_hierarchy("2>1>3", 3))
    with pytest.raises(ValueError):
        env.step(3)


def test_hierarchy_actions_trains_with_dqn(tmp_path):
    from stable_baselines3 import DQN

    env = HierarchyActions(make("ghc_gym/KukaPrioritySwitch-v1", max_episode_steps=50), ["1>2>3", "2>1>3"])
    model = DQN("MlpPolicy", env, learning_starts=20, buffer_size=200, train_freq=4, seed=0, verbose=0)
    model.learn(total_timesteps=60)
    buffer = model.replay_buffer
    assert buffer.size() == 60
    stored = buffer.actions[:60].ravel()
    assert set(np.unique(stored)) <= {0, 1} and len(np.unique(stored)) == 2  # both hierarchies tried
    assert np.all(buffer.rewards[:60] <= 0.0)  # the env's rewards (negative weighted errors) were stored
    action, _ = model.predict(env.reset(seed=1)[0], deterministic=True)
    assert int(action) in (0, 1)


@pytest.mark.usefixtures("opengl")
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_rgb_array_rendering(env_id):
    env = make(env_id, render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert frame.std() > 5  # not a blank image
    env.close()


README = Path(__file__).resolve().parents[1] / "README.md"
ENVS_PAGE = Path(__file__).resolve().parents[1] / "docs" / "envs" / "index.md"


@pytest.mark.parametrize("path", [README, ENVS_PAGE], ids=["README", "docs/envs/index.md"])
def test_env_table_matches_registry(path):
    rows = {}
    for line in path.read_text().splitlines():
        m = re.match(r"\|\s*`(ghc_gym/\w+-v\d+)`\s*\|(.*)\|\s*$", line)
        if m:
            rows[m.group(1)] = [c.strip() for c in m.group(2).split("|")]
    assert sorted(rows) == ENV_IDS
    for env_id, cells in rows.items():
        tasks, action, obs, steps, rates = cells
        env = make(env_id)
        base = env.unwrapped
        assert tasks == ", ".join(base.task_names)
        space = env.action_space
        size = f"Discrete({space.n})" if hasattr(space, "n") else f"Box({space.shape[0]})"
        assert action == f"{base.action_layer.name}, {size}"
        assert int(obs) == env.observation_space.shape[0]
        max_steps = env.spec.max_episode_steps
        assert steps.startswith(f"{max_steps} ") and f"({max_steps * base.dt:g} s)" in steps
        assert rates == f"{1 / base.sim.dt:g} Hz / {1 / base.dt:g} Hz"


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_pickle_round_trip(env_id):
    import pickle

    # A non-default argument of the base class and one of each env's own.
    n = len(ENV_CLASSES[env_id]().task_names)
    backwards = ">".join(str(k) for k in range(n, 0, -1))  # "3>2>1"
    env = make(env_id, preset="real", control_substeps=10, initial_hierarchy=backwards).unwrapped
    clone = pickle.loads(pickle.dumps(env))
    assert clone.control_substeps == 10 and clone.preset == "real"
    assert clone.initial_hierarchy == backwards
    np.testing.assert_array_equal(clone.reset(seed=5)[0], env.reset(seed=5)[0])
    np.testing.assert_array_equal(clone.alpha, parse_hierarchy(backwards, n))


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_iiwa14_robot(env_id):
    env = make(env_id, robot="kuka_iiwa14", preset="real")
    obs, _ = env.reset(seed=0)
    for _ in range(3):
        obs, _, terminated, _, info = env.step(env.unwrapped.encode_action(in_order(env)))
    assert np.all(np.isfinite(obs)) and not terminated and not info["fallback"]


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_unknown_reset_options_are_errors(env_id):
    env = make(env_id)
    with pytest.raises(ValueError, match="bogus"):
        env.reset(seed=0, options={"bogus": 1})
    n = len(env.unwrapped.task_names)
    order = "2>1>" + ">".join(str(k) for k in range(3, n + 1))  # "2>1>3"
    _, info = env.reset(seed=0, options={"hierarchy": order})
    np.testing.assert_array_equal(info["alpha"], parse_hierarchy(order, n))


def test_docs_common_arguments_table_matches_signature():
    import inspect

    from ghc_gym.envs.base import GHCEnv

    params = inspect.signature(GHCEnv.__init__).parameters
    seen = 0
    for line in ENVS_PAGE.read_text().splitlines():
        m = re.match(r"\|\s*`(\w+)`\s*\|\s*([^|]+?)\s*\|", line)
        if not m or m.group(1) not in params:
            continue
        default = params[m.group(1)].default
        assert m.group(2).strip("`") == (
            repr(default).replace("'", '"') if isinstance(default, str) else str(default)
        )
        seen += 1
    assert seen >= 12
