"""Hierarchical QP baseline: a cascade of QPs, one per strict priority level.

The strict order is read from the priority matrix by rounding at 0.5
(:func:`~ghc_gym.controller.priorities.strict_levels`); deleted tasks (``alpha_ii >= 0.5``) are
left out. Level ``k`` minimises its tasks' costs ``||J_i qdd + Jdot_i v - xdd_i^d||^2`` plus the
regularization of :mod:`ghc_gym.controller.base`, subject to the same equation of motion and limits
as GHC, and keeps every higher level's optimum: ``B qdd = B qdd*_{k-1}``, where ``B`` is the
orthonormal basis (Algorithm 1) of the higher levels' stacked Jacobians, an independent set of rows
(the elbow's Jacobian rows are dependent). The equality is imposed by construction, writing
``qdd = qdd*_{k-1} + Z z`` with ``Z`` an orthonormal basis of the null space of ``B``, so the
solver sees no equality constraints and the previous optimum (``z = 0``) is always feasible. The
limit slacks are decided at the first level and kept fixed below it. Non-strict priorities cannot
be expressed: they are rounded.
"""

from __future__ import annotations

import functools
import time

import numpy as np

from ghc_gym.controller.base import Controller, _Tick
from ghc_gym.controller.priorities import strict_levels
from ghc_gym.controller.projector import null_space_basis

__all__ = ["HQPController"]

#: Relaxation of the inequalities below the first level [rad/s^2, N m]. The higher levels'
#: optimum often sits on a torque bound, which leaves the lower levels a feasible set of width
#: zero; interior-point solvers (piqp) then stall unless it is widened a little. 1e-4 N m is
#: 0.003 % of the paper's 1.5 N m bound per level; the torque returned is clipped to the bounds.
_CASCADE_MARGIN = 5e-5


@functools.lru_cache(maxsize=256)
def _strict_levels(alpha_bytes: bytes, nt: int) -> list[list[int]]:
    """:func:`strict_levels` of a priority matrix given as bytes (cached: alpha rarely changes)."""
    return strict_levels(np.frombuffer(alpha_bytes).reshape(nt, nt))


class HQPController(Controller):
    """Strict-hierarchy cascade of QPs. See :class:`Controller` for arguments."""

    name = "hqp"

    def _solve(self, tick: _Tick):
        n = self.model.nv
        nt = self.n_tasks
        levels = [list(level) for level in _strict_levels(tick.alpha.tobytes(), nt)]
        qdd_task = np.full((nt, n), np.nan)
        t0 = time.perf_counter()
        solve_time = assembly = 0.0
        higher: list[np.ndarray] = []
        qdd = None
        fixed_slack = None
        slack = np.zeros(n)
        n_qp = 0
        for index, level in enumerate(levels or [[]]):
            ta = time.perf_counter()
            first = index == 0
            # An orthonormal basis of the null space of the higher levels' rows (Algorithm 1's
            # dependence test decides their rank).
            Z = np.eye(n) if first else null_space_basis(np.concatenate(higher), self.eps)
            if Z.shape[1] == 0:  # the higher levels fix qdd completely
                for i in level:
                    qdd_task[i] = qdd
                continue
            blocks = []
            for i in level:
                term = tick.terms[i]
                target = tick.targets[i]
                if first:
                    blocks.append((term.jacobian, target, 1.0))
                else:
                    blocks.append((term.jacobian @ Z, target - term.jacobian @ qdd, 1.0))
            problem = self._qp(
                tick,
                Z,
                blocks,
                offset=None if first else qdd,
                with_slack=first and self.limits is not None,
                fixed_slack=fixed_slack,
                margin=_CASCADE_MARGIN * index,  # grows: each level's optimum sits on the last
            )
            tb = time.perf_counter()
            result = self._run(problem, level=index)
            assembly += tb - ta
            solve_time += result.solve_time
            n_qp += 1
            k = Z.shape[1]
            qdd = result.x[:k] if first else qdd + Z @ result.x[:k]
            if first and self.limits is not None:
                fixed_slack = np.maximum(result.x[k:], 0.0)
                slack = fixed_slack * self.dt
            for i in level:
                qdd_task[i] = qdd
                higher.append(tick.terms[i].jacobian)
        tick.times.update(projectors=0.0, assembly=assembly, solve=time.perf_counter() - t0 - assembly)
        return qdd, qdd_task, slack, n_qp, solve_time, {"levels": levels}
