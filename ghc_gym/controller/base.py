"""The interface and QP assembly shared by the GHC, HQP and weighted-QP controllers.

Every controller solves for joint accelerations with the torque eliminated through the equation
of motion ``M qdd + h = tau + J_c^T w``: the decision variables are acceleration variables ``u``
(the per-task ``qdd'_i`` for GHC, ``qdd`` itself for the baselines) with ``qdd = S u``, and one
slack per joint for the velocity and braking-distance rows. The torque follows as
``tau = M S u + h - J_c^T w``, so the equation of motion holds exactly and the torque bounds are
linear rows on ``u``.

Cost terms common to all controllers (``w_r`` = ``regularization``, ``d`` = ``damping``):

* ``w_r sum_k ||u_k + d v||^2``: the paper's regularization on the accelerations, pulling each
  acceleration variable towards a viscous joint damping ``-d v``; with the posture task deleted,
  this keeps self-motion from coasting. It biases tasks in motion slightly and vanishes at rest.
* ``w_r ||tau - tau_0||^2`` with ``tau_0 = h(q, v) - J_c^T w``: the paper's regularization on the
  torque, taken relative to the torque that compensates gravity, Coriolis and contact forces
  (``= w_r ||M qdd||^2``). Regularizing ``tau`` itself would fight gravity compensation and leave
  a steady-state error under gravity.
* ``slack_weight * sum(s) + sum(s^2)`` on the slacks (an exact L1 penalty: the slacks are zero
  whenever the limits can be met).
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ghc_gym.controller.errors import QPSolveError
from ghc_gym.controller.limits import JointLimits, VelocityBounds, next_velocity_bounds
from ghc_gym.controller.model import RobotModel, RobotState
from ghc_gym.controller.priorities import validate_alpha
from ghc_gym.controller.projector import DEFAULT_EPS
from ghc_gym.controller.qp import DEFAULT_SOLVER, QuadraticProblem, check_solver, solve
from ghc_gym.controller.tasks import Task, TaskTerms

__all__ = ["ControlDiagnostics", "ControlOutput", "Controller"]

_ACTIVE_TOL = 1e-6
#: Excess over a torque bound accepted from a solver and clipped away, per QP solved [N m]
#: (covers HQP's cascade margin).
_TORQUE_TOL = 1e-4


@dataclass
class ControlDiagnostics:
    """What happened in one control tick.

    Attributes:
        controller: controller name (``"ghc"``, ``"hqp"``, ``"weighted"``).
        solver: qpsolvers backend.
        status: ``"optimal"`` (failures raise :class:`~ghc_gym.controller.errors.QPSolveError`).
        n_qp: number of QPs solved (HQP: one per priority level).
        solve_time: time spent in the solver [s].
        compute_time: time of the whole tick [s].
        phase_times: seconds spent per phase: dynamics, tasks, projectors, assembly, solve.
        qdd: ``(n,)`` joint accelerations [rad/s^2].
        qdd_task: ``(nt, n)``: GHC: the intermediate accelerations ``qdd'_i``; HQP: the solution
            of the level that holds task ``i`` (NaN for deleted tasks); weighted: ``qdd`` per row.
        task_errors: ``(nt,)`` norms of the task errors ``x* - x``.
        acceleration_errors: ``(nt,)`` norms of ``J_i qdd + Jdot_i v - xdd_i^d``.
        slack: ``(n,)`` excess of the next velocity over its bound [rad/s], zero when the limits
            hold.
        active_limits: names of the bounds active at the solution, e.g. ``"tau_max[joint2]"``,
            ``"v_max[joint1]"``, ``"q_min[joint4]"`` (braking-distance row).
        projectors: ``(nt, n, n)`` generalized projectors (GHC only, else None).
        levels: priority levels used (HQP only, else None).
        weights: ``(nt,)`` task weights (weighted QP only, else None).
    """

    controller: str
    solver: str
    status: str
    n_qp: int
    solve_time: float
    compute_time: float
    phase_times: dict[str, float]
    qdd: np.ndarray
    qdd_task: np.ndarray
    task_errors: np.ndarray
    acceleration_errors: np.ndarray
    slack: np.ndarray
    active_limits: tuple[str, ...]
    projectors: np.ndarray | None = None
    levels: list[list[int]] | None = None
    weights: np.ndarray | None = None


@dataclass
class ControlOutput:
    """Torques and diagnostics of one tick.

    Attributes:
        tau: ``(n,)`` joint torques [N m], finite and within the torque bounds.
        diagnostics: see :class:`ControlDiagnostics`.
    """

    tau: np.ndarray
    diagnostics: ControlDiagnostics


@dataclass
class _Tick:
    """Per-tick quantities shared by the assembly helpers."""

    state: RobotState
    terms: list[TaskTerms]
    alpha: np.ndarray
    contact_torque: np.ndarray  # J_c^T w [N m]
    bounds: VelocityBounds
    times: dict[str, float] = field(default_factory=dict)


class Controller(ABC):
    """Base class: tasks and limits in, torques out.

    Args:
        model: the robot model.
        tasks: the tasks, in the order of the priority matrix's rows and columns.
        limits: joint limits, or None for none (only the equation of motion).
        dt: control period [s], used by the velocity rows and integrating tasks.
        solver: qpsolvers backend name.
        regularization: ``w_r`` (paper: 0.01), see the module docstring.
        torque_regularization: weight of ``||tau - tau_0||^2``; None uses ``regularization``. With
            0 the GHC cost separates per task, so lower tasks cannot affect higher ones at all.
        damping: ``d`` [s^-1], the viscous damping the regularization pulls towards.
        slack_weight: linear penalty on the limit slacks.
        eps: dependence threshold of Algorithm 1.
        solver_options: extra keyword arguments for the backend.
    """

    name = "base"

    def __init__(
        self,
        model: RobotModel,
        tasks: Sequence[Task],
        limits: JointLimits | None = None,
        *,
        dt: float = 0.001,
        solver: str = DEFAULT_SOLVER,
        regularization: float = 0.01,
        torque_regularization: float | None = None,
        damping: float = 1.0,
        slack_weight: float = 1e4,
        eps: float = DEFAULT_EPS,
        solver_options: dict | None = None,
    ) -> None:
        if not isinstance(model, RobotModel):
            raise TypeError(f"model must be a RobotModel, got {type(model).__name__}")
        self.model = model
        self.tasks = list(tasks)
        if not self.tasks:
            raise ValueError("tasks must name at least one task")
        if not all(isinstance(t, Task) for t in self.tasks):
            raise TypeError("every entry of tasks must be a Task")
        names = [t.name for t in self.tasks]
        if len(set(names)) != len(names):
            raise ValueError(f"task names must be unique, got {names}")
        if limits is not None and limits.n != model.nv:
            raise ValueError(f"limits are for {limits.n} joints, the model has {model.nv}")
        self.limits = limits
        for label, value in (("dt", dt), ("regularization", regularization), ("slack_weight", slack_weight)):
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"{label} must be a positive finite number, got {value!r}")
        if not np.isfinite(damping) or damping < 0:
            raise ValueError(f"damping must be finite and non-negative, got {damping!r}")
        self.dt = float(dt)
        self.solver = check_solver(solver)
        self.regularization = float(regularization)
        if torque_regularization is None:
            torque_regularization = regularization
        if not np.isfinite(torque_regularization) or torque_regularization < 0:
            raise ValueError(
                f"torque_regularization must be finite and non-negative, got {torque_regularization!r}"
            )
        self.torque_regularization = float(torque_regularization)
        self.damping = float(damping)
        self.slack_weight = float(slack_weight)
        self.eps = float(eps)
        self.solver_options = dict(solver_options or {})
        self.task_dims = np.array([t.dim for t in self.tasks], dtype=int)

    @property
    def n_tasks(self) -> int:
        """Number of tasks."""
        return len(self.tasks)

    @property
    def task_names(self) -> tuple[str, ...]:
        """Names of the tasks, in order."""
        return tuple(t.name for t in self.tasks)

    def reset(self) -> None:
        """Reset the tasks' internal state (integrators)."""
        for task in self.tasks:
            task.reset()

    # ------------------------------------------------------------------ the tick
    def compute(
        self,
        q: np.ndarray,
        v: np.ndarray,
        alpha: np.ndarray,
        contact_jacobian: np.ndarray | None = None,
        contact_wrench: np.ndarray | None = None,
    ) -> ControlOutput:
        """Compute the joint torques for one tick.

        Args:
            q: ``(n,)`` joint positions [rad].
            v: ``(n,)`` joint velocities [rad/s].
            alpha: ``(nt, nt)`` priority matrix (see :mod:`ghc_gym.controller.priorities`).
            contact_jacobian: ``(k, n)`` Jacobian of the contact wrench, or None.
            contact_wrench: ``(k,)`` measured wrench applied *by the environment on the robot*,
                or None (no contact).

        Returns:
            Torques and diagnostics.

        Raises:
            ValueError: invalid inputs.
            QPSolveError: the QP could not be solved.
        """
        start = time.perf_counter()
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise ValueError("q and v must be finite")
        alpha = validate_alpha(alpha, self.n_tasks)
        state = self.model.compute(q, v)
        t_dyn = time.perf_counter()
        terms = [task.terms(state, self.dt) for task in self.tasks]
        for task, term in zip(self.tasks, terms, strict=True):
            if term.jacobian.shape != (task.dim, self.model.nv):
                raise ValueError(f"task {task.name!r} returned a Jacobian of shape {term.jacobian.shape}")
        contact_torque = self._contact_torque(contact_jacobian, contact_wrench)
        if self.limits is not None:
            bounds = next_velocity_bounds(self.limits, q, v)
        else:
            inf = np.full(self.model.nv, np.inf)
            no = np.zeros(self.model.nv, dtype=bool)
            bounds = VelocityBounds(-inf, inf, no, no)
        tick = _Tick(state, terms, alpha, contact_torque, bounds)
        tick.times["dynamics"] = t_dyn - start
        tick.times["tasks"] = time.perf_counter() - t_dyn
        qdd, qdd_task, slack, n_qp, solve_time, extra = self._solve(tick)
        tau = state.mass_matrix @ qdd + state.bias - contact_torque
        if not np.all(np.isfinite(tau)):  # solve() already rejects non-finite solutions
            raise ValueError("non-finite torque computed; inputs were probably ill-conditioned")
        if self.limits is not None and self.limits.torque:
            # The bounds are hard rows of the QP: only solver tolerance (and HQP's cascade margin)
            # may remain.
            excess = float(np.max(np.abs(tau) - self.limits.tau_max))
            if excess > _TORQUE_TOL * n_qp + 1e-6 * float(np.max(self.limits.tau_max)):
                raise QPSolveError(
                    f"solver {self.solver!r} returned torques {excess:.3g} N m past their bounds",
                    None,
                    None,
                    self.solver,
                )
            if excess > 0.0:
                # Clip the solver-tolerance excess and keep the equation of motion exact.
                tau = np.clip(tau, -self.limits.tau_max, self.limits.tau_max)
                qdd = np.linalg.solve(state.mass_matrix, tau - state.bias + contact_torque)
        acc_err = np.array(
            [np.linalg.norm(t.jacobian @ qdd + t.drift - t.desired_acceleration) for t in terms]
        )
        diag = ControlDiagnostics(
            controller=self.name,
            solver=self.solver,
            status="optimal",
            n_qp=n_qp,
            solve_time=solve_time,
            compute_time=time.perf_counter() - start,
            phase_times=tick.times,
            qdd=qdd,
            qdd_task=qdd_task,
            task_errors=np.array([np.linalg.norm(t.error) for t in terms]),
            acceleration_errors=acc_err,
            slack=slack,
            active_limits=self._active_limits(tick, qdd, tau),
            **extra,
        )
        return ControlOutput(tau=tau, diagnostics=diag)

    @abstractmethod
    def _solve(self, tick: _Tick) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, float, dict]:
        """Return qdd, qdd_task, slack [rad/s], number of QPs, solve time and extra diagnostics."""

    # ------------------------------------------------------------------ helpers
    def _contact_torque(self, jac: np.ndarray | None, wrench: np.ndarray | None) -> np.ndarray:
        n = self.model.nv
        if jac is None and wrench is None:
            return np.zeros(n)
        if jac is None or wrench is None:
            raise ValueError("contact_jacobian and contact_wrench must be given together")
        J = np.asarray(jac, dtype=float)
        w = np.asarray(wrench, dtype=float).reshape(-1)
        if J.ndim != 2 or J.shape != (w.size, n):
            raise ValueError(
                f"contact_jacobian must have shape (k, {n}) with k = len(contact_wrench) = {w.size}; "
                f"got {J.shape}"
            )
        if not (np.all(np.isfinite(J)) and np.all(np.isfinite(w))):
            raise ValueError("contact_jacobian and contact_wrench must be finite")
        return J.T @ w

    def _qp(
        self,
        tick: _Tick,
        S: np.ndarray,
        cost_blocks: Sequence[tuple[np.ndarray, np.ndarray, float]],
        *,
        offset: np.ndarray | None = None,
        with_slack: bool,
        fixed_slack: np.ndarray | None = None,
        margin: float = 0.0,
    ) -> QuadraticProblem:
        """Assemble the QP over ``x = [u; s]`` with ``qdd = offset + S u``.

        Args:
            tick: per-tick quantities.
            S: ``(n, k)`` map from the acceleration variables ``u`` to ``qdd``.
            cost_blocks: least-squares terms ``weight * ||R u - y||^2`` as ``(R, y, weight)``.
            offset: ``(n,)`` fixed part of ``qdd`` (HQP's higher levels), or None. Without an
                offset the acceleration regularization acts on every ``n``-block of ``u`` (GHC's
                ``qdd'_i``); with one it acts on ``qdd``.
            with_slack: add one slack per joint to the velocity rows.
            fixed_slack: ``(n,)`` slacks [rad/s^2] fixed by an earlier QP (when not with_slack).
            margin: added to the inequality right-hand sides (cascades only, solver tolerance).
        """
        state = tick.state
        n = self.model.nv
        k = S.shape[1]
        ns = n if with_slack else 0
        w_r = self.regularization
        M = state.mass_matrix
        MS = M @ S
        q0 = np.zeros(n) if offset is None else offset
        H = np.zeros((k, k))
        g = np.zeros(k)
        for R, y, weight in cost_blocks:
            H += weight * (R.T @ R)
            g -= weight * (R.T @ y)
        # w_r ||u_b + d v||^2 per block b (or w_r ||qdd + d v||^2 with an offset) ...
        if offset is None:
            H += w_r * np.eye(k)
            g += w_r * self.damping * np.tile(state.v, k // n)
        else:
            H += w_r * (S.T @ S)
            g += w_r * (S.T @ (q0 + self.damping * state.v))
        # ... and w_tau ||M qdd||^2 = w_tau ||tau - tau_0||^2.
        w_t = self.torque_regularization
        H += w_t * (MS.T @ MS)
        g += w_t * (MS.T @ (M @ q0))
        P = np.zeros((k + ns, k + ns))
        P[:k, :k] = 2.0 * H
        q = np.zeros(k + ns)
        q[:k] = 2.0 * g
        if ns:
            P[k:, k:] = 2.0 * np.eye(ns)
            q[k:] = self.slack_weight
        G_rows: list[np.ndarray] = []
        h_rows: list[np.ndarray] = []
        limits = self.limits
        if limits is not None and limits.torque:
            h_bias = state.bias - tick.contact_torque + M @ q0
            G_rows += [np.hstack([MS, np.zeros((n, ns))]), np.hstack([-MS, np.zeros((n, ns))])]
            h_rows += [limits.tau_max - h_bias + margin, limits.tau_max + h_bias + margin]
        b = tick.bounds
        up = np.isfinite(b.upper)
        lo = np.isfinite(b.lower)
        extra = np.zeros(n) if fixed_slack is None else fixed_slack
        if np.any(up) or np.any(lo):
            slack_cols = -np.eye(n) if ns else np.zeros((n, 0))
            rhs_up = (b.upper - state.v) / self.dt - q0 + extra + margin
            rhs_lo = (state.v - b.lower) / self.dt + q0 + extra + margin
            G_rows += [np.hstack([S, slack_cols])[up], np.hstack([-S, slack_cols])[lo]]
            h_rows += [rhs_up[up], rhs_lo[lo]]
        if ns:
            G_rows.append(np.hstack([np.zeros((ns, k)), -np.eye(ns)]))
            h_rows.append(np.zeros(ns))
        G = np.vstack(G_rows) if G_rows else None
        h = np.concatenate(h_rows) if h_rows else None
        return QuadraticProblem(P=P, q=q, G=G, h=h)

    def _run(self, problem: QuadraticProblem, level: int = 0):
        return solve(problem, self.solver, level=level, **self.solver_options)

    def _task_target(self, term: TaskTerms) -> np.ndarray:
        """Right-hand side ``xdd^d - Jdot v`` of a task's least-squares term."""
        return term.desired_acceleration - term.drift

    def _active_limits(self, tick: _Tick, qdd: np.ndarray, tau: np.ndarray) -> tuple[str, ...]:
        names = self.model.joint_names
        active: list[str] = []
        limits = self.limits
        if limits is None:
            return ()
        if limits.torque:
            tol = _ACTIVE_TOL * np.maximum(1.0, limits.tau_max)
            for j in np.flatnonzero(tau >= limits.tau_max - tol):
                active.append(f"tau_max[{names[j]}]")
            for j in np.flatnonzero(tau <= -limits.tau_max + tol):
                active.append(f"tau_min[{names[j]}]")
        v_next = tick.state.v + self.dt * qdd
        b = tick.bounds
        for j in np.flatnonzero(v_next >= b.upper - _ACTIVE_TOL):
            active.append(f"{'q_max' if b.upper_is_position[j] else 'v_max'}[{names[j]}]")
        for j in np.flatnonzero(v_next <= b.lower + _ACTIVE_TOL):
            active.append(f"{'q_min' if b.lower_is_position[j] else 'v_min'}[{names[j]}]")
        return tuple(active)
