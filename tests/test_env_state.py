"""get_state/set_state continue bit-identically; failures end episodes as documented."""

import pickle

import gymnasium as gym
import numpy as np
import pytest
from helpers import in_order, layer_kwargs

import ghc_gym  # noqa: F401 - registers the envs
from ghc_gym.controller import QPSolveError
from ghc_gym.envs import HierarchyActions
from ghc_gym.envs.registration import ENV_SPECS

ENV_IDS = sorted(ENV_SPECS)


def _make(env_id, **kwargs):
    return gym.make(env_id, **kwargs).unwrapped


def _actions(env, n, seed=1):
    rng = np.random.default_rng(seed)
    return [rng.uniform(-1, 1, env.action_space.shape).astype(np.float32) for _ in range(n)]


def _run(env, actions):
    out = []
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        out.append((obs.copy(), reward, terminated, truncated, info["task_errors"], info["tau"].copy()))
    return out


def _assert_identical(first, second):
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[5], b[5])
        assert a[1:5] == b[1:5]


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("action_mode", ["alpha", "alpha_rate"])
def test_set_state_continues_bit_identically(env_id, action_mode):
    if action_mode == "alpha":
        kwargs = layer_kwargs(env_id, action="priorities", transition_time=0.3)
    else:
        kwargs = layer_kwargs(env_id, action="priority_rates")
    env = _make(env_id, **kwargs)
    env.reset(seed=3)
    # The force env touches the table after ~2.2 s under 1>2>3: its contact hysteresis and force
    # integrator are then part of the state.
    contact = "Force" in env_id and action_mode == "alpha"
    lead = [env.encode_action(in_order(env))] * 115 if contact else _actions(env, 4, 0)
    _run(env, lead)
    state = env.get_state()
    if contact:
        assert state["tasks"]["ee"]["in_contact"] == ("value", True)
    later = _actions(env, 6)
    recorded = _run(env, later)
    env.set_state(state)
    _assert_identical(recorded, _run(env, later))
    # Through pickle, into a fresh env constructed with the same arguments.
    clone = pickle.loads(pickle.dumps(env))
    clone.reset(seed=123)
    clone.set_state(pickle.loads(pickle.dumps(state)))
    _assert_identical(recorded, _run(clone, later))


def test_set_state_applies_edited_entries_and_checks_its_input():
    env = _make("ghc_gym/KukaPrioritySwitch-v1")
    env.reset(seed=0)
    state = env.get_state()
    state["qpos"] = state["qpos"] + 0.1
    env.set_state(state)
    np.testing.assert_array_equal(env.sim.q, state["qpos"])
    with pytest.raises(TypeError, match="state"):
        env.set_state([1, 2])
    with pytest.raises(ValueError, match="KukaObstacleEnv"):
        env.set_state(_make("ghc_gym/KukaObstacle-v1").get_state())
    with pytest.raises(ValueError, match="missing"):
        env.set_state({"qpos": state["qpos"]})


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_unstable_simulation_ends_truncated_with_the_penalty(env_id):
    env = _make(env_id)
    env.reset(seed=0, options={"qvel": np.full(env.robot.n_joints, 1e6)})
    obs, reward, terminated, truncated, info = env.step(env.encode_action(in_order(env)))
    assert truncated and not terminated
    reason = info["termination_reason"]
    assert "unstable simulation" in reason and "mjWARN_BADQACC" in reason
    assert reward == env.failure_penalty < 0 and info["reward_terms"] == {"failure": reward}
    # The state before the blow-up is returned, not MuJoCo's reset state.
    np.testing.assert_array_equal(env.sim.v, np.full(env.robot.n_joints, 1e6))
    assert np.all(np.isfinite(obs))


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_unsafe_termination_pays_the_penalty(env_id):
    env = _make(env_id, preset="paper")
    v = np.zeros(env.robot.n_joints)
    v[0] = 4.0 * env.sim.limits.v_max[0]  # far past the bound, but a stable simulation
    env.reset(seed=0, options={"qvel": v})
    _, reward, terminated, truncated, info = env.step(env.encode_action(in_order(env)))
    assert terminated and not truncated and "velocity" in info["termination_reason"]
    assert reward == env.failure_penalty


def test_failure_penalty_is_the_worst_step_reward_over_the_episode_limit():
    assert _make("ghc_gym/KukaPrioritySwitch-v1").failure_penalty == -10.0 * 2500
    assert _make("ghc_gym/KukaLemniscate-v1").failure_penalty == -10.0 * 2500
    assert _make("ghc_gym/KukaForce-v1").failure_penalty == pytest.approx(-10.0 * 2.1 * 500)
    assert _make("ghc_gym/KukaObstacle-v1").failure_penalty == pytest.approx(-(10.0 * 1.05 + 50.0) * 1000)
    from ghc_gym.envs import KukaForceEnv

    assert KukaForceEnv().failure_penalty == pytest.approx(-10500.0)  # unregistered use: the registered limit


def _fail(*args, **kwargs):
    raise QPSolveError("forced failure", problem=None, solver="piqp")


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_fallback_limit_truncates(env_id, monkeypatch):
    env = _make(env_id, control_substeps=20, max_fallback_ticks=50)  # 20 ticks per step
    env.reset(seed=0)
    monkeypatch.setattr(env.controller, "compute", _fail)
    a = env.encode_action(in_order(env))
    for _ in range(2):
        _, _, terminated, truncated, info = env.step(a)
        assert info["fallback_ticks"] == 20 and not (terminated or truncated)
    _, reward, terminated, truncated, info = env.step(a)
    assert truncated and not terminated and reward == env.failure_penalty
    assert "51 consecutive control ticks" in info["termination_reason"]
    assert info["fallback_ticks"] == 10  # the 51st failure ends the episode before it is simulated


def test_a_solved_tick_restarts_the_fallback_count(monkeypatch):
    env = _make("ghc_gym/KukaPrioritySwitch-v1", max_fallback_ticks=30)
    env.reset(seed=0)
    compute = env.controller.compute
    calls = iter(range(10**6))

    def sometimes(*args, **kwargs):
        if next(calls) % 25 == 24:  # one solve in 25
            return compute(*args, **kwargs)
        raise QPSolveError("forced failure", problem=None, solver="piqp")

    monkeypatch.setattr(env.controller, "compute", sometimes)
    for _ in range(10):
        _, _, terminated, truncated, info = env.step(env.encode_action(in_order(env)))
        assert not (terminated or truncated) and info["fallback"]


def test_real_solver_failures_truncate_and_strict_raises():
    options = {"solver_options": {"max_iter": 1}}
    env = _make("ghc_gym/KukaPrioritySwitch-v1", controller_options=options, max_fallback_ticks=5)
    env.reset(seed=0)
    _, reward, _, truncated, info = env.step(env.encode_action(in_order(env)))
    assert truncated and reward == env.failure_penalty
    assert "max_fallback_ticks=5" in info["termination_reason"]
    strict = _make("ghc_gym/KukaPrioritySwitch-v1", controller_options=options, strict=True)
    strict.reset(seed=0)
    with pytest.raises(QPSolveError, match="strict=True"):
        strict.step(strict.encode_action(in_order(strict)))


def test_hierarchy_actions_transition_time_survives_pickling():
    env = HierarchyActions(
        gym.make("ghc_gym/KukaPrioritySwitch-v1"), ["1>2>3", "2>1>3"], transition_time=0.25
    )
    clone = pickle.loads(pickle.dumps(env))
    assert clone.unwrapped.transition_time == 0.25
    with pytest.raises(ValueError, match="transition_time"):
        env.unwrapped.transition_time = -1.0
