"""Generalized hierarchical control: one QP per tick over the per-task accelerations (eq. 13).

Decision variables: ``qdd'_i`` for every task ``i`` (``nt * n`` values) and one slack per joint;
the joint acceleration is ``qdd = sum_i P_i(A_i) qdd'_i`` (eq. 13d) with the generalized projectors
of Algorithm 2, and the torque is eliminated through the equation of motion (see
:mod:`ghc_gym.controller.base`). Cost: ``sum_i ||J_i qdd'_i + Jdot_i v - xdd_i^d||^2`` (eq. 13a)
plus the regularization and slack terms of :mod:`ghc_gym.controller.base`.

Note (a property of eq. 13, not of this implementation): each task's cost sees only its own
``J_i qdd'_i``, while the acceleration it gets is ``J_i qdd``, which also holds the higher tasks'
effect. Without active limits GHC therefore gives ``qdd = sum_i P_i J_i^# xdd_i``: the top task is
exact, the lower tasks are not the HQP optimum.
"""

from __future__ import annotations

import time

import numpy as np

from ghc_gym.controller.base import Controller, _Tick
from ghc_gym.controller.projector import generalized_projectors

__all__ = ["GHCController"]


class GHCController(Controller):
    """Generalized hierarchical control (paper, eq. 13). See :class:`Controller` for arguments."""

    name = "ghc"

    def _solve(self, tick: _Tick):
        n = self.model.nv
        nt = self.n_tasks
        t0 = time.perf_counter()
        J = np.vstack([t.jacobian for t in tick.terms])
        projectors = generalized_projectors(J, tick.alpha, self.task_dims, self.eps)
        S = np.hstack(list(projectors))
        t1 = time.perf_counter()
        blocks = []
        for i, term in enumerate(tick.terms):
            R = np.zeros((term.jacobian.shape[0], nt * n))
            R[:, i * n : (i + 1) * n] = term.jacobian
            blocks.append((R, self._task_target(term), 1.0))
        problem = self._qp(tick, S, blocks, with_slack=self.limits is not None)
        t2 = time.perf_counter()
        result = self._run(problem)
        t3 = time.perf_counter()
        u = result.x[: nt * n]
        sigma = result.x[nt * n :]
        qdd = S @ u
        slack = sigma * self.dt if sigma.size else np.zeros(n)
        tick.times.update(projectors=t1 - t0, assembly=t2 - t1, solve=t3 - t2)
        return qdd, u.reshape(nt, n), np.maximum(slack, 0.0), 1, result.solve_time, {"projectors": projectors}
