"""The interface shared by the GHC, HQP and weighted-QP controllers, and their formulation.

Every controller solves for joint accelerations with the torque eliminated through the equation
of motion ``M qdd + h = tau + J_c^T w``: the decision variables are acceleration variables ``u``
(the per-task ``qdd'_i`` for GHC, ``qdd`` itself for the baselines) with ``qdd = S u``, and one
slack per joint for the velocity and braking-distance rows. The torque follows as
``tau = M S u + h - J_c^T w``, so the equation of motion holds exactly and the torque bounds are
linear rows on ``u`` (:mod:`ghc_gym.controller.assembly`).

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

A controller is a *description* (model, tasks, limits, weights) and runs on an *engine*. This
module is the reference engine (with :mod:`~ghc_gym.controller.assembly`,
:mod:`~ghc_gym.controller.qp` and the controllers' ``_solve``: numpy, any qpsolvers backend); a
controller class with another implementation of its tick supplies it through
:meth:`Controller._fast_engine` (GHC: the compiled engine of :mod:`ghc_gym.controller.compiled`).
The base class knows no engine but its own.

Settings assigned after construction (``limits``, the weights, ``eps``, ``dt``,
``max_task_acceleration``, ``solver_options``) are checked as at construction and take effect at
the next tick on every engine; ``model``, ``tasks`` and ``solver`` are fixed (assigning one raises).
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from ghc_gym.controller import assembly
from ghc_gym.controller.constants import ACTIVE_TOL, PENALTY_GROWTH, TORQUE_REL_TOL, TORQUE_TOL
from ghc_gym.controller.diagnostics import ControlDiagnostics, ControlOutput
from ghc_gym.controller.errors import QPSolveError
from ghc_gym.controller.limits import JointLimits, VelocityBounds, next_velocity_bounds
from ghc_gym.controller.model import RobotModel, RobotState
from ghc_gym.controller.priorities import validate_alpha
from ghc_gym.controller.projector import DEFAULT_EPS
from ghc_gym.controller.qp import (
    DEFAULT_SOLVER,
    QPResult,
    QuadraticProblem,
    check_solver,
    check_solver_options,
    solve,
)
from ghc_gym.controller.tasks import Task, TaskTerms

__all__ = ["ENGINES", "NUMERIC_SETTINGS", "ControlDiagnostics", "ControlOutput", "Controller"]

#: The engines a controller can run on (see :class:`Controller`).
ENGINES = ("auto", "compiled", "reference")

#: Smallest ``regularization``: below it ``J^T J + w_r I`` is singular in double precision for
#: the Jacobians here (entries up to ~1, products up to ~1: a condition number of 1e12 at most).
MIN_REGULARIZATION = 1e-12
#: Settings checked again when assigned after construction, and those that cannot change.
#: The weights and tolerances, numbers all (the envs check the kind of these options too).
NUMERIC_SETTINGS = (
    "regularization",
    "torque_regularization",
    "damping",
    "slack_weight",
    "eps",
    "max_task_acceleration",
)
_SETTINGS = ("limits", "dt", *NUMERIC_SETTINGS, "solver_options")
_FIXED = ("model", "tasks", "solver")


class _Tick:
    """The state of one tick: dynamics, task terms, priorities, contact and velocity bounds."""

    def __init__(
        self,
        state: RobotState,
        terms: list[TaskTerms],
        alpha: np.ndarray,
        contact_torque: np.ndarray,
        bounds: VelocityBounds,
        max_task_acceleration: float = math.inf,
    ) -> None:
        self.state = state
        self.terms = terms
        self.alpha = alpha
        self.contact_torque = contact_torque  # J_c^T w [N m]
        self.bounds = bounds
        self.times: dict[str, float] = {}
        #: Right-hand sides ``y_i = xdd_i^d - Jdot_i v`` of the tasks' least-squares terms,
        #: saturated (see :class:`Controller`, ``max_task_acceleration``).
        self.targets = [
            _saturated(term.desired_acceleration - term.drift, max_task_acceleration) for term in terms
        ]
        #: ``(m, n)`` the tasks' Jacobians stacked (eq. 10).
        self.jacobian = np.concatenate([term.jacobian for term in terms])


def _saturated(y: np.ndarray, max_task_acceleration: float) -> np.ndarray:
    """``y`` scaled down to ``||y|| <= max_task_acceleration sqrt(len(y))``."""
    bound = max_task_acceleration * math.sqrt(y.size)
    norm = float(np.linalg.norm(y))
    return y * (bound / norm) if norm > bound else y


def _number(label: str, value: float, *, positive: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise TypeError(f"{label} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value) or value < 0 or (positive and value == 0):
        kind = "positive" if positive else "non-negative"
        raise ValueError(f"{label} must be a {kind} finite number, got {value!r}")
    return value


class FastEngine(Protocol):
    """What a controller's own implementation of its tick supplies (see :meth:`Controller._fast_engine`)."""

    name: str
    solver: str

    def output(
        self, q: np.ndarray, v: np.ndarray, alpha: np.ndarray, contact_torque: np.ndarray | None, start: float
    ) -> ControlOutput:
        """One tick from validated inputs."""

    def invalidate(self) -> None:
        """The description changed: rebuild before the next tick."""

    def check_solver_options(self, options: dict) -> None:
        """Raise ValueError if the engine's solver does not take ``options``."""


class Controller(ABC):
    """Base class: tasks and limits in, torques out.

    Args:
        model: the robot model.
        tasks: the tasks, in the order of the priority matrix's rows and columns.
        limits: joint limits, or None for none (only the equation of motion).
        dt: control period [s], used by the velocity rows and integrating tasks.
        solver: the QP solver: on the compiled engine ``"dual_active_set"`` (its own) or
            ``"daqp"`` (DAQP built into it), on the reference engine any qpsolvers backend name;
            None for the engine's default (``"dual_active_set"``, resp. ``"piqp"``). With
            ``engine="auto"``, ``"daqp"`` runs on the compiled engine.
        regularization: ``w_r`` (paper: 0.01), see the module docstring.
        torque_regularization: weight of ``||tau - tau_0||^2``; None uses ``regularization``. With
            0 the GHC cost separates per task, so lower tasks cannot affect higher ones at all.
        damping: ``d`` [s^-1], the viscous damping the regularization pulls towards.
        slack_weight: linear penalty on the limit slacks (scaled up, per tick, from states past a
            velocity bound: see :meth:`_slack_weight`).
        eps: dependence threshold of Algorithm 1.
        max_task_acceleration: ``a_max`` [m/s^2 or rad/s^2]: each task's right-hand side
            ``y_i = xdd_i^d - Jdot_i v`` is scaled down (direction kept) to
            ``||y_i|| <= a_max sqrt(m_i)`` before the QP. The limit slacks' penalty
            (``slack_weight``) then outweighs the tasks' pull at any distance from their targets,
            so the limits hold whenever they can be met, however far a target. The default 300
            is above what the tasks ask in operation here (a 1.5 m error asks 45 m/s^2, a
            posture 2 rad away 60 rad/s^2 per joint).
        solver_options: settings of the reference engine's backend, checked against it here
            (:func:`~ghc_gym.controller.qp.check_solver_options`); the compiled engine's solvers
            take none.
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
        max_task_acceleration: float = 300.0,
        solver_options: dict | None = None,
        engine: str = "auto",
    ) -> None:
        if not isinstance(model, RobotModel):
            raise TypeError(f"model must be a RobotModel, got {type(model).__name__}")
        if isinstance(tasks, Task) or not isinstance(tasks, Sequence):
            raise TypeError(f"tasks must be a sequence of Task, got {tasks!r}")
        tasks = list(tasks)
        if not tasks:
            raise ValueError("tasks must name at least one task")
        if not all(isinstance(t, Task) for t in tasks):
            raise TypeError("every entry of tasks must be a Task")
        names = [t.name for t in tasks]
        if len(set(names)) != len(names):
            raise ValueError(f"task names must be unique, got {names}")
        object.__setattr__(self, "model", model)
        object.__setattr__(self, "tasks", tasks)
        self._fast: FastEngine | None = None
        self.limits = limits
        self.dt = dt
        self.regularization = regularization
        self.torque_regularization = (
            regularization if torque_regularization is None else (torque_regularization)
        )
        self.damping = damping
        self.slack_weight = slack_weight
        self.eps = eps
        self.max_task_acceleration = max_task_acceleration
        if not isinstance(engine, str) or engine not in ENGINES:
            raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
        if solver is not None and not isinstance(solver, str):
            raise TypeError(f"solver must be a solver name or None, got {solver!r}")
        if solver_options is not None and not isinstance(solver_options, dict):
            raise TypeError(f"solver_options must be a dict or None, got {solver_options!r}")
        options = dict(solver_options or {})
        self.task_dims = np.array([t.dim for t in self.tasks], dtype=int)
        self._valid_alpha = b""
        self._retried = 0  # QPs of the current tick solved only by a second attempt
        fast, reason = (None, "engine='reference' was asked for")
        if engine != "reference":
            fast, reason = self._fast_engine(solver, options)
            if engine == "compiled" and fast is None:
                raise ValueError(f"engine='compiled' cannot run this controller: {reason}")
        #: Why the reference engine runs the ticks ("" when another engine does).
        self.engine_reason = reason
        if fast is not None:
            object.__setattr__(self, "solver", fast.solver)
        else:
            object.__setattr__(self, "solver", check_solver(DEFAULT_SOLVER if solver is None else solver))
        self._fast = fast
        self.solver_options = options

    def _fast_engine(self, solver: str | None, solver_options: dict) -> tuple[FastEngine | None, str]:
        """Another implementation of this controller's tick, or None and why not (default: none).

        Called at the end of construction (the description is set; ``solver`` is not yet).
        """
        return None, f"the compiled engine runs GHC only, not {self.name!r}"

    def __setattr__(self, name: str, value: Any) -> None:
        if name in _FIXED:
            raise AttributeError(f"{name} is fixed at construction; build a new controller to change it")
        if name in _SETTINGS:
            value = self._checked_setting(name, value)
            object.__setattr__(self, name, value)
            fast = self.__dict__.get("_fast")
            if fast is not None:
                fast.invalidate()  # the next tick runs with the new setting
            return
        object.__setattr__(self, name, value)

    def _checked_setting(self, name: str, value: Any) -> Any:
        """A setting checked as at construction (see the class's arguments).

        Raises:
            TypeError: a value of the wrong kind.
            ValueError: a value out of range.
        """
        if name == "limits":
            if value is not None and not isinstance(value, JointLimits):
                raise TypeError(f"limits must be a JointLimits or None, got {type(value).__name__}")
            if value is not None and value.n != self.model.nv:
                raise ValueError(f"limits are for {value.n} joints, the model has {self.model.nv}")
            return value
        if name == "solver_options":
            if not isinstance(value, dict):
                raise TypeError(f"solver_options must be a dict, got {value!r}")
            if "solver" in self.__dict__:  # construction checks them once the solver is known
                self._check_solver_options(dict(value))
            return dict(value)
        if name == "regularization":
            value = _number(name, value, positive=True)
            if value < MIN_REGULARIZATION:
                raise ValueError(
                    f"regularization must be at least {MIN_REGULARIZATION:g} (below it the task terms "
                    f"J^T J + w_r I are singular in double precision and every QP fails), got {value!r}"
                )
            return value
        positive = name not in ("torque_regularization", "damping")
        return _number(name, value, positive=positive)

    def _check_solver_options(self, options: dict) -> None:
        """Raise if the controller's solver does not take ``options``."""
        fast = self.__dict__.get("_fast")
        if fast is not None:
            fast.check_solver_options(options)
        else:
            check_solver_options(self.solver, options)

    @property
    def engine(self) -> str:
        """The engine that computes the ticks: ``"compiled"`` or ``"reference"``."""
        return "reference" if self._fast is None else self._fast.name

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
            TypeError: an argument that is not an array of numbers.
            ValueError: an argument of the wrong shape or not finite.
            QPSolveError: the QP could not be solved.
        """
        start = time.perf_counter()
        n = self.model.nv
        q = self._joint_vector("q", q, n)
        v = self._joint_vector("v", v, n)
        alpha = np.asarray(alpha, dtype=float)
        if alpha.shape != (self.n_tasks, self.n_tasks) or alpha.tobytes() != self._valid_alpha:
            alpha = validate_alpha(alpha, self.n_tasks)
            self._valid_alpha = alpha.tobytes()  # the same matrix again needs no checks
        contact_torque = self._contact_torque(contact_jacobian, contact_wrench)
        if self._fast is not None:
            return self._fast.output(q, v, alpha, contact_torque, start)
        tick = self._build_tick(q, v, alpha, np.zeros(n) if contact_torque is None else contact_torque)
        self._retried = 0
        qdd, qdd_task, slack, n_qp, solve_time, extra = self._solve(tick)
        state = tick.state
        M = state.mass_matrix
        tau = M @ qdd + state.bias - tick.contact_torque
        if not np.all(np.isfinite(tau)):
            raise ValueError("non-finite torque computed; inputs were probably ill-conditioned")
        if self.limits is not None and self.limits.torque:
            # The bounds are hard rows of the QP: only solver tolerance (and HQP's cascade margin)
            # may remain.
            tau_max = self.limits.tau_max
            excess = float(np.max(np.abs(tau) - tau_max))
            if excess > TORQUE_TOL * n_qp + TORQUE_REL_TOL * float(np.max(tau_max)):
                raise QPSolveError(
                    f"solver {self.solver!r} returned torques {excess:.3g} N m past their bounds",
                    None,
                    None,
                    self.solver,
                )
            if excess > 0.0:  # clip the solver-tolerance excess and keep the equation of motion exact
                clipped = np.clip(tau, -tau_max, tau_max)
                qdd = qdd + np.linalg.solve(M, clipped - tau)
                tau = clipped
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
            task_errors=np.array([np.linalg.norm(t.error) for t in tick.terms]),
            acceleration_errors=np.array(
                [np.linalg.norm(t.jacobian @ qdd - y) for t, y in zip(tick.terms, tick.targets, strict=True)]
            ),
            slack=slack,
            active_limits=self._active_limits(tick, qdd, tau),
            engine="reference",
            retries=self._retried,
            **extra,
        )
        diag.compute_time = time.perf_counter() - start
        return ControlOutput(tau=tau, diagnostics=diag)

    @abstractmethod
    def _solve(self, tick: _Tick) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, float, dict]:
        """Return qdd, qdd_task, slack [rad/s], number of QPs, solve time and extra diagnostics."""

    # ------------------------------------------------------------------ helpers
    @staticmethod
    def _joint_vector(label: str, value: np.ndarray, n: int) -> np.ndarray:
        if value is None or isinstance(value, str | bytes | dict):
            raise TypeError(f"{label} must be an array of {n} numbers, got {value!r}")
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise TypeError(f"{label} must be an array of {n} numbers, got {value!r}") from None
        if arr.shape != (n,):
            raise ValueError(f"{label} must have shape ({n},), got {arr.shape}")
        # A finite sum of squares means finite entries (cheap); else the exact test.
        if not math.isfinite(arr.dot(arr)) and not np.isfinite(arr).all():
            raise ValueError(f"{label} must be finite, got {value!r}")
        return arr

    def _build_tick(
        self, q: np.ndarray, v: np.ndarray, alpha: np.ndarray, contact_torque: np.ndarray
    ) -> _Tick:
        """Dynamics, task terms and velocity bounds of one tick (inputs already validated)."""
        start = time.perf_counter()
        state = self.model.compute(q, v)
        t_dyn = time.perf_counter()
        n = self.model.nv
        terms = [task.terms(state, self.dt) for task in self.tasks]
        for task, term in zip(self.tasks, terms, strict=True):
            if term.jacobian.shape != (task.dim, n):
                raise ValueError(f"task {task.name!r} returned a Jacobian of shape {term.jacobian.shape}")
        if self.limits is not None:
            bounds = next_velocity_bounds(self.limits, q, v)
        else:
            inf = np.full(n, np.inf)
            no = np.zeros(n, dtype=bool)
            bounds = VelocityBounds(-inf, inf, no, no)
        tick = _Tick(state, terms, alpha, contact_torque, bounds, self.max_task_acceleration)
        tick.times["dynamics"] = t_dyn - start
        tick.times["tasks"] = time.perf_counter() - t_dyn
        return tick

    def _contact_torque(self, jac: np.ndarray | None, wrench: np.ndarray | None) -> np.ndarray | None:
        """``J_c^T w`` [N m], or None without a contact."""
        n = self.model.nv
        if jac is None and wrench is None:
            return None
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
        """The QP over ``x = [u; s]`` with ``qdd = offset + S u`` (:mod:`~ghc_gym.controller.assembly`).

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
        n, k = S.shape
        cost = assembly.objective(
            S,
            cost_blocks,
            state.mass_matrix,
            state.v,
            self.regularization,
            self.torque_regularization,
            self.damping,
            offset,
        )
        ns = n if with_slack else 0
        constraints = []
        limits = self.limits
        qdd0 = np.zeros(n) if offset is None else offset
        if limits is not None:
            if limits.torque:
                tau_offset = state.mass_matrix @ qdd0 + state.bias - tick.contact_torque
                MS = state.mass_matrix @ S
                constraints.append(assembly.torque_constraint(MS, tau_offset, limits.tau_max, ns, margin))
            constraints.append(
                assembly.velocity_constraint(S, qdd0, state.v, tick.bounds, self.dt, ns, fixed_slack, margin)
            )
            constraints.append(assembly.slack_constraint(k, ns))
        return assembly.quadratic_program(cost, constraints, ns, self._slack_weight(tick))

    def _slack_weight(self, tick: _Tick) -> float:
        """The exact penalty of this tick: ``slack_weight * max(1, g e / (dt a_max))``.

        ``g`` is :data:`~ghc_gym.controller.constants.PENALTY_GROWTH`.

        ``e`` [rad/s] is the largest excess of a joint velocity over its bound. The penalty must
        outweigh the cost's pull on the velocity rows, which grows with the largest acceleration
        in play: the tasks' (at most ``max_task_acceleration`` per row, by their saturation) or the
        return from past a bound (``e / dt``). Then the slacks are zero whenever the limits can
        be met.
        """
        v, b = tick.state.v, tick.bounds
        with np.errstate(invalid="ignore"):
            over = np.concatenate([v - b.upper, b.lower - v])
        excess = float(np.max(over[np.isfinite(over)], initial=0.0))
        return self.slack_weight * max(1.0, PENALTY_GROWTH * excess / self.dt / self.max_task_acceleration)

    def _run(self, problem: QuadraticProblem, level: int = 0) -> QPResult:
        """Solve with the controller's backend and options; count a retry."""
        result = solve(problem, self.solver, level, **self.solver_options)
        if result.attempts > 1:
            self._retried += 1
        return result

    def _active_limits(self, tick: _Tick, qdd: np.ndarray, tau: np.ndarray) -> tuple[str, ...]:
        """Names of the bounds active at the solution (the compiled engine lists them alike)."""
        limits = self.limits
        if limits is None:
            return ()
        names = self.model.joint_names
        active: list[str] = []
        if limits.torque:
            tol = ACTIVE_TOL * np.maximum(1.0, limits.tau_max)
            active += [f"tau_max[{names[j]}]" for j in np.flatnonzero(tau >= limits.tau_max - tol)]
            active += [f"tau_min[{names[j]}]" for j in np.flatnonzero(tau <= tol - limits.tau_max)]
        v_next = tick.state.v + self.dt * qdd
        b = tick.bounds
        for j in np.flatnonzero(v_next >= b.upper - ACTIVE_TOL):
            active.append(f"{'q_max' if b.upper_is_position[j] else 'v_max'}[{names[j]}]")
        for j in np.flatnonzero(v_next <= b.lower + ACTIVE_TOL):
            active.append(f"{'q_min' if b.lower_is_position[j] else 'v_min'}[{names[j]}]")
        return tuple(active)
