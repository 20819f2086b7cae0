"""Hierarchical QP baseline: a cascade of QPs, one per strict priority level.

The strict order is read from the priority matrix by rounding at 0.5
(:func:`~ghc_gym.controller.priorities.strict_levels`); deleted tasks (``alpha_ii >= 0.5``) are
left out. Level ``k`` minimises its tasks' costs ``||J_i qdd + Jdot_i v - xdd_i^d||^2`` plus the
regularization of :mod:`ghc_gym.controller.base`, subject to the same equation of motion and limits
as GHC, and keeps every higher level's optimum as equalities ``B qdd = B qdd*_{k-1}``, where ``B``
is the orthonormal basis (Algorithm 1) of the higher levels' stacked Jacobians: an independent set
of rows, since some task Jacobians (the elbow's) have dependent rows. The limit slacks are decided
at the first level and kept fixed below it. Non-strict priorities cannot be expressed: they are
rounded.
"""

from __future__ import annotations

import time

import numpy as np

from ghc_gym.controller.base import Controller, _Tick
from ghc_gym.controller.priorities import strict_levels
from ghc_gym.controller.projector import orthonormal_basis

__all__ = ["HQPController"]

#: Relaxation of the inequalities below the first level [rad/s^2, N m]: the higher levels'
#: optimum satisfies them only to solver tolerance.
_CASCADE_MARGIN = 1e-7


class HQPController(Controller):
    """Strict-hierarchy cascade of QPs. See :class:`Controller` for arguments."""

    name = "hqp"

    def _solve(self, tick: _Tick):
        n = self.model.nv
        nt = self.n_tasks
        eye = np.eye(n)
        levels = strict_levels(tick.alpha)
        qdd_task = np.full((nt, n), np.nan)
        t0 = time.perf_counter()
        solve_time = assembly = 0.0
        higher: list[np.ndarray] = []
        qdd = None
        fixed_slack = None
        slack = np.zeros(n)
        n_qp = 0
        for index, level in enumerate(levels or [[]]):
            if higher:
                E, _ = orthonormal_basis(np.vstack(higher), self.eps)
                if E.shape[0] == n:  # the higher levels fix qdd completely
                    for i in level:
                        qdd_task[i] = qdd
                    continue
                equality = (E, E @ qdd)
            else:
                equality = None
            first = index == 0
            ta = time.perf_counter()
            blocks = [(tick.terms[i].jacobian, self._task_target(tick.terms[i]), 1.0) for i in level]
            problem = self._qp(
                tick,
                eye,
                blocks,
                n_blocks=1,
                with_slack=first and self.limits is not None,
                fixed_slack=fixed_slack,
                equality=equality,
                margin=0.0 if first else _CASCADE_MARGIN,
            )
            tb = time.perf_counter()
            result = self._run(problem, level=index)
            assembly += tb - ta
            solve_time += result.solve_time
            n_qp += 1
            qdd = result.x[:n]
            if first and self.limits is not None:
                fixed_slack = np.maximum(result.x[n:], 0.0)
                slack = fixed_slack * self.dt
            for i in level:
                qdd_task[i] = qdd
                higher.append(tick.terms[i].jacobian)
        tick.times.update(
            projectors=0.0, assembly=assembly, solve=time.perf_counter() - t0 - assembly
        )
        return qdd, qdd_task, slack, n_qp, solve_time, {"levels": levels}
