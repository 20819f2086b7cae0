"""Model mismatch, sensor noise and actuation delay: what changes, what must not, and the state."""

import pickle

import gymnasium as gym
import numpy as np
import pinocchio as pin
import pytest
from helpers import play, record_torques

import ghc_gym  # noqa: F401
from ghc_gym.envs.conditions import Conditions

ALL_ON = {
    "mass_mismatch": 0.3,
    "joint_damping": 0.2,
    "joint_friction": 0.05,
    "tip_mass": 0.5,
    "q_noise": 0.002,
    "v_noise": 0.02,
    "delay": 0.008,
}


def _links(env):
    model = env.sim.model
    return [int(model.jnt_bodyid[model.joint(f"joint{j + 1}").id]) for j in range(7)]


@pytest.mark.parametrize("env_id", ["ghc_gym/KukaObstacle-v2", "ghc_gym/KukaCrossing-v1"])
def test_zero_conditions_are_bit_identical_to_none(env_id):
    zeros = {k: 0.0 for k in ALL_ON}
    env, off = gym.make(env_id), gym.make(env_id, **zeros)
    actions = [k % env.action_space.n for k in range(12)]
    (a, info_a), (b, info_b) = play(env, actions, 3), play(off, actions, 3)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert "conditions" not in info_a and "conditions" not in info_b


def test_condition_draws_leave_the_scene_draws_alone():
    plain = gym.make("ghc_gym/KukaCrossing-v1").unwrapped
    varied = gym.make("ghc_gym/KukaCrossing-v1", **ALL_ON).unwrapped
    own = [n for n in plain.observation_layout.names if n not in ("q", "v") and not n.startswith("error_")]
    for seed in (0, 7, 123):
        a, _ = plain.reset(seed=seed)
        b, info = varied.reset(seed=seed)
        for name in own:  # sphere paths, targets, phase: the same under every condition
            np.testing.assert_array_equal(
                plain.observation_layout.read(a, name), varied.observation_layout.read(b, name)
            )
        assert plain.np_random.bit_generator.state == varied.np_random.bit_generator.state
        np.testing.assert_array_equal(plain.sim.q, varied.sim.q)  # the true start posture too
        factors = np.array(info["conditions"]["mass_factors"])
        assert factors.shape == (7,) and np.all(np.abs(factors - 1.0) <= 0.3)
    first = varied.reset(seed=5)[1]["conditions"]["mass_factors"]
    assert varied.reset(seed=5)[1]["conditions"]["mass_factors"] == first
    assert varied.reset(seed=6)[1]["conditions"]["mass_factors"] != first


def test_mujoco_changes_and_the_controller_keeps_its_nominal_model():
    nominal = gym.make("ghc_gym/KukaObstacle-v2", preset="real").unwrapped
    env = gym.make("ghc_gym/KukaObstacle-v2", preset="real", mass_mismatch=0.3, tip_mass=1.0).unwrapped
    _, info = env.reset(seed=2)
    links = _links(env)
    factors = np.array(info["conditions"]["mass_factors"])
    np.testing.assert_allclose(env.sim.model.body_mass[links], nominal.sim.model.body_mass[links] * factors)
    np.testing.assert_allclose(
        env.sim.model.body_inertia[links], nominal.sim.model.body_inertia[links] * factors[:, None]
    )
    assert env.sim.model.body("tip_mass").mass[0] == 1.0
    # the controller's (Pinocchio) model: the same masses as the env's without conditions
    masses = [i.mass for i in env.controller.model.model.inertias]
    assert masses == [i.mass for i in nominal.controller.model.model.inertias]
    np.testing.assert_allclose(masses[1:], nominal.sim.model.body_mass[links], rtol=1e-9)
    # and MuJoCo's gravity torques differ from the controller's by the load
    q = nominal.sim.q
    g_mj = env.sim.bias
    g_pin = pin.computeGeneralizedGravity(env.controller.model.model, env.controller.model.data, q)
    assert np.abs(g_mj - g_pin).max() > 0.5
    np.testing.assert_allclose(nominal.sim.bias, g_pin, atol=1e-6)


def test_damping_and_friction_are_added_to_every_joint():
    env = gym.make("ghc_gym/KukaObstacle-v2", joint_damping=0.3, joint_friction=0.1).unwrapped
    dofs = [int(env.sim.model.body_dofadr[b]) for b in _links(env)]
    np.testing.assert_array_equal(env.sim.model.dof_damping[dofs], 0.3)
    np.testing.assert_array_equal(env.sim.model.dof_frictionloss[dofs], 0.1)


def test_noise_reaches_the_controller_and_the_observation_not_the_reward():
    sigma_q, sigma_v = 0.01, 0.05
    env = gym.make("ghc_gym/KukaObstacle-v2", q_noise=sigma_q, v_noise=sigma_v).unwrapped
    env.reset(seed=0)
    seen = []
    compute = env.controller.compute

    def spy(q, v, *args, **kwargs):
        seen.append((np.array(q) - env.sim.q, np.array(v) - env.sim.v))
        return compute(q, v, *args, **kwargs)

    env.controller.compute = spy
    dq_obs = []
    for k in range(20):
        obs, _, _, _, info = env.step(k % 8)
        dq_obs.append(env.observation_layout.read(obs, "q") - env.sim.q)
        q = env.sim.q
        tip = env.controller.model.compute(q, np.zeros(7)).frames["ee"].position
        true_error = np.linalg.norm(tip - env.tasks[1].target)
        assert info["task_errors"]["ee"] == pytest.approx(true_error, rel=1e-9)  # the true state
    dq = np.array([d[0] for d in seen])
    dv = np.array([d[1] for d in seen])
    # 25 ticks x 20 steps x 7 joints: the sample std is within 10 % of sigma (n = 3500)
    assert dq.std() == pytest.approx(sigma_q, rel=0.1) and dv.std() == pytest.approx(sigma_v, rel=0.1)
    assert np.array(dq_obs).std() == pytest.approx(sigma_q, rel=0.25)  # n = 140


def test_delay_applies_each_command_that_many_ticks_later():
    env = gym.make("ghc_gym/KukaObstacle-v1", action="torque", delay=0.005).unwrapped  # 1 kHz: 5 ticks
    env.reset(seed=0)
    assert env.conditions.delay_ticks == 5
    ticks = record_torques(env)
    first = np.array([0.3, -0.2, 0.1, 0.0, 0.0, 0.0, 0.0], dtype=np.float32)
    second = -first
    env.step(first)
    env.step(second)
    applied = [tau for _, tau in ticks]
    tau_max = env.sim.limits.tau_max
    np.testing.assert_allclose(np.array(applied[:20]), np.tile(first * tau_max, (20, 1)), atol=1e-12)
    np.testing.assert_allclose(np.array(applied[20:25]), np.tile(first * tau_max, (5, 1)), atol=1e-12)
    np.testing.assert_allclose(np.array(applied[25:40]), np.tile(second * tau_max, (15, 1)), atol=1e-12)


def test_a_delay_between_ticks_blends_the_two_commands_it_falls_between():
    env = gym.make("ghc_gym/KukaObstacle-v2", action="torque", transition_time=0.0, delay=0.005).unwrapped
    env.reset(seed=0)  # 250 Hz: 1.25 ticks
    assert env.conditions.delay_ticks == pytest.approx(1.25)
    ticks = record_torques(env)
    first = np.array([0.3, -0.2, 0.1, 0.0, 0.0, 0.0, 0.0], dtype=np.float32)
    env.step(first)
    env.step(-first)  # 25 ticks each: tick 25 is the first of the second command
    applied = [tau for _, tau in ticks]
    a, b = first * env.sim.limits.tau_max, -first * env.sim.limits.tau_max
    np.testing.assert_allclose(applied[25], a, atol=1e-12)  # 1.25 ticks later: still the first
    np.testing.assert_allclose(applied[26], 0.25 * a + 0.75 * b, atol=1e-12)
    np.testing.assert_allclose(applied[27], b, atol=1e-12)


def test_state_with_every_condition_continues_bit_identically():
    env = gym.make("ghc_gym/KukaObstacle-v2", **ALL_ON).unwrapped
    clone = pickle.loads(pickle.dumps(env))
    env.reset(seed=4)
    for a in (1, 2, 3):
        env.step(a)
    state = pickle.loads(pickle.dumps(env.get_state()))
    assert len(state["conditions"]["queue"]) == env.conditions.delay_ticks == 2
    ahead = [env.step(a) for a in (4, 5, 0, 6)]
    clone.reset(seed=77)
    clone.set_state(state)
    for a, expected in zip((4, 5, 0, 6), ahead, strict=True):
        got = clone.step(a)
        np.testing.assert_array_equal(got[0], expected[0])
        assert got[1] == expected[1]


@pytest.mark.parametrize(
    "name, value, error",
    [
        ("mass_mismatch", 0.95, ValueError),
        ("mass_mismatch", -0.1, ValueError),
        ("joint_damping", -1.0, ValueError),
        ("tip_mass", float("nan"), ValueError),
        ("q_noise", "small", TypeError),
        ("delay", 2.0, ValueError),
    ],
)
def test_bad_conditions_raise_naming_the_argument(name, value, error):
    with pytest.raises(error, match=name):
        gym.make("ghc_gym/KukaObstacle-v2", **{name: value})
    with pytest.raises(error, match=name):
        Conditions(**{name: value})
