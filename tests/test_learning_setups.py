"""The learning set-ups: the -v2 ids, the per-tick smoothness measures and KukaCrossing.

The torque-rate term and the jerk are recomputed here from the torques and accelerations of every
control tick, recorded by hand, and compared with what the env reports; the crossing env's
clearances are compared with a capsule distance written out plainly.
"""

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import ghc_gym  # noqa: F401
from ghc_gym.envs import KukaCrossingEnv
from ghc_gym.envs.crossing import CROSSING_HIERARCHIES, OBSTACLE_RADIUS
from ghc_gym.envs.registration import ENV_KWARGS, ENV_VERSIONS, LATEST_IDS, LEARNING_SETUP
from ghc_gym.envs.smoothness import MAX_TORQUE_RATE_TERM
from ghc_gym.training.policies import ScriptedPolicy

LEARNING_IDS = [e for e, v in ENV_VERSIONS.items() if v.kwargs.get("control_substeps") == 25]


def test_the_learning_ids_register_the_learning_set_up_and_last_as_long_as_v1():
    assert set(LEARNING_IDS) == {
        "ghc_gym/KukaPrioritySwitch-v2",
        "ghc_gym/KukaPrioritySwitchRandom-v1",
        "ghc_gym/KukaLemniscate-v2",
        "ghc_gym/KukaForce-v2",
        "ghc_gym/KukaObstacle-v2",
        "ghc_gym/KukaCrossing-v1",
    }
    assert set(LATEST_IDS) == set(LEARNING_IDS)
    for env_id in LEARNING_IDS:
        env = gym.make(env_id)
        base = env.unwrapped
        for key, value in LEARNING_SETUP.items():
            assert ENV_KWARGS[env_id][key] == value
        assert base.sim.dt == 0.004 and base.dt == pytest.approx(0.1)
        assert base.action_layer.name == "hierarchies" and base.transition_time == 0.1
        assert base.torque_rate_weight == LEARNING_SETUP["torque_rate_weight"]
        cls = ENV_VERSIONS[env_id].cls
        # the same duration as the class defaults (1 kHz control, 20 ms decisions)
        duration = cls.default_episode_steps * 0.02
        assert env.spec.max_episode_steps * base.dt == pytest.approx(duration)
        assert base.action_space.n == len(base.hierarchy_choices)
    assert gym.make("ghc_gym/KukaPrioritySwitchRandom-v1").unwrapped.phase_hierarchies == "random"


def test_another_layer_on_a_learning_id_drops_the_registered_transition_when_asked():
    env = gym.make("ghc_gym/KukaObstacle-v2", action="priorities")
    assert env.action_space.shape == (5,) and env.unwrapped.transition_time == 0.1
    with pytest.raises(TypeError, match="transition_time=None"):
        gym.make("ghc_gym/KukaObstacle-v2", action="priority_rates")
    rates = gym.make("ghc_gym/KukaObstacle-v2", action="priority_rates", transition_time=None)
    assert rates.unwrapped.action_layer.name == "priority_rates"


def _recording(env, monkeypatch):
    """Record the torque applied and the acceleration of every control tick."""
    sim = env.unwrapped.sim
    ticks = []
    original = type(sim).step

    def step(self, tau):
        original(self, tau)
        ticks.append((np.clip(np.asarray(tau, float), -sim.limits.tau_max, sim.limits.tau_max), self.qacc))

    monkeypatch.setattr(type(sim), "step", step)
    return ticks


@pytest.mark.parametrize("env_id", ["ghc_gym/KukaObstacle-v2", "ghc_gym/KukaPrioritySwitch-v2"])
def test_torque_rate_term_and_jerk_are_those_of_the_control_ticks(env_id, monkeypatch):
    env = gym.make(env_id)
    base = env.unwrapped
    ticks = _recording(env, monkeypatch)
    env.reset(seed=4)
    env.action_space.seed(4)
    tau_max, dt, w = base.sim.limits.tau_max, base.sim.dt, base.torque_rate_weight
    previous = None
    for _ in range(6):
        start = len(ticks)
        _, reward, _, _, info = env.step(env.action_space.sample())
        mine = ticks[start - 1 if previous is not None else start :]  # the step's ticks and the one before
        rates = [(b[0] - a[0]) / tau_max / dt for a, b in zip(mine, mine[1:], strict=False)]
        variation = sum(float(np.abs(r).sum()) * dt for r in rates)
        jerk = sum(float(np.abs(b[1] - a[1]).sum()) for a, b in zip(mine, mine[1:], strict=False))
        rms = math.sqrt(np.mean([float(r @ r) for r in rates]))
        assert info["torque_variation"] == pytest.approx(variation, rel=1e-9)
        assert info["jerk"] == pytest.approx(jerk, rel=1e-9)
        assert info["torque_rate"] == pytest.approx(rms, rel=1e-9)
        term = info["reward_terms"]["torque_rate"]
        assert term == pytest.approx(-w * min(variation, MAX_TORQUE_RATE_TERM), rel=1e-9)
        assert reward == pytest.approx(sum(info["reward_terms"].values()), rel=1e-12)
        previous = mine[-1]
    assert len(ticks) == 6 * 25


def test_the_first_tick_after_a_reset_has_no_torque_rate():
    env = gym.make("ghc_gym/KukaObstacle-v2", control_substeps=1)
    env.reset(seed=0)
    _, _, _, _, info = env.step(0)
    assert info["torque_variation"] == 0.0 and info["jerk"] == 0.0
    _, _, _, _, info = env.step(0)
    assert info["torque_variation"] > 0.0
    env.reset(seed=0)  # forgets the last tick of the previous episode
    _, _, _, _, info = env.step(0)
    assert info["torque_variation"] == 0.0


def test_v1_ids_have_no_torque_rate_term_and_the_penalty_counts_it_on_v2():
    v1 = gym.make("ghc_gym/KukaObstacle-v1")
    v1.reset(seed=0)
    assert "torque_rate" not in v1.step(v1.action_space.sample())[4]["reward_terms"]
    v2 = gym.make("ghc_gym/KukaObstacle-v2").unwrapped
    v1u = v1.unwrapped
    worst_v1 = v1u.failure_penalty / v1u.episode_limit
    assert v2.failure_penalty == pytest.approx((worst_v1 - 0.03 * MAX_TORQUE_RATE_TERM) * v2.episode_limit)


def test_the_term_changes_the_rules_return_by_at_most_two_percent():
    """Selection seeds only: the term charges the tuned obstacle rule ~1.5 % of its return."""
    env = gym.make("ghc_gym/KukaObstacle-v2")
    policy = ScriptedPolicy(env, near=0.2)
    total, term = 0.0, 0.0
    for seed in (500, 501):
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            obs, reward, terminated, truncated, info = env.step(policy.predict(obs)[0])
            total += reward
            term += info["reward_terms"]["torque_rate"]
            done = terminated or truncated
    assert 0 < term / total <= 0.02


# ------------------------------------------------------------------ KukaCrossing
def _capsule_clearance(model, data, sphere_centre, geom):
    """Distance from a sphere of the obstacles' radius to a capsule geom, from its axis segment."""
    half = model.geom_size[geom][1]
    axis = data.geom_xmat[geom].reshape(3, 3)[:, 2]
    a, b = data.geom_xpos[geom] - half * axis, data.geom_xpos[geom] + half * axis
    t = np.clip(np.dot(sphere_centre - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
    return (
        float(np.linalg.norm(sphere_centre - (a + t * (b - a)))) - model.geom_size[geom][0] - OBSTACLE_RADIUS
    )


def test_crossing_counts_collisions_against_every_link():
    env = KukaCrossingEnv(timestep=0.004, control_substeps=5)
    env.reset(seed=0)
    model, data = env.sim.model, env.sim.data
    capsules = [g for g in env._arm_geoms if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE]
    assert len(capsules) >= 5  # links 1-5
    sweep = env._sweeps[0]
    for geom in capsules:
        # put sphere a beside the capsule, 3 cm from its surface, sphere b far away
        centre = data.geom_xpos[geom] + np.array(
            [0.0, model.geom_size[geom][0] + OBSTACLE_RADIUS + 0.03, 0.0]
        )
        sweep.centre, sweep.amplitude = centre.copy(), 1e-9
        env._sweeps[1].centre = np.array([5.0, 5.0, 5.0])
        env._draw += 1
        env._place_spheres()
        mujoco.mj_kinematics(model, data)
        expected = min(_capsule_clearance(model, data, centre, g) for g in capsules)
        assert env.clearances()[0] == pytest.approx(expected, abs=1e-6)
        assert env.clearances()[1] == 0.5  # capped
    # sphere a through the elbow's capsule: a step reports the collision and pays for it
    elbow = capsules[3]
    sweep.centre = data.geom_xpos[elbow].copy()
    env._draw += 1
    _, reward, _, _, info = env.step(env.encode_action("3>4"))
    assert info["collision"] and info["collisions"] == ("a",)
    assert info["reward_terms"]["collision"] == -env.collision_penalty


def test_crossing_rule_ranks_the_near_spheres_and_deletes_the_far():
    env = KukaCrossingEnv()
    obs, _ = env.reset(seed=0)
    layout = env.observation_layout

    def rule(da, db, near=0.25):
        o = obs.copy()
        o[layout["distance_a"]], o[layout["distance_b"]] = da, db
        return env.scripted_hierarchy(o, near=near)

    assert rule(0.5, 0.6) == "3>4"
    assert rule(0.2, 0.6) == "1>3>4"
    assert rule(0.6, 0.1) == "2>3>4"
    assert rule(0.22, 0.15) == "2>1>3>4"
    assert rule(0.15, 0.22) == "1>2>3>4"
    assert rule(0.3, 0.35, near=0.4) == "1>2>3>4"
    assert set(map(rule, (0.5, 0.2, 0.6, 0.22, 0.15), (0.6, 0.6, 0.1, 0.15, 0.22))) <= set(
        CROSSING_HIERARCHIES
    )
    assert len(CROSSING_HIERARCHIES) == 27 and len(set(CROSSING_HIERARCHIES)) == 27


def test_crossing_draws_paths_across_the_arm_and_replays_them():
    env = gym.make("ghc_gym/KukaCrossing-v1").unwrapped
    for seed in range(5):
        env.reset(seed=seed)
        a, b = env._sweeps
        target = env._ee_task.target
        normal = np.array([-target[1], target[0], 0.0]) / np.hypot(target[0], target[1])
        for sweep in (a, b):
            horizontal = sweep.axis[:2] / np.linalg.norm(sweep.axis[:2])
            assert abs(horizontal @ normal[:2]) >= math.cos(math.pi / 6) - 1e-12  # within 30 degrees
        assert a.axis[2] == 0.0 and 20 <= math.degrees(abs(math.asin(b.axis[2]))) <= 50
        assert np.allclose(a.centre, target) and np.all(np.abs(b.centre - target) <= 0.05)
        assert 5.0 <= a.period <= 7.0 and 3.5 <= b.period <= 5.5
    first = [s.state() for s in (env.reset(seed=9), env._sweeps)[1]]
    second = [s.state() for s in (env.reset(seed=9), env._sweeps)[1]]
    for x, y in zip(first, second, strict=True):
        assert all(np.array_equal(x[k], y[k]) for k in x)


def test_crossing_rejects_bad_arguments():
    with pytest.raises(TypeError, match="periods"):
        KukaCrossingEnv(periods=(5.0, 7.0))
    with pytest.raises(ValueError, match="periods"):
        KukaCrossingEnv(periods=((5.0, 4.0), (3.5, 5.5)))
    with pytest.raises(ValueError, match="safe_distance"):
        KukaCrossingEnv(safe_distance=0.05)
    with pytest.raises(ValueError, match="periods must span"):
        KukaCrossingEnv(periods=((0.01, 0.02), (3.5, 5.5)), timestep=0.004)


def test_reward_period_keeps_the_returns_units_at_another_decision_rate():
    """Per step: the env's own terms times ``period / reward_period``; torque_rate unscaled."""
    registered = gym.make("ghc_gym/KukaObstacle-v2").unwrapped
    assert registered.reward_period == 0.1 and registered.reward_scale == 1.0
    fast = {"control_substeps": 5, "max_episode_steps": 1000}  # 50 Hz, the same 20 s
    scaled = gym.make("ghc_gym/KukaObstacle-v2", **fast)
    plain = gym.make("ghc_gym/KukaObstacle-v2", reward_period=None, **fast)
    assert scaled.unwrapped.reward_scale == pytest.approx(0.2, rel=1e-12)
    assert plain.unwrapped.reward_scale == 1.0
    # the penalty is the lowest step reward times the limit: the env's part scaled, not the rate's
    rate_part = registered.torque_rate_weight * MAX_TORQUE_RATE_TERM
    env_worst = plain.unwrapped.failure_penalty / 1000 + rate_part
    assert scaled.unwrapped.failure_penalty == pytest.approx(1000 * (0.2 * env_worst - rate_part), rel=1e-12)
    assert registered.failure_penalty == pytest.approx(200 * (env_worst - rate_part), rel=1e-12)
    scaled.reset(seed=2)
    plain.reset(seed=2)
    total_s = total_p = rate_s = 0.0
    for k in range(30):
        action = k % scaled.action_space.n
        _, r_s, *_, info_s = scaled.step(action)
        obs_p, r_p, *_, info_p = plain.step(action)
        terms_s, terms_p = info_s["reward_terms"], info_p["reward_terms"]
        assert terms_s.keys() == terms_p.keys() and "torque_rate" in terms_s
        for name, value in terms_s.items():
            factor = 1.0 if name == "torque_rate" else 0.2
            assert value == pytest.approx(factor * terms_p[name], rel=1e-12, abs=1e-15)
        assert r_s == pytest.approx(sum(terms_s.values()), rel=1e-12, abs=1e-15)
        total_s, total_p, rate_s = total_s + r_s, total_p + r_p, rate_s + terms_s["torque_rate"]
    assert rate_s < 0.0 and total_s > total_p  # both kinds of term were exercised


def test_reward_period_none_and_the_registered_period_give_the_same_rewards_bit_for_bit():
    envs = [gym.make("ghc_gym/KukaCrossing-v1"), gym.make("ghc_gym/KukaCrossing-v1", reward_period=None)]
    for env in envs:
        env.reset(seed=7)
    for k in range(20):
        (_, r_a, *_), (_, r_b, *_) = (env.step(k % 5) for env in envs)
        assert r_a == r_b


@pytest.mark.parametrize("delay", [0.0, 0.006])
def test_the_torque_ratio_is_the_largest_command_of_the_step(delay, monkeypatch):
    """``max_torque_ratio``: max over the step's ticks of ``|tau| / tau_max`` of the commanded torque
    (before a delay), recomputed here from the controller's outputs."""
    env = gym.make("ghc_gym/KukaObstacle-v2", delay=delay)
    base = env.unwrapped
    commanded = []
    compute = type(base.controller).compute

    def spy(self, *args, **kwargs):
        out = compute(self, *args, **kwargs)
        commanded.append(np.abs(out.tau * (1.0 / base.sim.limits.tau_max)))  # as the env scales
        return out

    monkeypatch.setattr(type(base.controller), "compute", spy)
    env.reset(seed=3)
    env.action_space.seed(3)
    for _ in range(6):
        commanded.clear()
        *_, info = env.step(env.action_space.sample())
        assert len(commanded) == base.control_substeps
        assert info["max_torque_ratio"] == max(float(c.max()) for c in commanded)
        assert info["max_torque_ratio"] > 0.0
