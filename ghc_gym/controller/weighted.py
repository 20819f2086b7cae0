"""Weighted-QP baseline (paper, eq. 12): one QP over ``qdd`` with a weight per task.

The priority matrix is mapped to weights as ``w_j = (1 - alpha_jj) * ratio ** (-s_j)`` with
``s_j = sum_{i != j} (1 - alpha_ii) alpha_ji`` the (soft) number of active tasks above task ``j``:
the top task of a strict hierarchy gets weight 1, the next ``1 / ratio``, and so on; a deleted task
weight 0; non-strict priorities interpolate. Weights cannot enforce strict priorities: that is the
point of the comparison.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ghc_gym.controller.base import Controller, _Tick
from ghc_gym.controller.priorities import validate_alpha

__all__ = ["WeightedQPController", "task_weights"]


def task_weights(alpha: np.ndarray, ratio: float = 100.0) -> np.ndarray:
    """Task weights from a priority matrix (see the module docstring).

    Args:
        alpha: ``(nt, nt)`` priority matrix.
        ratio: weight ratio between consecutive strict levels (> 1).

    Returns:
        ``(nt,)`` weights in [0, 1].
    """
    a = validate_alpha(alpha)
    if not ratio > 1.0:
        raise ValueError(f"ratio must exceed 1, got {ratio!r}")
    active = 1.0 - np.diag(a)
    off = a.copy()
    np.fill_diagonal(off, 0.0)
    above = off @ active  # s_j = sum_i alpha[j, i] (1 - alpha[i, i])
    return active * ratio ** (-above)


class WeightedQPController(Controller):
    """Weighted multi-task QP.

    Args:
        *args: see :class:`Controller`.
        weight_ratio: ratio between the weights of consecutive strict levels.
        **kwargs: see :class:`Controller`.
    """

    name = "weighted"

    def __init__(self, *args: Any, weight_ratio: float = 100.0, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if not weight_ratio > 1.0:
            raise ValueError(f"weight_ratio must exceed 1, got {weight_ratio!r}")
        self.weight_ratio = float(weight_ratio)

    def _solve(self, tick: _Tick):
        n = self.model.nv
        t0 = time.perf_counter()
        weights = task_weights(tick.alpha, self.weight_ratio)
        blocks = [
            (term.jacobian, target, float(w))
            for term, target, w in zip(tick.terms, tick.targets, weights, strict=True)
            if w > 0.0
        ]
        problem = self._qp(tick, np.eye(n), blocks, with_slack=self.limits is not None)
        t1 = time.perf_counter()
        result = self._run(problem)
        qdd = result.x[:n]
        slack = np.maximum(result.x[n:], 0.0) * self.dt if self.limits is not None else np.zeros(n)
        tick.times.update(projectors=0.0, assembly=t1 - t0, solve=time.perf_counter() - t1)
        return qdd, np.tile(qdd, (self.n_tasks, 1)), slack, 1, result.solve_time, {"weights": weights}
