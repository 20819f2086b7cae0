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

Engines: the reference engine (here) solves eq. 13 as it stands. The compiled engine
(:mod:`ghc_gym.controller.compiled`) solves the same QP with the per-task accelerations
eliminated in closed form: for a given ``qdd`` the cost in ``u = [qdd'_1; ...]`` is minimised by
``u = D^-1 (b + S^T mu)`` (``D`` block-diagonal with ``J_i^T J_i + w_r I``, ``S = [P_1 ... P_nt]``),
so with ``W = S D^-1 S^T = L L^T`` and ``qdd = qdd_0 + L xi`` the solver sees ``n`` variables
``xi`` (plus the slacks) instead of ``nt n``, with the same optimum. Tests check the two against
each other.
"""

from __future__ import annotations

import time

import numpy as np

from ghc_gym.controller.base import Controller, FastEngine, _Tick
from ghc_gym.controller.compiled import COMPILED_SOLVER, CompiledEngine, unsupported_reason
from ghc_gym.controller.projector import generalized_projectors

__all__ = ["GHCController"]


class GHCController(Controller):
    """Generalized hierarchical control (paper, eq. 13). See :class:`Controller` for arguments."""

    name = "ghc"

    def _fast_engine(self, solver: str | None, solver_options: dict) -> tuple[FastEngine | None, str]:
        """The compiled engine where it supports the tasks, the solver and its options."""
        reason = unsupported_reason(self, solver, solver_options)
        return (None, reason) if reason else (CompiledEngine(self, solver or COMPILED_SOLVER), "")

    def _solve(self, tick: _Tick):
        n = self.model.nv
        nt = self.n_tasks
        k = nt * n
        t0 = time.perf_counter()
        projectors = generalized_projectors(tick.jacobian, tick.alpha, self.task_dims, self.eps)
        S = np.hstack(list(projectors))  # (n, nt n): qdd = sum_i P_i qdd'_i
        t1 = time.perf_counter()
        # Eq. 13a: task i's least squares on its own block of u.
        blocks = []
        for i, (term, target) in enumerate(zip(tick.terms, tick.targets, strict=True)):
            R = np.zeros((term.jacobian.shape[0], k))
            R[:, i * n : (i + 1) * n] = term.jacobian
            blocks.append((R, target, 1.0))
        problem = self._qp(tick, S, blocks, with_slack=self.limits is not None)
        t2 = time.perf_counter()
        result = self._run(problem)
        u = result.x[:k]
        sigma = result.x[k:]
        slack = np.maximum(sigma * self.dt, 0.0) if sigma.size else np.zeros(n)
        tick.times.update(projectors=t1 - t0, assembly=t2 - t1, solve=time.perf_counter() - t2)
        return S @ u, u.reshape(nt, n), slack, 1, result.solve_time, {"projectors": projectors}
