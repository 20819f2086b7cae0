"""A hierarchy policy played as its expected priority matrix (``sb3-expected[T]:PATH``).

The model is the committed PPO run of KukaForce-v2 (seed 0, a hierarchy layer over the env's
8 hierarchies); the probabilities it is checked against come from stable-baselines3's
``evaluate_actions`` (the log-probability of each action), not from the distribution the policy
reads its logits from.
"""

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("stable_baselines3")

import torch  # noqa: E402

import ghc_gym  # noqa: E402, F401
from ghc_gym.controller.priorities import parse_hierarchy  # noqa: E402
from ghc_gym.training.evaluate import evaluate, make_env, run_episode  # noqa: E402
from ghc_gym.training.expected_priorities import (  # noqa: E402
    ExpectedPrioritiesPolicy,
    expected_setup,
    parse_expected_kind,
)
from ghc_gym.training.policies import load_policies, spec_setups  # noqa: E402
from ghc_gym.training.run_setup import RunSetup  # noqa: E402

RUNS = Path(__file__).resolve().parents[1] / "agents" / "results" / "v2" / "runs"
RUN = RUNS / "ppo" / "ghc_gym-KukaForce-v2_1"
SAC_RUN = RUNS / "sac" / "ghc_gym-KukaForce-v2_1"
ENV = "ghc_gym/KukaForce-v2"
STEPS = 15


@pytest.fixture(scope="module")
def play_env():
    env = make_env(ENV, {"action": "priorities", "parametrization": "full"}, STEPS)
    yield env
    env.close()


@pytest.fixture(scope="module")
def observations():
    """Observations of a few episodes of the registered env under random hierarchies."""
    env = make_env(ENV, {}, STEPS)
    rng = np.random.default_rng(3)
    out = []
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        for _ in range(STEPS):
            out.append(obs)
            obs, *_ = env.step(int(rng.integers(env.action_space.n)))
    env.close()
    return np.array(out)


def _probabilities(policy: ExpectedPrioritiesPolicy, observations: np.ndarray) -> np.ndarray:
    """Each hierarchy's probability from the model's log-probabilities of every action."""
    model = policy.inner.model
    obs = policy.inner.obs_rms.normalize_obs(observations)
    tensor, _ = model.policy.obs_to_tensor(obs)
    n, k = len(observations), model.action_space.n
    out = np.empty((n, k))
    with torch.no_grad():
        for a in range(k):
            _, log_prob, _ = model.policy.evaluate_actions(tensor, torch.full((n,), a))
            out[:, a] = log_prob.exp().numpy()
    return out


def test_the_commanded_matrix_is_the_probability_weighted_sum_of_the_hierarchies(play_env, observations):
    policy = ExpectedPrioritiesPolicy(RUN, play_env)
    p = _probabilities(policy, observations)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-6)
    assert (p.max(axis=1) < 0.99).any(), "the check needs observations where the policy hesitates"
    n_tasks = len(play_env.unwrapped.task_names)
    trained = make_env(ENV, {}, STEPS)
    names = trained.unwrapped.action_layer.labels()  # the registered layer's choices, by action
    trained.close()
    matrices = [parse_hierarchy(h, n_tasks) for h in names]
    assert len(matrices) == policy.inner.model.action_space.n
    actions, _ = policy.predict(observations)
    layer = play_env.unwrapped.action_layer
    play_env.reset(seed=0)
    for a, w in zip(actions, p, strict=True):
        *_, terminated, truncated, _ = play_env.step(a)
        target = layer.get_state()["alpha_to"]  # what the layer moves the priorities to
        expected = sum(wk * m for wk, m in zip(w, matrices, strict=True))
        np.testing.assert_allclose(target, expected, atol=1e-5)
        if terminated or truncated:
            play_env.reset(seed=0)


def test_an_entry_that_is_one_in_every_hierarchy_stays_a_valid_priority(play_env, observations):
    policy = ExpectedPrioritiesPolicy(RUN, play_env)
    policy.matrices = np.stack([policy.matrices[0]] * len(policy.matrices))
    k = len(policy.matrices)
    policy.weights = lambda obs: np.full((len(obs), k), 1.0 / k + 1e-16)  # sums to one ulp above 1
    actions, _ = policy.predict(observations[:3])
    layer = play_env.unwrapped.action_layer
    for a in actions:
        commanded = layer.parametrization.decode(0.5 * (np.asarray(a, dtype=float) + 1.0))
        np.testing.assert_allclose(commanded, policy.matrices[0], atol=1e-6)


@settings(max_examples=20, deadline=None)
@given(st.floats(0.05, 20.0))
def test_the_weights_are_the_tempered_probabilities(play_env, observations, temperature):
    policy = ExpectedPrioritiesPolicy(RUN, play_env, temperature)
    p = _probabilities(policy, observations[:10]) ** (1.0 / temperature)
    np.testing.assert_allclose(policy.weights(observations[:10]), p / p.sum(axis=1, keepdims=True), atol=1e-5)


def test_at_a_low_temperature_it_plays_the_models_own_episode(tmp_path):
    own, cold = evaluate(
        [f"sb3:{RUN}", f"sb3-expected[0.001]:{RUN}"],
        episodes=2,
        seed=1000,
        max_episode_steps=STEPS,
        figures=False,
        verbose=False,
    )
    assert own["switches"] > 0, "the check needs an episode in which the model switches"
    np.testing.assert_allclose(cold["return"], own["return"], rtol=1e-6)
    np.testing.assert_allclose(cold["jerk"], own["jerk"], rtol=1e-5)


def test_the_baselines_beside_it_keep_the_runs_own_layer(tmp_path):
    evaluate(
        [f"sb3-expected[2]:{RUN}", "fixed:1>2>3"],
        episodes=1,
        seed=1000,
        max_episode_steps=STEPS,
        out=tmp_path,
        figures=False,
        verbose=False,
    )
    played = json.loads((tmp_path / "results.json").read_text())["setups"]
    assert played[f"sb3-expected[2]:{RUN}"]["env_kwargs"] == {
        "action": "priorities",
        "parametrization": "full",
    }
    assert played[f"sb3-expected[2]:{RUN}"]["note"].endswith("(as expected priorities)")
    assert played["fixed:1>2>3"]["env_kwargs"] == {}  # the run's training set-up: the hierarchy layer


def test_it_plays_in_its_runs_set_up_on_the_priority_layer():
    (setup,) = spec_setups(f"sb3-expected:{RUN}")
    assert setup == RunSetup(ENV, {"action": "priorities", "parametrization": "full"}, None)
    (row,) = evaluate(
        [f"sb3-expected[2]:{RUN}"],
        episodes=1,
        seed=1000,
        max_episode_steps=STEPS,
        figures=False,
        verbose=False,
    )
    # the same episode played by hand in that set-up at the spec's temperature, and at another
    env = make_env(ENV, setup.env_kwargs, STEPS)
    by_hand = {
        t: run_episode(env, ExpectedPrioritiesPolicy(RUN, env, t), 1000)[0]["return"] for t in (2.0, 1.0)
    }
    env.close()
    np.testing.assert_allclose(row["return"], by_hand[2.0], rtol=1e-12)
    assert abs(by_hand[1.0] - by_hand[2.0]) > 1e-6 * abs(by_hand[2.0])


def test_expected_setup_keeps_the_transition_and_drops_the_hierarchy_options():
    run = RunSetup(ENV, {"transition_time": 0.2, "hierarchies": ["1>2>3", "3>2>1"]}, 40)
    assert expected_setup(run) == RunSetup(
        ENV, {"transition_time": 0.2, "action": "priorities", "parametrization": "full"}, 40
    )
    with pytest.raises(ValueError, match="dwell_time=0.3"):
        expected_setup(RunSetup(ENV, {"dwell_time": 0.3}, None))
    with pytest.raises(ValueError, match="dwell_time=0.2"):
        expected_setup(RunSetup(ENV, {"dwell_time": None, "action_options": {"dwell_time": 0.2}}, None))
    with pytest.raises(ValueError, match="switch_cost=0.5"):
        expected_setup(RunSetup(ENV, {"action_options": {"switch_cost": 0.5}}, None))
    assert expected_setup(RunSetup(ENV, {"action_options": {"switch_cost": 0.0}}, None)) == RunSetup(
        ENV, {"action": "priorities", "parametrization": "full"}, None
    )


@pytest.mark.parametrize(
    ("kind", "value"),
    [("sb3-expected", 1.0), ("sb3-expected[1.5]", 1.5), ("sb3-expected[2]", 2.0), ("sb3", None)],
)
def test_spec_kinds(kind, value):
    assert parse_expected_kind(kind) == value


@pytest.mark.parametrize(
    "kind",
    ["sb3-expected[0]", "sb3-expected[-1]", "sb3-expected[x]", "sb3-expected[1.5", "sb3-expected[nan]"],
)
def test_a_bad_temperature_is_refused(kind):
    with pytest.raises(ValueError, match="number > 0"):
        parse_expected_kind(kind)


def test_refusals(play_env):
    with pytest.raises(ValueError, match="acts in Box"):
        ExpectedPrioritiesPolicy(SAC_RUN, play_env)
    pairwise = make_env(ENV, {"action": "priorities"}, STEPS)
    with pytest.raises(ValueError, match="parametrization='full'"):
        ExpectedPrioritiesPolicy(RUN, pairwise)
    pairwise.close()
    for bad in (0.0, -1.0, float("inf"), True):
        with pytest.raises(ValueError, match="temperature must be a number > 0"):
            ExpectedPrioritiesPolicy(RUN, play_env, bad)
    with pytest.raises(ValueError, match="unknown policy spec"):
        load_policies(f"sb3-expectd:{RUN}", play_env)
    other = gym.make("ghc_gym/KukaObstacle-v2", action="priorities", parametrization="full")
    with pytest.raises(ValueError, match="observes"):
        ExpectedPrioritiesPolicy(RUN, other)
    other.close()
