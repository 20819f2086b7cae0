"""Action and state fuzz over every env x action mode x parametrisation (hypothesis).

The episode and its checks are those of ``ghc_gym.experiments.fuzzing`` (extreme start states,
extreme or alternating actions, one control tick per step; finite values, torques within bounds,
zero slack whenever the LP oracle says braking was possible). The counts of steps and of states
with braking possible are asserted, so the check is not vacuous; ``benchmarks/fuzz.py`` runs more
examples and writes them out.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ghc_gym  # noqa: F401 - registers the envs
from ghc_gym.envs.registration import ENV_KWARGS
from ghc_gym.experiments.fuzzing import ENV_IDS, Counts, actions, fuzz_episode

fuzz_args = dict(
    env_id=st.sampled_from(ENV_IDS),
    action_mode=st.sampled_from(["alpha", "alpha_rate"]),
    parametrization=st.sampled_from(["pairwise", "full"]),
    preset=st.sampled_from(["paper", "real"]),
    kind=st.sampled_from(["stretched", "at_limits", "random"]),
    v_scale=st.sampled_from([0.0, 0.9, 1.0, 1.3, 3.0]),
    pattern=st.sampled_from(["extreme", "alternating", "random"]),
    seed=st.integers(0, 2**31 - 1),
)


# Derandomized: the same examples every run (benchmarks/fuzz.py draws fresh ones and reports).
@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(**fuzz_args)
def test_fuzzed_episodes_keep_their_properties(
    env_id, action_mode, parametrization, preset, kind, v_scale, pattern, seed
):
    fuzz_episode(env_id, action_mode, parametrization, preset, kind, v_scale, pattern, seed)


@pytest.mark.slow
@settings(max_examples=300, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(**fuzz_args)
def test_fuzzed_episodes_keep_their_properties_many(
    env_id, action_mode, parametrization, preset, kind, v_scale, pattern, seed
):
    fuzz_episode(env_id, action_mode, parametrization, preset, kind, v_scale, pattern, seed)


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("action_mode", ["alpha", "alpha_rate"])
@pytest.mark.parametrize("parametrization", ["pairwise", "full"])
def test_every_combination_from_a_stretched_arm_past_its_bounds(env_id, action_mode, parametrization):
    fuzz_episode(env_id, action_mode, parametrization, "paper", "stretched", 1.3, "alternating", 7)


#: The two fuzzed episodes in which the limits gave way with the slack penalty's growth at 10
#: (``benchmarks/fuzz.py``, 2,000 episodes): a stretched arm at 1.3x its velocity bounds under
#: sign-alternating priorities, where the multipliers of a nearly infeasible set outgrew it.
GAVE_WAY_AT_GROWTH_10 = [
    ("ghc_gym/KukaPrioritySwitch-v1", "alpha", "full", 176553562),
    ("ghc_gym/KukaLemniscate-v1", "alpha", "pairwise", 456558341),
]


@pytest.mark.parametrize(("env_id", "action_mode", "parametrization", "seed"), GAVE_WAY_AT_GROWTH_10)
def test_the_episodes_where_the_limits_gave_way_now_hold(env_id, action_mode, parametrization, seed):
    class Local(Counts):
        examples = steps = braking_possible = braking_barely = braking_impossible = ended = 0

    fuzz_episode(env_id, action_mode, parametrization, "real", "stretched", 1.3, "alternating", seed, Local)
    assert Local.braking_possible > 0  # the checked branch was reached


def test_the_fuzz_meets_states_with_and_without_braking_possible():
    """The oracle's two branches both occur on a fixed sample, so the checks above are not vacuous."""

    class Local(Counts):
        examples = steps = braking_possible = braking_barely = braking_impossible = ended = 0

    starts = [("random", 0.0), ("at_limits", 1.0), ("stretched", 3.0), ("random", 1.3)]
    for k, (kind, v_scale) in enumerate(starts):
        env_id = ENV_IDS[k % len(ENV_IDS)]
        fuzz_episode(env_id, "alpha", "pairwise", "paper", kind, v_scale, "extreme", k, Local)
    assert Local.steps >= 40
    assert Local.braking_possible >= 0.3 * Local.steps
    assert Local.braking_impossible > 0


#: Conditions drawn by the direct-layer fuzz (each on or off).
CONDITION_VALUES = {
    "mass_mismatch": [0.0, 0.3, 0.9],
    "tip_mass": [0.0, 2.0],
    "q_noise": [0.0, 0.01],
    "v_noise": [0.0, 0.1],
    "delay": [0.0, 0.001, 0.02],
    "joint_friction": [0.0, 0.5],
}


@settings(max_examples=30, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(
    env_id=st.sampled_from(ENV_IDS),
    layer=st.sampled_from(["torque", "joint_target", "task_target"]),
    preset=st.sampled_from(["paper", "real"]),
    conditions=st.fixed_dictionaries({k: st.sampled_from(v) for k, v in CONDITION_VALUES.items()}),
    pattern=st.sampled_from(["extreme", "alternating", "random"]),
    seed=st.integers(0, 2**31 - 1),
)
def test_direct_layers_under_conditions_keep_the_env_well_formed(
    env_id, layer, preset, conditions, pattern, seed
):
    """Extreme actions of a direct layer under any conditions: finite observations inside the space,
    finite rewards, torques within their bounds, and every early end with its reason."""
    dropped = {"transition_time": None} if "transition_time" in ENV_KWARGS[env_id] else {}
    env = gym.make(env_id, action=layer, preset=preset, control_substeps=2, **dropped, **conditions).unwrapped
    obs, _ = env.reset(seed=seed % 1000)
    tau_max = env.sim.limits.tau_max
    rng = np.random.default_rng(seed)
    for action in actions(pattern, env.action_space.shape, rng):
        obs, reward, terminated, truncated, info = env.step(action.astype(np.float32))
        assert env.observation_space.contains(obs) and np.isfinite(reward)
        assert np.all(np.abs(info["tau"]) <= tau_max + 1e-9)
        if terminated or truncated:
            assert info["termination_reason"] and reward == env.failure_penalty
            break
