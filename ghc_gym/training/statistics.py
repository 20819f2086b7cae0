"""The statistics of the results tables: interquartile means with stratified-bootstrap intervals.

One protocol for every table (Agarwal et al., "Deep Reinforcement Learning at the Edge of the
Statistical Precipice", NeurIPS 2021, through their ``rliable`` package):

- a policy's **score matrix** holds its return on each held-out episode (columns, the same reset
  seeds for every policy) for each training seed (rows); a deterministic baseline has one row;
- the **IQM** is the mean of the middle 50 % of all its scores;
- a learned policy's **95 % interval** is rliable's stratified bootstrap: each episode's column is
  resampled over the training seeds independently, 2,000 times or more;
- the **probability of improvement** of X over Y is rliable's: per episode, the probability that
  a run of X scores above a run of Y (ties count half), averaged over the episodes; the runs
  are compared on the same episodes (paired);
- "X **beats** Y": the lower end of X's interval is above Y's IQM; "X is **within 5 %** of Y":
  ``IQM_X >= IQM_Y - 0.05 |IQM_Y|``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "BOOTSTRAP_REPS",
    "Summary",
    "beats",
    "iqm",
    "probability_of_improvement",
    "score_matrix",
    "summarize",
    "within",
]

#: Bootstrap resamples of every interval.
BOOTSTRAP_REPS = 2000


def _rliable():
    try:
        from rliable import library, metrics
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError('interval estimates need rliable: pip install "ghc-gym[stats]"') from exc
    return library, metrics


def score_matrix(returns: Sequence[Sequence[float]]) -> np.ndarray:
    """``(training seeds, episodes)`` returns as a float array, checked.

    Raises:
        ValueError: ragged rows, no scores, or a non-finite score.
    """
    rows = [list(map(float, r)) for r in returns]
    if not rows or not rows[0] or any(len(r) != len(rows[0]) for r in rows):
        raise ValueError(
            "returns must be a non-empty (training seeds, episodes) matrix with rows of equal length"
        )
    scores = np.array(rows)
    if not np.all(np.isfinite(scores)):
        raise ValueError("returns must be finite")
    return scores


def iqm(scores: np.ndarray) -> float:
    """The interquartile mean of all the scores (rliable's ``aggregate_iqm``)."""
    _, metrics = _rliable()
    return float(metrics.aggregate_iqm(np.asarray(scores, dtype=float)))


@dataclass(frozen=True)
class Summary:
    """A policy's row: IQM, 95 % stratified-bootstrap interval (None for one row), sizes."""

    iqm: float
    low: float | None
    high: float | None
    seeds: int
    episodes: int


def summarize(scores: np.ndarray, reps: int = BOOTSTRAP_REPS, seed: int = 0) -> Summary:
    """The IQM of a score matrix and, with two or more training seeds, its 95 % interval.

    Args:
        scores: ``(training seeds, episodes)``.
        reps: bootstrap resamples (at least 2,000 in the tables).
        seed: seed of the resampling (the tables use 0: the same intervals every time).
    """
    scores = score_matrix(scores)
    value = iqm(scores)
    if scores.shape[0] < 2:
        return Summary(value, None, None, *scores.shape)
    library, metrics = _rliable()
    state = np.random.get_state()
    np.random.seed(seed)  # rliable's bootstrap draws from numpy's global generator
    try:
        _, intervals = library.get_interval_estimates(
            {"x": scores}, lambda s: np.array([metrics.aggregate_iqm(s)]), reps=reps
        )
    finally:
        np.random.set_state(state)
    low, high = (float(v) for v in np.asarray(intervals["x"]).ravel())
    return Summary(value, low, high, *scores.shape)


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """P(X > Y), per episode over the pairs of runs, averaged over the episodes (rliable's).

    Both matrices have the same episodes (columns); ``y`` may have one row (a deterministic
    baseline).
    """
    x, y = score_matrix(x), score_matrix(y)
    if x.shape[1] != y.shape[1]:
        raise ValueError(f"x and y must hold the same episodes, got {x.shape[1]} and {y.shape[1]} columns")
    _, metrics = _rliable()
    return float(metrics.probability_of_improvement(x, y))


def beats(learned: Summary, baseline_iqm: float) -> bool:
    """Whether the lower end of ``learned``'s interval lies above ``baseline_iqm``."""
    if learned.low is None:
        raise ValueError("beating needs an interval: the learned policy needs two or more training seeds")
    return learned.low > baseline_iqm


def within(learned_iqm: float, baseline_iqm: float, fraction: float = 0.05) -> bool:
    """Whether ``learned_iqm >= baseline_iqm - fraction |baseline_iqm|``."""
    return learned_iqm >= baseline_iqm - fraction * abs(baseline_iqm)
