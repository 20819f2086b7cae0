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

import functools
import math
import time
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ghc_gym.controller._linalg import solve_spd
from ghc_gym.controller.compiled import COMPILED_SOLVER, CompiledEngine, unsupported_reason
from ghc_gym.controller.errors import QPSolveError
from ghc_gym.controller.limits import JointLimits, VelocityBounds, next_velocity_bounds
from ghc_gym.controller.model import RobotModel, RobotState
from ghc_gym.controller.priorities import validate_alpha
from ghc_gym.controller.projector import DEFAULT_EPS
from ghc_gym.controller.qp import DEFAULT_SOLVER, QPResult, QPSolver, QuadraticProblem, check_solver
from ghc_gym.controller.tasks import Task, TaskTerms

__all__ = ["ControlDiagnostics", "ControlOutput", "Controller"]

#: The engines a controller can run on (see :class:`Controller`).
ENGINES = ("auto", "compiled", "reference")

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
        status: ``"optimal"``, or ``"optimal (k QP retried)"`` when k QPs needed the backend's
            second settings (:data:`~ghc_gym.controller.qp.SOLVER_RETRY`); failures raise
            :class:`~ghc_gym.controller.errors.QPSolveError`.
        n_qp: number of QPs solved (HQP: one per priority level).
        solve_time: time spent in the solver [s].
        compute_time: time of the whole tick [s].
        phase_times: seconds spent per phase: dynamics, tasks, projectors, assembly, solve
            (the solver calls and the recovery of the variables from their solution).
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
        engine: the engine that computed the tick, ``"compiled"`` or ``"reference"``.
        solver_iterations: iterations of the compiled engine's active-set solver (constraints
            added and dropped), None on the reference engine.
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
    engine: str = "reference"
    solver_iterations: int | None = None


@dataclass
class ControlOutput:
    """Torques and diagnostics of one tick.

    Attributes:
        tau: ``(n,)`` joint torques [N m], finite and within the torque bounds.
        diagnostics: see :class:`ControlDiagnostics`.
    """

    tau: np.ndarray
    diagnostics: ControlDiagnostics


@functools.lru_cache(maxsize=8)
def _no_contact(n: int) -> np.ndarray:
    """``(n,)`` read-only zeros: the contact torque without a contact."""
    zeros = np.zeros(n)
    zeros.flags.writeable = False
    return zeros


class _Tick:
    """Per-tick quantities shared by the assembly helpers."""

    __slots__ = (
        "_jacobian",
        "_target",
        "alpha",
        "bounds",
        "contact_torque",
        "n_lo",
        "n_up",
        "state",
        "targets",
        "terms",
        "times",
    )

    def __init__(
        self,
        state: RobotState,
        terms: list[TaskTerms],
        alpha: np.ndarray,
        contact_torque: np.ndarray,
        bounds: VelocityBounds,
        times: dict[str, float] | None = None,
    ) -> None:
        self.state = state
        self.terms = terms
        self.alpha = alpha
        self.contact_torque = contact_torque  # J_c^T w [N m]
        self.bounds = bounds
        self.times = {} if times is None else times
        #: Right-hand sides ``xdd^d - Jdot v`` of the tasks' least-squares terms.
        self.targets = [term.desired_acceleration - term.drift for term in terms]
        #: Number of finite upper / lower velocity bounds (rows of the QP); a finite sum of
        #: squares means that all are finite.
        n = bounds.upper.shape[0]
        upper, lower = bounds.upper, bounds.lower
        self.n_up = n if math.isfinite(upper.dot(upper)) else int(np.count_nonzero(np.isfinite(upper)))
        self.n_lo = n if math.isfinite(lower.dot(lower)) else int(np.count_nonzero(np.isfinite(lower)))
        self._jacobian: np.ndarray | None = None
        self._target: np.ndarray | None = None

    @property
    def jacobian(self) -> np.ndarray:
        """``(m, n)`` the tasks' Jacobians stacked (eq. 10)."""
        if self._jacobian is None:
            self._jacobian = np.concatenate([term.jacobian for term in self.terms])
        return self._jacobian

    @property
    def target(self) -> np.ndarray:
        """``(m,)`` the targets stacked."""
        if self._target is None:
            self._target = np.concatenate(self.targets)
        return self._target

    @property
    def up(self) -> np.ndarray:
        """``(n,)`` bool: finite upper velocity bound."""
        return np.isfinite(self.bounds.upper)

    @property
    def lo(self) -> np.ndarray:
        """``(n,)`` bool: finite lower velocity bound."""
        return np.isfinite(self.bounds.lower)


class Controller(ABC):
    """Base class: tasks and limits in, torques out.

    Args:
        model: the robot model.
        tasks: the tasks, in the order of the priority matrix's rows and columns.
        limits: joint limits, or None for none (only the equation of motion).
        dt: control period [s], used by the velocity rows and integrating tasks.
        solver: the QP solver: on the compiled engine ``"dual_active_set"`` (its own), on the
            reference engine any qpsolvers backend name; None for the engine's default
            (``"dual_active_set"``, resp. ``"piqp"``).
        regularization: ``w_r`` (paper: 0.01), see the module docstring.
        torque_regularization: weight of ``||tau - tau_0||^2``; None uses ``regularization``. With
            0 the GHC cost separates per task, so lower tasks cannot affect higher ones at all.
        damping: ``d`` [s^-1], the viscous damping the regularization pulls towards.
        slack_weight: linear penalty on the limit slacks.
        eps: dependence threshold of Algorithm 1.
        solver_options: extra keyword arguments for the backend.
        engine: ``"auto"`` (the compiled engine where it supports the controller, its tasks and
            the solver, the reference engine otherwise), ``"compiled"`` (raises ValueError with
            the reason if it cannot run) or ``"reference"`` (numpy, any qpsolvers backend). The
            engine chosen is :attr:`engine`; :attr:`engine_reason` says why the compiled one was
            not used.
    """

    name = "base"

    def __init__(
        self,
        model: RobotModel,
        tasks: Sequence[Task],
        limits: JointLimits | None = None,
        *,
        dt: float = 0.001,
        solver: str | None = None,
        regularization: float = 0.01,
        torque_regularization: float | None = None,
        damping: float = 1.0,
        slack_weight: float = 1e4,
        eps: float = DEFAULT_EPS,
        solver_options: dict | None = None,
        engine: str = "auto",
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
        if engine not in ENGINES:
            raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
        if solver is not None and not isinstance(solver, str):
            raise TypeError(f"solver must be a solver name or None, got {solver!r}")
        if solver_options is not None and not isinstance(solver_options, dict):
            raise TypeError(f"solver_options must be a dict or None, got {solver_options!r}")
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
        if not math.isfinite(self.eps) or self.eps <= 0.0:
            raise ValueError(f"eps must be a positive finite number, got {eps!r}")
        self.solver_options = dict(solver_options or {})
        self.task_dims = np.array([t.dim for t in self.tasks], dtype=int)
        self._dims = tuple(self.task_dims.tolist())
        self._jacobian_shapes = [(t.dim, model.nv) for t in self.tasks]
        starts = np.concatenate([[0], np.cumsum(self.task_dims)[:-1]])
        self._task_starts = starts if np.all(self.task_dims > 0) else None
        # One solver (and workspace) per QP of a tick, rebuilt if solver or options change.
        self._solvers: dict[tuple[int, str], QPSolver] = {}
        self._solver_key: tuple | None = None
        self._templates: dict[tuple, tuple] = {}
        self._thresholds: tuple | None = None
        self._valid_alpha = b""
        self._retried = 0  # QPs of the current tick solved only by a second attempt
        self._compiled: CompiledEngine | None = None
        reason = "engine='reference' was asked for"
        if engine != "reference":
            reason = unsupported_reason(self, solver, self.solver_options)
            if engine == "compiled" and reason:
                raise ValueError(f"engine='compiled' cannot run this controller: {reason}")
        #: Why the compiled engine is not used ("" when it is).
        self.engine_reason = reason
        if not reason:
            self.solver = COMPILED_SOLVER
            self._compiled = CompiledEngine(self)
        else:
            self.solver = check_solver(DEFAULT_SOLVER if solver is None else solver)

    @property
    def engine(self) -> str:
        """The engine that computes the ticks: ``"compiled"`` or ``"reference"``."""
        return "reference" if self._compiled is None else "compiled"

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_solvers"] = {}  # solver workspaces are rebuilt on use
        state["_solver_key"] = None
        return state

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
        # A finite sum of squares means finite entries (cheap); else the exact test.
        if not math.isfinite(q.dot(q) + v.dot(v)) and not (np.isfinite(q).all() and np.isfinite(v).all()):
            raise ValueError("q and v must be finite")
        alpha = np.array(alpha, dtype=float)
        if alpha.shape != (self.n_tasks, self.n_tasks) or alpha.tobytes() != self._valid_alpha:
            alpha = validate_alpha(alpha, self.n_tasks)
            self._valid_alpha = alpha.tobytes()  # the same matrix again needs no checks
        contact_torque = self._contact_torque(contact_jacobian, contact_wrench)
        if self._compiled is not None:
            contact = None if contact_jacobian is None else contact_torque
            return self._compiled.output(q, v, alpha, contact, start)
        tick = self._build_tick(q, v, alpha, contact_torque, start)
        state, terms = tick.state, tick.terms
        self._retried = 0
        qdd, qdd_task, slack, n_qp, solve_time, extra = self._solve(tick)
        M = state.mass_matrix
        tau = M.dot(qdd)
        tau += state.bias
        if contact_jacobian is not None:
            tau -= contact_torque
        values = tau.tolist()  # Python floats: cheaper than numpy for n values
        if not all(map(math.isfinite, values)):  # solve() already rejects non-finite solutions
            raise ValueError("non-finite torque computed; inputs were probably ill-conditioned")
        if self.limits is not None and self.limits.torque:
            # The bounds are hard rows of the QP: only solver tolerance (and HQP's cascade margin)
            # may remain.
            tau_max = self.limits.tau_max
            _, _, bound, accepted = self._torque_thresholds(self.limits)
            excess = max(abs(t) - b for t, b in zip(values, bound, strict=True))
            if excess > _TORQUE_TOL * n_qp + accepted:
                raise QPSolveError(
                    f"solver {self.solver!r} returned torques {excess:.3g} N m past their bounds",
                    None,
                    None,
                    self.solver,
                )
            if excess > 0.0:
                # Clip the solver-tolerance excess and keep the equation of motion exact.
                clipped = np.minimum(tau, tau_max)
                np.maximum(clipped, -tau_max, out=clipped)
                qdd = qdd + solve_spd(M, clipped - tau)
                tau = clipped
        if self._task_starts is not None:  # every task has rows: reduce the stacked residual
            residual = tick.jacobian.dot(qdd)
            residual -= tick.target
            residual *= residual
            acc_errors = np.sqrt(np.add.reduceat(residual, self._task_starts))
        else:
            errors = [t.jacobian.dot(qdd) - y for t, y in zip(terms, tick.targets, strict=True)]
            acc_errors = np.array([math.sqrt(e.dot(e)) for e in errors])
        diag = ControlDiagnostics(
            controller=self.name,
            solver=self.solver,
            status="optimal" if not self._retried else f"optimal ({self._retried} QP retried)",
            n_qp=n_qp,
            solve_time=solve_time,
            compute_time=0.0,
            phase_times=tick.times,
            qdd=qdd,
            qdd_task=qdd_task,
            task_errors=np.array([math.sqrt(t.error.dot(t.error)) for t in terms]),
            acceleration_errors=acc_errors,
            slack=slack,
            active_limits=self._active_limits(tick, qdd, tau),
            **extra,
        )
        diag.compute_time = time.perf_counter() - start
        return ControlOutput(tau=tau, diagnostics=diag)

    @abstractmethod
    def _solve(self, tick: _Tick) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, float, dict]:
        """Return qdd, qdd_task, slack [rad/s], number of QPs, solve time and extra diagnostics."""

    # ------------------------------------------------------------------ helpers
    def _build_tick(
        self,
        q: np.ndarray,
        v: np.ndarray,
        alpha: np.ndarray,
        contact_torque: np.ndarray,
        start: float | None = None,
    ) -> _Tick:
        """Dynamics, task terms and velocity bounds of one tick (inputs already validated).

        Args:
            q: ``(n,)`` joint positions [rad].
            v: ``(n,)`` joint velocities [rad/s].
            alpha: ``(nt, nt)`` valid priority matrix.
            contact_torque: ``(n,)`` ``J_c^T w``.
            start: ``time.perf_counter()`` at the start of the tick (the dynamics phase time
                counts from it); now by default.
        """
        start = time.perf_counter() if start is None else start
        state = self.model.compute(q, v)
        t_dyn = time.perf_counter()
        n = self.model.nv
        terms = [task.terms(state, self.dt) for task in self.tasks]
        if [term.jacobian.shape for term in terms] != self._jacobian_shapes:
            for task, term in zip(self.tasks, terms, strict=True):
                if term.jacobian.shape != (task.dim, n):
                    raise ValueError(f"task {task.name!r} returned a Jacobian of shape {term.jacobian.shape}")
        if self.limits is not None:
            bounds = next_velocity_bounds(self.limits, q, v)
        else:
            inf = np.full(n, np.inf)
            no = np.zeros(n, dtype=bool)
            bounds = VelocityBounds(-inf, inf, no, no)
        tick = _Tick(state, terms, alpha, contact_torque, bounds)
        tick.times["dynamics"] = t_dyn - start
        tick.times["tasks"] = time.perf_counter() - t_dyn
        return tick

    def _contact_torque(self, jac: np.ndarray | None, wrench: np.ndarray | None) -> np.ndarray:
        n = self.model.nv
        if jac is None and wrench is None:
            return _no_contact(n)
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
        w_r = self.regularization
        M = state.mass_matrix
        MS = M.dot(S)
        H = np.zeros((k, k))
        g = np.zeros(k)
        for R, y, weight in cost_blocks:
            if weight == 1.0:
                H += R.T.dot(R)
                g -= R.T.dot(y)
            else:
                H += weight * R.T.dot(R)
                g -= weight * R.T.dot(y)
        # w_r ||u_b + d v||^2 per block b (or w_r ||qdd + d v||^2 with an offset) ...
        if offset is None:
            H.reshape(-1)[:: k + 1] += w_r
            g += np.tile(w_r * self.damping * state.v, k // n)
        else:
            H += w_r * S.T.dot(S)
            g += w_r * S.T.dot(offset + self.damping * state.v)
        # ... and w_tau ||M qdd||^2 = w_tau ||tau - tau_0||^2.
        w_t = self.torque_regularization
        if w_t:
            H += w_t * MS.T.dot(MS)
            if offset is not None:
                g += w_t * MS.T.dot(M.dot(offset))
        return self._assemble(tick, S, MS, H, g, offset, n if with_slack else 0, fixed_slack, margin)

    def _assemble(
        self,
        tick: _Tick,
        S: np.ndarray,
        MS: np.ndarray,
        H: np.ndarray,
        g: np.ndarray,
        offset: np.ndarray | None,
        ns: int,
        fixed_slack: np.ndarray | None,
        margin: float,
        slack_bounds: bool = False,
        velocity_units: bool = False,
    ) -> QuadraticProblem:
        """The QP of cost ``u^T H u + 2 g^T u`` plus the slack terms, with the limit rows.

        Args:
            tick: per-tick quantities.
            S: ``(n, k)`` map from ``u`` to ``qdd`` (without the offset).
            MS: ``M S``.
            H: ``(k, k)`` cost matrix on ``u``.
            g: ``(k,)`` linear cost on ``u``.
            offset: see :meth:`_qp`.
            ns: number of slack variables (0 or ``n``).
            fixed_slack: see :meth:`_qp`.
            margin: see :meth:`_qp`.
            slack_bounds: ``s >= 0`` as lower bounds ``lb`` instead of rows of ``G``.
            velocity_units: the velocity rows multiplied by ``dt``, as bounds on the next
                velocity change [rad/s] instead of on the acceleration [rad/s^2] (the same
                constraints, better balanced against the torque rows for an interior-point
                solver); applied before the margin.
        """
        state = tick.state
        n = self.model.nv
        k = S.shape[1]
        limits = self.limits
        torque = limits is not None and limits.torque
        bounds_only = bool(ns) and slack_bounds
        n_up, n_lo = tick.n_up, tick.n_lo
        n_rows = (2 * n if torque else 0) + n_up + n_lo + (0 if bounds_only else ns)
        P0, q0, G0, lb = self._template(k, ns, bounds_only, n_rows, n_up == n and n_lo == n)
        P = P0.copy()
        np.multiply(H, 2.0, out=P[:k, :k])
        q = q0.copy()
        np.multiply(g, 2.0, out=q[:k])
        if n_rows == 0:
            return QuadraticProblem(P=P, q=q, lb=lb)
        G = G0.copy()
        h = np.zeros(n_rows)  # the slack rows' right-hand side stays zero
        row = 0
        if torque:
            h_bias = state.bias - tick.contact_torque
            if offset is not None:
                h_bias += state.mass_matrix.dot(offset)
            G[:n, :k] = MS
            np.negative(MS, out=G[n : 2 * n, :k])
            np.subtract(limits.tau_max, h_bias, out=h[:n])
            np.add(limits.tau_max, h_bias, out=h[n : 2 * n])
            row = 2 * n
        if n_up or n_lo:
            b = tick.bounds
            v = state.v
            if n_up == n and n_lo == n:
                G[row : row + n, :k] = S
                np.negative(S, out=G[row + n : row + 2 * n, :k])
                rhs_up = h[row : row + n]
                rhs_lo = h[row + n : row + 2 * n]
                np.subtract(b.upper, v, out=rhs_up)
                np.subtract(v, b.lower, out=rhs_lo)
                rhs_up /= self.dt
                rhs_lo /= self.dt
            else:
                up, lo = tick.up, tick.lo
                rhs_up = ((b.upper - v) / self.dt)[up]
                rhs_lo = ((v - b.lower) / self.dt)[lo]
                G[row : row + n_up, :k] = S[up]
                G[row + n_up : row + n_up + n_lo, :k] = -S[lo]
                if ns:
                    G[np.arange(row, row + n_up), k + np.flatnonzero(up)] = -1.0
                    G[np.arange(row + n_up, row + n_up + n_lo), k + np.flatnonzero(lo)] = -1.0
            if offset is not None:
                rhs_up -= offset if n_up == n else offset[up]
                rhs_lo += offset if n_lo == n else offset[lo]
            if fixed_slack is not None:
                rhs_up += fixed_slack if n_up == n else fixed_slack[up]
                rhs_lo += fixed_slack if n_lo == n else fixed_slack[lo]
            if n_up != n or n_lo != n:
                h[row : row + n_up] = rhs_up
                h[row + n_up : row + n_up + n_lo] = rhs_lo
            if velocity_units:
                G[row : row + n_up + n_lo] *= self.dt
                h[row : row + n_up + n_lo] *= self.dt
            row += n_up + n_lo
        if margin:
            h[:row] += margin
        return QuadraticProblem(P=P, q=q, G=G, h=h, lb=lb)

    def _template(
        self,
        k: int,
        ns: int,
        bounds_only: bool,
        n_rows: int,
        all_bounds: bool,
        slack_entry: float = 1.0,
        unit_cost: bool = False,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
        """The parts of ``P``, ``q``, ``G`` and ``lb`` that only depend on the dimensions.

        ``P``'s slack block ``2 I``, ``q``'s slack weights, ``G``'s slack columns (``-1`` on the
        ``s >= 0`` rows, the last ``ns`` rows, and, with ``all_bounds`` (every joint has both
        velocity bounds), ``-slack_entry`` on the velocity rows), ``lb`` (``-inf`` for ``u``, 0
        for ``s``, when the slacks are bounds) and, with ``unit_cost``, ``2 I`` in ``P``'s ``u``
        block. The templates are copied, never handed out, except ``lb``, which is read-only.
        """
        limits = self.limits
        torque = limits is not None and limits.torque
        key = (k, ns, bounds_only, n_rows, all_bounds, slack_entry, unit_cost, self.slack_weight, torque)
        cached = self._templates.get(key)
        if cached is not None:
            return cached
        n = self.model.nv
        size = k + ns
        P = np.zeros((size, size))
        if unit_cost:
            P[:k, :k] = 2.0 * np.eye(k)
        q = np.zeros(size)
        G = np.zeros((n_rows, size))
        lb = None
        if ns:
            P[k:, k:] = 2.0 * np.eye(ns)
            q[k:] = self.slack_weight
            if bounds_only:
                lb = np.concatenate([np.full(k, -np.inf), np.zeros(ns)])
                lb.flags.writeable = False
            else:
                G[n_rows - ns :, k:] = -np.eye(ns)
            if all_bounds:
                row = 2 * n if torque else 0
                G[row : row + n, k:] = -slack_entry * np.eye(n)
                G[row + n : row + 2 * n, k:] = -slack_entry * np.eye(n)
        self._templates[key] = (P, q, G, lb)
        return P, q, G, lb

    def _run(self, problem: QuadraticProblem, level: int = 0, slot: str = "") -> QPResult:
        """Solve with the workspace kept for this QP of the tick (``level``, ``slot``)."""
        key = (self.solver, self.solver_options)
        if key != self._solver_key:  # first call, or solver / options changed since
            self._solvers = {}
            self._solver_key = (self.solver, dict(self.solver_options))
        solver = self._solvers.get((level, slot))
        if solver is None:
            solver = self._solvers[level, slot] = QPSolver(self.solver, **self.solver_options)
        result = solver.solve(problem, level)
        if result.status != "optimal":
            self._retried += 1
        return result

    def _active_limits(self, tick: _Tick, qdd: np.ndarray, tau: np.ndarray) -> tuple[str, ...]:
        limits = self.limits
        if limits is None:
            return ()
        # On Python floats: the same IEEE arithmetic as numpy's, cheaper for n values.
        names = self.model.joint_names
        active: list[str] = []
        if limits.torque:
            at_max, at_min, _, _ = self._torque_thresholds(limits)
            values = tau.tolist()
            active += [f"tau_max[{names[j]}]" for j, t in enumerate(values) if t >= at_max[j]]
            active += [f"tau_min[{names[j]}]" for j, t in enumerate(values) if t <= at_min[j]]
        v_next = (tick.state.v + self.dt * qdd).tolist()
        b = tick.bounds
        ub, lb = b.upper.tolist(), b.lower.tolist()
        upper = [j for j, x in enumerate(v_next) if x >= ub[j] - _ACTIVE_TOL]
        lower = [j for j, x in enumerate(v_next) if x <= lb[j] + _ACTIVE_TOL]
        if upper:
            flags = b.upper_is_position
            active += [f"{'q_max' if flags[j] else 'v_max'}[{names[j]}]" for j in upper]
        if lower:
            flags = b.lower_is_position
            active += [f"{'q_min' if flags[j] else 'v_min'}[{names[j]}]" for j in lower]
        return tuple(active)

    def _torque_thresholds(self, limits: JointLimits) -> tuple[list[float], list[float], list[float], float]:
        """Thresholds on the torques, as Python floats, cached per limits object.

        Returns:
            The torques above / below which a torque bound counts as active, the bounds, and
            the excess over them accepted beside the solver tolerance (``1e-6 max(tau_max)``).
        """
        cached = self._thresholds
        if cached is not None and cached[0] is limits:
            return cached[1:]
        tau_max = limits.tau_max
        tol = _ACTIVE_TOL * np.maximum(1.0, tau_max)
        self._thresholds = (
            limits,
            (tau_max - tol).tolist(),
            (tol - tau_max).tolist(),
            tau_max.tolist(),
            1e-6 * float(np.max(tau_max)),
        )
        return self._thresholds[1:]
