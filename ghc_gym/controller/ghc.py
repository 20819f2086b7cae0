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

Solving (an implementation matter, not the method's): when a task has nothing above it
(``P_i = I``, as the top task of any strict hierarchy), the per-task accelerations are eliminated
in closed form and the solver sees a QP over ``2 n`` values instead of ``(nt + 1) n``, with the
same optimum (:class:`_Reduced`); otherwise, or if that QP fails, eq. 13 is solved as it stands.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ghc_gym.controller._linalg import cholesky, solve_lower_transposed, solve_spd
from ghc_gym.controller.base import Controller, _Tick
from ghc_gym.controller.errors import QPSolveError
from ghc_gym.controller.projector import generalized_projectors
from ghc_gym.controller.qp import QuadraticProblem

__all__ = ["GHCController"]


class GHCController(Controller):
    """Generalized hierarchical control (paper, eq. 13). See :class:`Controller` for arguments."""

    name = "ghc"
    _augmented: tuple | None = None

    def _solve(self, tick: _Tick):
        n = self.model.nv
        nt = self.n_tasks
        k = nt * n
        pc = time.perf_counter
        t0 = pc()
        projectors = generalized_projectors(tick.jacobian, tick.alpha, self._dims, self.eps)
        # S = [P_1 ... P_nt]: P_i^T, the same matrix (symmetric), as a view.
        S = projectors.reshape(k, n).T
        t1 = pc()
        assembly = solve = 0.0
        solution = None
        if any(max(row) == 0.0 for row in tick.alpha.tolist()):  # a task has P_i = I
            start = built = pc()
            try:
                reduced = _Reduced(self, tick, projectors, S)
                built = pc()
                result = self._run(reduced.problem, slot="reduced")
                solution = reduced.recover(result.x)
            except (QPSolveError, np.linalg.LinAlgError):
                # Solve eq. 13 as it stands (same optimum); it reports the failure if it fails too,
                # and the tick's status says a QP was retried.
                self._retried += 1
            assembly += built - start
            solve += pc() - built
        if solution is None:
            start = pc()
            problem = self._ghc_qp(tick, S)
            built = pc()
            result = self._run(problem)
            u = result.x[:k]
            solution = S.dot(u), u.reshape(nt, n), result.x[k:]
            assembly += built - start
            solve += pc() - built
        qdd, u, sigma = solution
        slack = sigma * self.dt if sigma.size else np.zeros(n)
        times = tick.times
        times["projectors"] = t1 - t0
        times["assembly"] = assembly
        times["solve"] = solve
        return qdd, u, np.maximum(slack, 0.0), 1, result.solve_time, {"projectors": projectors}

    def _augmented_jacobian(self, tick: _Tick) -> tuple[np.ndarray, np.ndarray]:
        """``[J_pad; sqrt(w_r) I]`` and ``[xdd^d - Jdot v; -sqrt(w_r) d v (per task)]``.

        ``J_pad`` is ``(m, nt n)``: task ``i``'s rows hold ``J_i`` in the columns of ``qdd'_i``.
        Then ``J_aug^T J_aug = D`` (block-diagonal, ``J_i^T J_i + w_r I``) and
        ``J_aug^T y_aug = b`` (``J_i^T (xdd_i^d - Jdot_i v) - w_r d v``): eq. 13's cost without
        the torque term is ``||J_aug u - y_aug||^2``. The arrays are buffers reused every tick.
        """
        n = self.model.nv
        m = int(self.task_dims.sum())
        k = self.n_tasks * n
        root = math.sqrt(self.regularization)
        buffers = self._augmented
        if buffers is None or buffers[0].shape != (m + k, k) or buffers[3] != root:
            rows = np.arange(m)
            task = np.repeat(np.arange(self.n_tasks), self.task_dims)
            index = (rows[:, None] * k + task[:, None] * n + np.arange(n)).reshape(-1)
            J = np.zeros((m + k, k))
            J[m:] = root * np.eye(k)
            buffers = self._augmented = (J, np.empty(m + k), index, root)
        J, y, index, _ = buffers
        J.reshape(-1)[index] = tick.jacobian.reshape(-1)
        np.concatenate(tick.targets, out=y[:m])
        y[m:].reshape(-1, n)[:] = (-root * self.damping) * tick.state.v
        return J, y

    def _ghc_qp(self, tick: _Tick, S: np.ndarray) -> QuadraticProblem:
        """Eq. 13's QP over ``[qdd'_1, ..., qdd'_nt, s]``, assembled from its structure.

        The same problem as :meth:`Controller._qp` with one least-squares block
        ``||J_i qdd'_i + Jdot_i v - xdd_i^d||^2`` per task (tests check it), without the
        ``(m_i, nt n)`` zero-padded blocks: the cost matrix is block-diagonal, ``J_i^T J_i + w_r I``
        per task, plus the torque term ``w_tau (M S)^T (M S)``; the first two parts come from
        :meth:`_augmented_jacobian`.
        """
        state = tick.state
        n = self.model.nv
        MS = state.mass_matrix.dot(S)
        J, y = self._augmented_jacobian(tick)
        H = J.T.dot(J)
        if self.torque_regularization:
            H += self.torque_regularization * MS.T.dot(MS)
        g = np.negative(J.T.dot(y))
        ns = n if self.limits is not None else 0
        return self._assemble(tick, S, MS, H, g, None, ns, None, 0.0)


class _Reduced:
    """Eq. 13's QP with the per-task accelerations eliminated: a QP over ``[xi; s]``, ``2 n`` values.

    The limits and the torque term depend on ``u = [qdd'_1; ...; qdd'_nt]`` only through
    ``qdd = S u``; the rest of the cost, ``u^T D u - 2 b^T u`` with ``D`` block-diagonal
    (``D_i = J_i^T J_i + w_r I``) and ``b_i = J_i^T (xdd_i^d - Jdot_i v) - w_r d v``, has, for a
    given ``qdd``, the minimiser ``u = D^-1 (b + S^T mu)`` with ``W mu = qdd - qdd_0``, where
    ``W = S D^-1 S^T`` and ``qdd_0 = S D^-1 b``, and the value ``mu^T W mu`` plus a constant.
    With the Cholesky factor ``W = L L^T`` and ``xi = L^T mu``: ``qdd = qdd_0 + L xi`` and that
    part of the cost is ``||xi||^2``. The QP over ``[xi; s]`` has the cost
    ``xi^T (I + w_tau (M L)^T (M L)) xi + 2 w_tau (M L)^T M qdd_0 xi`` (well conditioned: its
    Hessian's eigenvalues are at least 1) and the rows of :meth:`Controller._qp` with ``S = L``
    and the offset ``qdd_0``; the slacks' ``s >= 0`` are bounds. Its optimum is eq. 13's, with
    ``n`` variables instead of ``nt n``.

    Used when a task has ``P_i = I`` (nothing above it, as the top task of any strict hierarchy):
    then ``W >= D_i^-1 > 0``, so ``L`` exists and every ``qdd`` is reachable. Tests check the
    solutions against eq. 13 solved as it stands.
    """

    def __init__(self, ctrl: GHCController, tick: _Tick, projectors: np.ndarray, S: np.ndarray) -> None:
        state = tick.state
        n, k = S.shape
        J, y = ctrl._augmented_jacobian(tick)
        D = J.T.dot(J)  # block-diagonal, exactly symmetric
        rhs = np.empty((k, n + 1), order="F")  # [S^T, b], in LAPACK's order
        rhs[:, :n] = projectors.reshape(k, n)
        np.dot(J.T, y, out=rhs[:, n])
        # [D^-1 S^T, D^-1 b], block by block: D is block-diagonal (one n x n block per task), and
        # one dense solve of size nt n costs ~nt^2 times more (milliseconds on the 32-DoF iCub).
        X = np.empty_like(rhs)
        for i in range(k // n):
            block = slice(i * n, (i + 1) * n)
            X[block] = solve_spd(D[block, block], rhs[block])
        W_x0 = S.dot(X)  # [W, qdd_0]
        L = cholesky(W_x0[:, :n])
        x0 = W_x0[:, n]
        ML = state.mass_matrix.dot(L)
        self._X = X
        self._L = L
        self._x0 = x0
        self._n = n
        self.problem = self._problem(ctrl, tick, L, ML, x0)

    @staticmethod
    def _problem(
        ctrl: GHCController, tick: _Tick, L: np.ndarray, ML: np.ndarray, x0: np.ndarray
    ) -> QuadraticProblem:
        """The QP over ``[xi; s]``: :meth:`Controller._assemble`'s, faster in the common case.

        The common case: torque bounds, both velocity bounds of every joint, slacks. Then the
        parts that do not change (``P``'s slack block, the slack weights and columns, the bounds)
        come from :meth:`Controller._template` and the rest is written in place. The velocity
        rows are in velocity units (see :meth:`Controller._assemble`): piqp then needs about a
        third fewer iterations on the recorded ticks.
        """
        n = L.shape[0]
        w_t = ctrl.torque_regularization
        limits = ctrl.limits
        Mx0 = tick.state.mass_matrix.dot(x0)
        if limits is None or not limits.torque or tick.n_up != n or tick.n_lo != n:
            H = ML.T.dot(ML)
            H *= w_t
            H.reshape(-1)[:: n + 1] += 1.0
            g = ML.T.dot(Mx0)
            g *= w_t
            ns = n if limits is not None else 0
            return ctrl._assemble(
                tick, L, ML, H, g, x0, ns, None, 0.0, slack_bounds=True, velocity_units=True
            )
        dt = ctrl.dt
        P0, q0, G0, lb = ctrl._template(n, n, True, 4 * n, True, dt, unit_cost=True)
        root = math.sqrt(2.0 * w_t)
        scaled = ML * root
        P = P0.copy()
        P[:n, :n] += scaled.T.dot(scaled)  # 2 I (the template's) + 2 w_tau (M L)^T (M L)
        q = q0.copy()
        np.multiply(scaled.T.dot(Mx0), root, out=q[:n])  # 2 w_tau (M L)^T M qdd_0
        G = G0.copy()
        G[:n, :n] = ML
        np.negative(ML, out=G[n : 2 * n, :n])
        np.multiply(L, dt, out=G[2 * n : 3 * n, :n])  # velocity rows in [rad/s]
        np.multiply(L, -dt, out=G[3 * n :, :n])
        state = tick.state
        h = np.empty(4 * n)
        h_bias = state.bias + Mx0
        h_bias -= tick.contact_torque
        np.subtract(limits.tau_max, h_bias, out=h[:n])
        np.add(limits.tau_max, h_bias, out=h[n : 2 * n])
        b = tick.bounds
        v_next = dt * x0  # the next velocity at xi = 0, s = 0
        v_next += state.v
        np.subtract(b.upper, v_next, out=h[2 * n : 3 * n])
        np.subtract(v_next, b.lower, out=h[3 * n :])
        return QuadraticProblem(P=P, q=q, G=G, h=h, lb=lb)

    def recover(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``qdd``, the ``(nt, n)`` accelerations ``qdd'_i`` and the slacks from the solution."""
        n = self._n
        xi = x[:n]
        qdd = self._L.dot(xi)
        qdd += self._x0
        mu = solve_lower_transposed(self._L, xi)
        X = self._X
        u = X[:, :n].dot(mu)
        u += X[:, n]
        return qdd, u.reshape(-1, n), x[n:]
