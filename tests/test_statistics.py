"""The results tables' statistics against plain re-implementations (IQM, stratified bootstrap)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import trim_mean

pytest.importorskip("rliable")

from ghc_gym.training.statistics import (  # noqa: E402
    Summary,
    beats,
    iqm,
    probability_of_improvement,
    score_matrix,
    summarize,
    within,
)


def _plain_iqm(scores):
    return trim_mean(np.asarray(scores).ravel(), 0.25)


def _plain_stratified_bootstrap(scores, reps, rng):
    """Resample each episode's column over the training seeds; IQM of every resample."""
    n, m = scores.shape
    out = np.empty(reps)
    for r in range(reps):
        rows = rng.integers(0, n, size=(n, m))
        out[r] = _plain_iqm(scores[rows, np.arange(m)])
    return np.percentile(out, [2.5, 97.5])


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 6), st.integers(4, 12), st.integers(0, 10_000))
def test_iqm_is_the_mean_of_the_middle_half(n, m, seed):
    scores = np.random.default_rng(seed).normal(-500, 80, size=(n, m))
    assert iqm(scores) == pytest.approx(_plain_iqm(scores), rel=1e-12)


def test_the_interval_is_a_stratified_bootstrap_of_the_iqm():
    rng = np.random.default_rng(3)
    # five training seeds of different quality, ten held-out episodes of different difficulty
    scores = rng.normal(0, 20, size=(5, 10)) + np.linspace(-100, 0, 5)[:, None] + np.linspace(0, 60, 10)
    s = summarize(scores, reps=4000)
    plain = _plain_stratified_bootstrap(scores, 4000, np.random.default_rng(0))
    spread = plain[1] - plain[0]
    assert s.low < s.iqm < s.high
    assert s.low == pytest.approx(plain[0], abs=0.1 * spread)
    assert s.high == pytest.approx(plain[1], abs=0.1 * spread)
    assert summarize(scores) == summarize(scores)  # seeded: the same table every time
    flat = summarize(np.tile(scores[2], (5, 1)))  # identical seeds: nothing to resample
    assert flat.low == pytest.approx(flat.iqm) and flat.high == pytest.approx(flat.iqm)


def test_one_training_seed_has_no_interval_and_cannot_beat():
    s = summarize([[1.0, 2.0, 3.0, 4.0]])
    assert s.low is None and s.high is None and s.iqm == pytest.approx(2.5)
    with pytest.raises(ValueError, match="two or more training seeds"):
        beats(s, 0.0)


def test_beats_and_within_follow_the_protocol():
    s = Summary(iqm=-100.0, low=-110.0, high=-90.0, seeds=5, episodes=10)
    assert beats(s, -111.0) and not beats(s, -110.0)
    assert within(-104.9, -100.0) and not within(-105.1, -100.0)
    assert within(104.9, 110.0) and not within(104.0, 110.0)


def test_probability_of_improvement_is_paired_per_episode():
    x = np.array([[1.0, 5.0, 9.0], [2.0, 6.0, 10.0]])
    assert probability_of_improvement(x, x - 1.5) == 1.0
    assert probability_of_improvement(x, x) == pytest.approx(0.5)
    # a baseline that is better on the first episode only: 1/3 of the episodes lost
    assert probability_of_improvement(x, [[3.0, 0.0, 0.0]]) == pytest.approx(2 / 3)
    with pytest.raises(ValueError, match="same episodes"):
        probability_of_improvement(x, [[1.0, 2.0]])


def test_score_matrices_are_checked():
    with pytest.raises(ValueError, match="equal length"):
        score_matrix([[1.0, 2.0], [3.0]])
    with pytest.raises(ValueError, match="finite"):
        score_matrix([[1.0, float("nan")]])
