"""The direct action layers: torque, joint targets through a PD, task targets under a fixed
hierarchy. Each is checked against the formula its docstring states, on the ticks it applies."""

import math

import gymnasium as gym
import numpy as np
import pytest
from helpers import record_torques

import ghc_gym  # noqa: F401
from ghc_gym.envs.direct_layers import DEFAULT_PD_FREQUENCY, joint_inertias


def test_torque_layer_scales_clips_reports_and_runs_no_qp(monkeypatch):
    env = gym.make("ghc_gym/KukaObstacle-v2", action="torque").unwrapped  # transition 0.1 s = a step
    env.reset(seed=0)
    monkeypatch.setattr(env.controller, "compute", lambda *a, **k: pytest.fail("the controller ran"))
    tau_max = env.sim.limits.tau_max
    ticks = record_torques(env)
    action = np.array([2.0, -0.25, 0.1, 0.0, 0.01, -0.01, 0.0], dtype=np.float32)  # the first is clipped
    _, _, terminated, truncated, info = env.step(action)
    assert info["action_clipped"] and not terminated and not truncated
    target = np.clip(action, -1, 1) * tau_max
    period = env.transition_time
    for t, tau in ticks:  # eq. 15's profile from zero to the command over the transition
        s = 0.5 - 0.5 * math.cos(math.pi * min(t / period, 1.0))
        np.testing.assert_allclose(tau, s * target, rtol=0, atol=1e-12)
    assert not env.step(np.clip(action, -1, 1))[-1]["action_clipped"]
    with pytest.raises(ValueError, match="encode|cannot command a hierarchy"):
        env.encode_action("1>2>3")
    for bad in (np.zeros(6), np.full(7, np.nan)):
        with pytest.raises(ValueError, match="action"):
            env.step(bad)


def test_torque_layer_ends_an_unsafe_episode_at_the_tick_and_keeps_the_observation_in_its_space():
    env = gym.make("ghc_gym/KukaObstacle-v1", action="torque").unwrapped  # 1.5 N m on a light wrist
    obs, _ = env.reset(seed=0)
    for _ in range(50):
        obs, reward, terminated, truncated, info = env.step(np.ones(7, dtype=np.float32))
        if terminated or truncated:
            break
    assert terminated and info["termination_reason"] == "joint velocity far beyond its bound"
    assert env.observation_space.contains(obs) and reward == env.failure_penalty
    assert isinstance(info["observation_clipped"], bool)


def test_joint_target_layer_holds_moves_by_its_speed_and_applies_the_nominal_pd():
    env = gym.make("ghc_gym/KukaObstacle-v2", action="joint_target", preset="real", transition_time=None)
    env = env.unwrapped
    obs, _ = env.reset(seed=1)
    layer = env.action_layer
    q0 = env.sim.q
    lim = env.sim.limits
    np.testing.assert_allclose(layer.q_target, q0)
    # kp and kd as documented: a critically damped oscillator with the apparent nominal inertia at q0
    inertia = 1.0 / np.diag(np.linalg.inv(env.controller.model.compute(q0, np.zeros(7)).mass_matrix))
    np.testing.assert_allclose(layer.kp, DEFAULT_PD_FREQUENCY**2 * inertia)
    np.testing.assert_allclose(layer.kd, 2 * DEFAULT_PD_FREQUENCY * inertia)
    ticks = record_torques(env)
    calls = []
    torque = layer.torque

    def spy(time, q, v, bias):
        calls.append((q.copy(), v.copy(), bias.copy()))
        return torque(time, q, v, bias)

    layer.torque = spy
    action = np.array([1.0, -1.0, 0.5, 0.0, 0.0, 0.0, 0.0], dtype=np.float32)
    obs, *_ = env.step(action)
    target = np.clip(q0 + action.astype(float) * layer.max_speed * env.dt, lim.q_min, lim.q_max)
    np.testing.assert_allclose(layer.q_target, target, atol=1e-12)
    (q, v, bias), (_, tau) = calls[-1], ticks[-1]
    np.testing.assert_allclose(bias, env.controller.model.compute(q, v).bias, atol=1e-12)  # nominal h
    expected = np.clip(layer.kp * (target - q) - layer.kd * v + bias, -lim.tau_max, lim.tau_max)
    np.testing.assert_allclose(tau, expected, atol=1e-12)
    # the observation holds the target scaled to the range
    scaled = env.observation_layout.read(obs, "q_target")
    np.testing.assert_allclose(scaled, (target - (lim.q_min + lim.q_max) / 2) / ((lim.q_max - lim.q_min) / 2))
    # with gravity on and a zero action the PD holds the posture (h compensated): drift < 0.01 rad
    env.reset(seed=1)
    q0 = env.sim.q
    for _ in range(20):
        env.step(np.zeros(7, dtype=np.float32))
    assert np.abs(env.sim.q - q0).max() < 0.01


@pytest.mark.parametrize("frequency, choice", [(3.0, "apparent"), (25.0, "apparent"), (25.0, "diagonal")])
def test_joint_target_frequency_sets_the_default_gains(frequency, choice):
    """``kp = w^2 I_j(q0)``, ``kd = 2 w I_j(q0)`` with ``w = frequency``; given gains win."""
    env = gym.make(
        "ghc_gym/KukaObstacle-v2",
        action="joint_target",
        action_options={"frequency": frequency, "inertia": choice},
    )
    env = env.unwrapped
    env.reset(seed=3)
    m = env.controller.model.compute(env.sim.q, env.sim.v).mass_matrix
    inertia = np.diag(m) if choice == "diagonal" else 1.0 / np.diag(np.linalg.inv(m))
    np.testing.assert_allclose(env.action_layer.kp, frequency**2 * inertia, rtol=1e-12)
    np.testing.assert_allclose(env.action_layer.kd, 2 * frequency * inertia, rtol=1e-12)
    given = gym.make(
        "ghc_gym/KukaObstacle-v2",
        action="joint_target",
        action_options={"frequency": frequency, "kp": 7.0, "inertia": choice},
    ).unwrapped
    given.reset(seed=3)
    np.testing.assert_array_equal(given.action_layer.kp, np.full(7, 7.0))
    np.testing.assert_allclose(given.action_layer.kd, 2 * frequency * inertia, rtol=1e-12)


def test_apparent_inertias_are_below_the_diagonal_and_keep_the_coupled_modes_within_2():
    """On the start postures ``M^-1 diag(I)`` has eigenvalues in ``(0, 2]`` for the apparent inertias
    (every eigenvalue of a positive definite matrix scaled to a unit diagonal of its inverse is
    positive, with 7 as the bound from the trace), against about 13 for ``M_jj``."""
    env = gym.make("ghc_gym/KukaObstacle-v2", action="joint_target").unwrapped
    worst = {"apparent": 0.0, "diagonal": 0.0}
    for seed in range(10):
        env.reset(seed=seed)
        m = env.controller.model.compute(env.sim.q, np.zeros(7)).mass_matrix
        for choice in worst:
            inertia = joint_inertias(m, choice)
            eig = np.linalg.eigvals(np.linalg.solve(m, np.diag(inertia))).real
            assert eig.min() > 0.0
            worst[choice] = max(worst[choice], eig.max())
        assert np.all(joint_inertias(m, "apparent") <= joint_inertias(m, "diagonal") * (1 + 1e-12))
    assert worst["apparent"] < 2.1 and worst["diagonal"] > 10.0


@pytest.mark.parametrize("choice, holds", [("apparent", True), ("diagonal", False)])
def test_the_apparent_inertia_pd_holds_a_zero_action_under_the_real_preset_where_the_diagonal_one_diverges(
    choice, holds
):
    """At the study's tuned 36 rad/s and 250 Hz, under gravity and the datasheet torque bounds: the
    diagonal ``M_jj`` gains' damping is past the explicit tick's stability on the coupled modes."""
    env = gym.make(
        "ghc_gym/KukaObstacle-v2",
        action="joint_target",
        preset="real",
        control_substeps=25,
        transition_time=0.1,
        action_options={"frequency": 36.27, "max_speed": 0.42, "inertia": choice},
    ).unwrapped
    env.reset(seed=500)
    q0 = env.sim.q
    for _ in range(20):  # 2 s
        _, _, terminated, _, info = env.step(np.zeros(7, dtype=np.float32))
        if terminated:
            break
    if holds:
        assert not terminated and np.abs(env.sim.q - q0).max() < 1e-3
    else:
        assert terminated and info["termination_reason"] == "joint velocity far beyond its bound"


def test_joint_target_targets_stay_in_the_position_range():
    env = gym.make("ghc_gym/KukaObstacle-v2", action="joint_target", action_options={"max_speed": 20.0})
    env = env.unwrapped
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.ones(7, dtype=np.float32))
    np.testing.assert_array_equal(env.action_layer.q_target, env.sim.limits.q_max)


def test_task_target_layer_with_no_offset_is_the_fixed_hierarchy():
    """Zero offsets: bit-identical to the priority layer holding the same hierarchy."""
    moved = gym.make("ghc_gym/KukaObstacle-v2", action="task_target", action_options={"hierarchy": "2>1>3"})
    fixed = gym.make("ghc_gym/KukaObstacle-v2", action="priorities", transition_time=0.0)
    a, _ = moved.reset(seed=4)
    b, _ = fixed.reset(seed=4, options={"hierarchy": "2>1>3"})
    hold = fixed.unwrapped.encode_action("2>1>3")
    own = [n for n in moved.unwrapped.observation_layout.names if n not in ("target_offset", "alpha")]
    for _ in range(15):
        a, ra, *_ = moved.step(np.zeros(3, dtype=np.float32))
        b, rb, *_ = fixed.step(hold)
        assert ra == rb
        for name in own:
            np.testing.assert_array_equal(
                moved.unwrapped.observation_layout.read(a, name),
                fixed.unwrapped.observation_layout.read(b, name),
            )


def test_task_target_layer_moves_the_controllers_target_only_during_the_tick():
    env = gym.make("ghc_gym/KukaObstacle-v2", action="task_target", transition_time=0.0).unwrapped
    env.reset(seed=2)
    task = env.tasks[env.task_names.index("ee")]
    nominal = task.target.copy()
    seen = []
    compute = env.controller.compute

    def spy(*args, **kwargs):
        seen.append(task.target.copy())
        return compute(*args, **kwargs)

    env.controller.compute = spy
    action = np.array([1.0, -0.5, 0.0], dtype=np.float32)
    _, _, _, _, info = env.step(action)
    offset = action * env.action_layer.max_offset
    for target in seen:
        np.testing.assert_allclose(target, nominal + offset, atol=1e-15)
    np.testing.assert_array_equal(task.target, nominal)  # restored: errors and reward use the env's
    q = env.sim.q
    tip = env.controller.model.compute(q, np.zeros_like(q)).frames["ee"].position
    assert math.isclose(info["task_errors"]["ee"], float(np.linalg.norm(tip - nominal)), rel_tol=1e-9)
    assert env.task_names == ("avoid", "ee", "posture")
    assert env.action_layer.hierarchy == "2>1>3"  # the moved task on top, the others in order


@pytest.mark.parametrize(
    "options, error, match",
    [
        ({"task": "nope"}, ValueError, "task"),
        ({"hierarchy": "1>2"}, ValueError, "hierarchy"),  # deletes posture
        ({"hierarchy": "1>4>2"}, ValueError, "hierarchy"),  # no task 4
        ({"max_offset": -0.1}, ValueError, "max_offset"),
        ({"bogus": 1}, TypeError, "bogus"),
    ],
)
def test_task_target_options_are_checked(options, error, match):
    with pytest.raises(error, match=match):
        gym.make("ghc_gym/KukaObstacle-v2", action="task_target", action_options=options)


@pytest.mark.parametrize(
    "options, error, match",
    [
        ({"kp": -1.0}, ValueError, "kp"),
        ({"kd": [1.0, 2.0]}, TypeError, "kd"),
        ({"max_speed": 0.0}, ValueError, "max_speed"),
        ({"frequency": 0.0}, ValueError, "frequency"),
        ({"frequency": 200.0}, ValueError, "frequency"),  # 0.8 per 4 ms tick: past the margin
        ({"frequency": "fast"}, TypeError, "frequency"),
        ({"inertia": "full"}, ValueError, "inertia"),
        ({"transition_time": 0.1}, ValueError, "must not repeat"),
    ],
)
def test_joint_target_options_are_checked(options, error, match):
    with pytest.raises(error, match=match):
        gym.make("ghc_gym/KukaObstacle-v2", action="joint_target", action_options=options)


def test_the_hierarchy_layers_dwell_time_holds_a_switch_back_and_says_so():
    env = gym.make("ghc_gym/KukaObstacle-v2", dwell_time=0.3).unwrapped  # a decision every 0.1 s
    env.reset(seed=0)
    layer = env.action_layer
    held = []
    for a in [1, 2, 2, 2, 3, 3, 1]:
        held.append(env.step(a)[-1]["action_clipped"])
        if not held[-1]:
            assert layer.encode(layer._alpha_to) == a
    # t = 0: switch; 0.1, 0.2: held; 0.3: switch; 0.4, 0.5: held; 0.6: switch
    assert held == [False, True, True, False, True, True, False]
    with pytest.raises(ValueError, match="dwell_time"):
        gym.make("ghc_gym/KukaObstacle-v2", dwell_time=-1.0)
    with pytest.raises(TypeError, match="dwell_time"):
        gym.make("ghc_gym/KukaObstacle-v2", action="priorities", dwell_time=0.2)


@pytest.mark.parametrize("action", ["torque", "joint_target", "task_target"])
def test_a_direct_layers_ramp_needs_two_ticks_per_step(action):
    """Every action restarts the ramp and a step's first tick applies its start."""
    env = gym.make("ghc_gym/KukaObstacle-v2", action=action, control_substeps=2, transition_time=0.008)
    layer = env.unwrapped.action_layer
    env.reset(seed=0)
    start = layer._command.copy()
    applied = []
    for _ in range(3):  # the ramp's start at each step's first tick: two ticks are needed to move
        env.step(np.full(env.action_space.shape, 0.5, dtype=np.float32))
        applied.append(layer._command.copy())
    assert np.abs(applied[-1] - start).max() > 1e-3
    # one tick per step: refused by name, as every setter and the state's restore
    with pytest.raises(ValueError, match="transition_time must be 0 with one control tick per step"):
        gym.make("ghc_gym/KukaObstacle-v2", action=action, control_substeps=1)
    one = gym.make("ghc_gym/KukaObstacle-v2", action=action, control_substeps=1, transition_time=0.0)
    one.reset(seed=0)
    before = one.unwrapped.action_layer._command.copy()
    one.step(np.full(one.action_space.shape, 0.5, dtype=np.float32))
    layer = one.unwrapped.action_layer
    np.testing.assert_array_equal(layer._command, layer._to)  # the command acted at once
    assert np.abs(layer._to - before).max() > 1e-3
    with pytest.raises(ValueError, match="transition_time must be 0"):
        layer.transition_time = 0.004
    state = one.unwrapped.get_state()
    state["action"]["transition_time"] = 0.004
    with pytest.raises(ValueError, match="transition_time must be 0"):
        one.unwrapped.set_state(state)


def test_held_priorities_advance_a_transition_at_one_tick_per_step():
    """The priority layer continues a transition while its action is held (the experiments' use)."""
    env = gym.make("ghc_gym/KukaObstacle-v2", action="priorities", control_substeps=1, transition_time=0.04)
    env.reset(seed=0)
    action = np.ones(env.action_space.shape, dtype=np.float32)
    alphas = []
    for _ in range(12):  # 48 ms: past the 40 ms transition
        env.step(action)
        alphas.append(env.unwrapped.alpha.copy())
    target = env.unwrapped.action_layer._alpha_to
    assert np.abs(alphas[0] - target).max() > 0.1  # the first tick applies the start
    np.testing.assert_allclose(alphas[-1], target, atol=1e-12)  # reached while held


def test_a_zero_torque_runs_to_the_limit_where_a_small_constant_one_fails_at_once():
    """On the paper preset (no gravity, light wrist) holding still is safe, 0.3 N m on every joint
    is not: the torque layer's tuning found no policy better than the failure penalty."""
    env = gym.make("ghc_gym/KukaObstacle-v2", action="torque")
    returns = []
    for seed in (500, 501, 502):
        env.reset(seed=seed)
        total, steps, done = 0.0, 0, False
        while not done:
            _, reward, terminated, truncated, info = env.step(np.zeros(7, dtype=np.float32))
            total, steps, done = total + reward, steps + 1, terminated or truncated
        assert steps == env.spec.max_episode_steps and "termination_reason" not in info
        returns.append(total)
    penalty = env.unwrapped.failure_penalty
    assert max(returns) < 0.0 and min(returns) > 0.2 * penalty  # 5x better than failing
    env.reset(seed=500)
    *_, terminated, _, info = env.step(np.full(7, 0.2, dtype=np.float32))
    assert terminated and info["termination_reason"] == "joint velocity far beyond its bound"


@pytest.mark.parametrize("seed", [0, 1])
def test_the_switch_cost_charges_each_switch_and_changes_nothing_else(seed):
    cost = 0.75
    plain = gym.make("ghc_gym/KukaObstacle-v2").unwrapped
    charged = gym.make("ghc_gym/KukaObstacle-v2", action_options={"switch_cost": cost}).unwrapped
    plain.reset(seed=seed)
    charged.reset(seed=seed)
    rng = np.random.default_rng(seed)
    # Runs of equal choices, so that some steps switch and some do not.
    actions = np.repeat(rng.integers(0, plain.action_space.n, 12), rng.integers(1, 4, 12))
    switches = 0
    for a in actions:
        before = charged.action_layer.encode(charged.action_layer._alpha_to)
        obs_p, r_p, *_, info_p = plain.step(a)
        obs_c, r_c, *_, info_c = charged.step(a)
        assert info_c["switched"] == info_p["switched"] == (int(a) != before)
        switches += info_c["switched"]
        np.testing.assert_array_equal(obs_c, obs_p)  # the cost is in the reward only
        assert "switch" not in info_p["reward_terms"]
        assert info_c["reward_terms"]["switch"] == (-cost if info_c["switched"] else 0.0)
        assert r_c == pytest.approx(r_p + info_c["reward_terms"]["switch"], abs=1e-12)
    assert 0 < switches < len(actions)
    # An episode that ends early pays the lowest reward a step can pay, the switch included.
    assert charged.failure_penalty == pytest.approx(plain.failure_penalty - cost * plain.episode_limit)


def test_a_switch_held_back_by_the_dwell_time_costs_nothing():
    env = gym.make("ghc_gym/KukaObstacle-v2", dwell_time=0.3, action_options={"switch_cost": 1.0}).unwrapped
    env.reset(seed=0)
    paid = []
    for a in [1, 2, 2, 2, 3, 3, 1]:
        info = env.step(a)[-1]
        paid.append(info["reward_terms"]["switch"])
        assert info["switched"] == (not info["action_clipped"])
    # t = 0: switch; 0.1, 0.2: held; 0.3: switch; 0.4, 0.5: held; 0.6: switch
    assert paid == [-1.0, 0.0, 0.0, -1.0, 0.0, 0.0, -1.0]


def test_the_jerk_term_charges_the_steps_jerk_and_changes_nothing_else():
    w = 0.01
    plain = gym.make("ghc_gym/KukaObstacle-v2").unwrapped
    charged = gym.make("ghc_gym/KukaObstacle-v2", jerk_weight=w).unwrapped
    plain.reset(seed=3)
    charged.reset(seed=3)
    rng = np.random.default_rng(3)
    charged_steps = 0
    for a in rng.integers(0, plain.action_space.n, 15):
        obs_p, r_p, *_, info_p = plain.step(a)
        obs_c, r_c, *_, info_c = charged.step(a)
        np.testing.assert_array_equal(obs_c, obs_p)
        assert info_c["jerk"] == info_p["jerk"] and "jerk" not in info_p["reward_terms"]
        term = info_c["reward_terms"]["jerk"]
        assert term == pytest.approx(-w * min(info_c["jerk"], 1000.0), rel=1e-12)
        assert r_c == pytest.approx(r_p + term, abs=1e-12)
        charged_steps += term < 0.0
    assert charged_steps > 5  # random switches make jerk in most steps
    assert charged.failure_penalty == pytest.approx(plain.failure_penalty - w * 1000.0 * plain.episode_limit)
