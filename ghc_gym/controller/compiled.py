"""The compiled engine: the whole GHC tick in one call to C++ (``ghc_gym.controller._engine``).

The engine receives the controller's description once (the Pinocchio model as text, the tracked
frames, each built-in task's kind and constants, the limits and the weights) and, every tick, the
state, the priority matrix and one vector with the tasks' current targets. It runs the same
algorithms as the reference engine (Pinocchio's C++ API for the dynamics, the task laws of
:mod:`~ghc_gym.controller.tasks`, Algorithms 1 and 2, eq. 13) but solves eq. 13 with the per-task
accelerations eliminated in closed form (see :mod:`ghc_gym.controller.ghc`) by a dense dual
active-set method (Goldfarb and Idnani, 1983): an exact solution, no iteration tolerance.

Supported: :class:`~ghc_gym.controller.ghc.GHCController` with any tasks, any
:class:`~ghc_gym.controller.limits.JointLimits`, and the solver ``"dual_active_set"``. The built-in
tasks (their own classes) have compiled laws; any other :class:`~ghc_gym.controller.tasks.Task`
(a subclass of a built-in one included) runs its own ``terms`` in Python, on the kinematics the
engine computed for the tick (``GHCTick.kinematics``: no second Pinocchio pass), and hands its
Jacobian, drift and desired acceleration back; projectors and QP stay compiled. Everything else
runs on the reference engine.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ghc_gym.controller.constants import ACTIVE_TOL, MIN_DISTANCE, PENALTY_GROWTH, TORQUE_REL_TOL, TORQUE_TOL
from ghc_gym.controller.contact_tasks import DistanceTask, HybridForcePositionTask
from ghc_gym.controller.diagnostics import ControlDiagnostics, ControlOutput
from ghc_gym.controller.errors import QPSolveError
from ghc_gym.controller.model import FrameState, RobotState
from ghc_gym.controller.qp import QuadraticProblem
from ghc_gym.controller.tasks import (
    ForceTask,
    FrameOrientationTask,
    FramePositionTask,
    PostureTask,
    Task,
)

if TYPE_CHECKING:
    from ghc_gym.controller.base import Controller as GHCController

try:
    from ghc_gym.controller import _engine
except ImportError as exc:  # a source checkout that was not built
    _engine = None
    _IMPORT_ERROR = f"the compiled module ghc_gym.controller._engine is not built ({exc})"
else:
    _IMPORT_ERROR = ""

__all__ = ["COMPILED_SOLVER", "COMPILED_SOLVER_OPTIONS", "CompiledEngine", "unsupported_reason"]

#: The compiled engine's QP solver.
COMPILED_SOLVER = "dual_active_set"
#: Options of the compiled solver: none (an active-set method has no tolerance to set).
COMPILED_SOLVER_OPTIONS: frozenset[str] = frozenset()

_KIND = {
    FramePositionTask: 0,
    FrameOrientationTask: 1,
    PostureTask: 2,
    ForceTask: 3,
    HybridForcePositionTask: 4,
    DistanceTask: 5,
}

_STATUS = {
    1: "the QP is infeasible",
    2: "the QP solver reached its iteration limit",
    3: "the QP's cost matrix is not positive definite",
    4: "non-finite torque computed; inputs were probably ill-conditioned",
    5: "the solver returned torques past their bounds",
}


def unsupported_reason(controller: GHCController, solver: str | None, solver_options: dict) -> str:
    """Why the compiled engine cannot run the GHC controller ``controller`` ("" if it can).

    Args:
        controller: a GHC controller being constructed (model, tasks, limits and weights set).
        solver: the solver asked for (None: the engine's own).
        solver_options: the solver options asked for.
    """
    if _engine is None:
        return _IMPORT_ERROR
    for task in controller.tasks:
        frame = getattr(task, "frame", None)
        if frame is not None and frame not in controller.model.frame_names:
            return f"task {task.name!r} tracks frame {frame!r}, which the model does not track"
    if solver not in (None, COMPILED_SOLVER):
        return f"the compiled engine's solver is {COMPILED_SOLVER!r}, not {solver!r}"
    unknown = sorted(set(solver_options) - COMPILED_SOLVER_OPTIONS)
    if unknown:
        return f"solver {COMPILED_SOLVER!r} takes no options, got {unknown}"
    return ""


#: The engine's kind of a task without a compiled law (its rows come in the parameters).
_EXTERNAL = 6


def _spec(task: Task, frames: Sequence[str]) -> tuple[int, int, int, list[int], list[float]]:
    """``(kind, frame index, dim, axes, constants)`` of a task (see cpp/ghc_tick.cpp)."""
    if type(task) not in _KIND:
        return _EXTERNAL, -1, task.dim, [], []
    kind = _KIND[type(task)]
    frame = frames.index(task.frame) if kind != 2 else -1
    if isinstance(task, FramePositionTask):
        return kind, frame, task.dim, list(task.axes), [task.kp, task.kd]
    if isinstance(task, FrameOrientationTask | PostureTask):
        return kind, frame, task.dim, [], [task.kp, task.kd]
    if isinstance(task, ForceTask):
        return kind, frame, 1, [], [*task.direction.tolist(), *_force_constants(task)]
    if isinstance(task, HybridForcePositionTask):
        constants = [*task.axes.reshape(-1).tolist(), task.kp, task.kd, *_force_constants(task.force)]
        return kind, frame, 3, [], constants
    assert isinstance(task, DistanceTask)
    return kind, frame, 1, [], [task.safe_distance, task.kp, task.kd, MIN_DISTANCE]


def _force_constants(task: ForceTask) -> list[float]:
    return [task.kp, task.ki, task.kd_velocity, task.integral_limit, float(task.wrench_in_dynamics)]


#: Per task class, the task's current targets, measurements and integrator as 1-D float
#: arrays, in the engine's order (see cpp/ghc_tick.cpp).
_PIECES: dict[type, Callable[[Any], tuple[np.ndarray, ...]]] = {
    FramePositionTask: lambda t: (t.target, t.target_velocity, t.target_acceleration),
    FrameOrientationTask: lambda t: (t.target.ravel(), t.target_velocity, t.target_acceleration),
    PostureTask: lambda t: (t.target,),
    ForceTask: lambda t: (np.array((t.target, t.measured_force, t.integral)),),
    HybridForcePositionTask: lambda t: (
        t.target,
        np.array((t.force.target, t.force.measured_force, t.force.integral, float(t.in_contact))),
    ),
    DistanceTask: lambda t: (t.obstacle, t.obstacle_velocity),
}


_PARAM_SIZE = {0: 9, 1: 15, 3: 3, 4: 7, 5: 6}


def _placeholder(size: int) -> Callable[[Task], tuple[np.ndarray]]:
    """The parameter piece of a task without a compiled law: ``size`` zeros."""
    zeros = np.zeros(size)
    return lambda task: (zeros,)


def _frozen(cls: type, **fields: Any) -> Any:
    """An instance of the frozen dataclass ``cls`` with ``fields`` (no per-field ``__setattr__``)."""
    obj = object.__new__(cls)
    obj.__dict__.update(fields)
    return obj


class _Frames(Mapping):
    """The tracked frames of one tick's kinematics buffer, by name; each built on first access."""

    def __init__(self, buf: np.ndarray, offsets: dict[str, int], n: int) -> None:
        self._buf, self._offsets, self._n = buf, offsets, n
        self._built: dict[str, FrameState] = {}

    def __getitem__(self, name: str) -> FrameState:
        frame = self._built.get(name)
        if frame is None:
            at, n, buf = self._offsets[name], self._n, self._buf
            j = at + 12 + 6 * n
            frame = self._built[name] = _frozen(
                FrameState,
                position=buf[at : at + 3],
                rotation=buf[at + 3 : at + 12].reshape(3, 3),
                jacobian=buf[at + 12 : j].reshape(6, n),
                jdot_v=buf[j : j + 6],
                velocity=buf[j + 6 : j + 12],
            )
        return frame

    def __iter__(self):
        return iter(self._offsets)

    def __len__(self) -> int:
        return len(self._offsets)


class CompiledEngine:
    """One controller's compiled tick; pickles as its description (the C++ object is rebuilt).

    Args:
        controller: a :class:`~ghc_gym.controller.ghc.GHCController` the engine supports (see
            :func:`unsupported_reason`).
    """

    name = "compiled"
    solver = COMPILED_SOLVER

    def __init__(self, controller: GHCController) -> None:
        self._controller = controller
        self._build()

    def invalidate(self) -> None:
        """The controller's settings changed: rebuild the C++ tick before the next one."""
        self._tick = None

    def check_solver_options(self, options: dict) -> None:
        """Raise ValueError: the compiled solver takes no options."""
        unknown = sorted(set(options) - COMPILED_SOLVER_OPTIONS)
        if unknown:
            raise ValueError(f"solver {COMPILED_SOLVER!r} takes no options, got {unknown}")

    def _build(self) -> None:
        ctrl = self._controller
        model = ctrl.model
        frames = list(model.frame_names)
        n = model.nv
        specs = []
        offset = 0
        self._n = n
        self._integrators: list[tuple[Task, int]] = []  # (task, index of its integral)
        for task in ctrl.tasks:
            kind, frame, dim, axes, constants = _spec(task, frames)
            specs.append((kind, frame, dim, axes, [float(c) for c in constants], offset))
            if kind == 3:
                self._integrators.append((task, offset + 2))
            elif kind == 4:
                self._integrators.append((task.force, offset + 5))  # type: ignore[attr-defined]
            offset += n if kind == 2 else (dim * n + 2 * dim if kind == _EXTERNAL else _PARAM_SIZE[kind])
        # A task without a compiled law holds the place of its rows (written per tick).
        self._pieces = [
            (_PIECES[type(t)], t) if type(t) in _KIND else (_placeholder(t.dim * n + 2 * t.dim), t)
            for t in ctrl.tasks
        ]
        #: (task, offset of its parameters) of the tasks that run their own ``terms``.
        self._external = [
            (t, spec[5]) for t, spec in zip(ctrl.tasks, specs, strict=True) if spec[0] == _EXTERNAL
        ]
        # Every task object whose gains and geometry the engine copied (a hybrid task's force task too).
        inner = [getattr(task, "force", None) for task in ctrl.tasks]
        self._watched = [*ctrl.tasks, *(t for t in inner if t is not None)]
        self._structure = self._structure_versions()
        self._specs = specs
        limits = ctrl.limits
        empty = np.zeros(0)
        arrays = (
            (limits.q_min, limits.q_max, limits.v_max, limits.tau_max, limits.braking_acceleration)
            if limits is not None
            else (empty,) * 5
        )
        enabled = (limits.position, limits.velocity, limits.torque) if limits is not None else (True,) * 3
        settings = [
            ctrl.dt,
            ctrl.regularization,
            ctrl.torque_regularization,
            ctrl.damping,
            ctrl.slack_weight,
            ctrl.eps,
            ctrl.max_task_acceleration,
            ACTIVE_TOL,
            TORQUE_TOL,
            TORQUE_REL_TOL,
            PENALTY_GROWTH,
        ]
        frame_ids = [model._frame_ids[name] for name in frames]
        self._tick = _engine.GHCTick(
            model.model.saveToString().encode(),
            frame_ids,
            specs,
            limits is not None,
            *[np.ascontiguousarray(a, dtype=float) for a in arrays],
            enabled,
            settings,
        )
        layout = self._tick.layout
        nt = ctrl.n_tasks
        self._size = layout["size"]
        self._slices = {
            "tau": slice(layout["tau"], layout["tau"] + n),
            "qdd": slice(layout["qdd"], layout["qdd"] + n),
            "qdd_task": slice(layout["qdd_task"], layout["qdd_task"] + nt * n),
            "slack": slice(layout["slack"], layout["slack"] + n),
            "task_errors": slice(layout["task_errors"], layout["task_errors"] + nt),
            "acceleration_errors": slice(layout["acceleration_errors"], layout["acceleration_errors"] + nt),
            "projectors": slice(layout["projectors"], layout["projectors"] + nt * n * n),
        }
        self._times = layout["times"]
        self._kinematics = np.empty(self._tick.kinematics_size)
        self._frame_offsets = {name: n * n + n + k * (24 + 6 * n) for k, name in enumerate(frames)}
        self._stats = layout["stats"]
        self._active = layout["active"]
        names = model.joint_names
        kinds = ("tau_max", "tau_min", "v_max", "q_max", "v_min", "q_min")
        self._limit_names = [f"{kind}[{name}]" for kind in kinds for name in names]
        self._shape = (nt, n)

    def __getstate__(self) -> dict[str, Any]:
        return {"_controller": self._controller}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self._controller = state["_controller"]
        self._tick = None  # rebuilt on first use: the controller may still be unpickling

    def _structure_versions(self) -> list[int]:
        return [getattr(t, "structure_version", 0) for t in self._watched]

    def last_problem(self) -> QuadraticProblem:
        """The last QP the engine solved, eq. 13 reduced: over ``[xi; s]``, ``qdd = qdd_0 + L xi``."""
        P, c, G, h = self._tick.last_problem()
        return QuadraticProblem(P=P, q=c, G=G if G.size else None, h=h if h.size else None)

    def parameters(self) -> np.ndarray:
        """The built-in tasks' targets as the engine reads them, ``(n_params,)``.

        The rows of the tasks without a compiled law are written per tick by :meth:`compute`.
        """
        return np.concatenate([a for pieces, task in self._pieces for a in pieces(task)])

    def _state(self, q: np.ndarray, v: np.ndarray) -> RobotState:
        """The :class:`RobotState` of ``(q, v)`` from the engine's kinematics.

        Fresh arrays every tick (a task may keep what it is given); a frame's :class:`FrameState`
        is built when a task asks for it.
        """
        n = self._n
        buf = np.empty(self._kinematics.size)
        self._tick.kinematics(q, v, buf)
        return _frozen(
            RobotState,
            q=q,
            v=v,
            mass_matrix=buf[: n * n].reshape(n, n),
            bias=buf[n * n : n * n + n],
            frames=_Frames(buf, self._frame_offsets, n),
        )

    def _external_rows(self, q: np.ndarray, v: np.ndarray, params: np.ndarray) -> None:
        """Evaluate the tasks without a compiled law and write their rows into ``params``.

        Raises:
            ValueError: a task returned a Jacobian of the wrong shape.
        """
        state = self._state(q, v)
        n = self._n
        dt = self._controller.dt
        for task, offset in self._external:
            terms = task.terms(state, dt)
            m = task.dim
            if terms.jacobian.shape != (m, n):
                raise ValueError(f"task {task.name!r} returned a Jacobian of shape {terms.jacobian.shape}")
            params[offset : offset + m * n] = terms.jacobian.reshape(-1)
            params[offset + m * n : offset + m * n + m] = terms.desired_acceleration - terms.drift
            params[offset + m * n + m : offset + m * n + 2 * m] = terms.error

    def compute(
        self, q: np.ndarray, v: np.ndarray, alpha: np.ndarray, contact_torque: np.ndarray | None
    ) -> tuple[int, np.ndarray]:
        """Run one tick (inputs validated by the controller); the force integrators advance.

        Returns:
            ``(status, out)``: the engine's status code and its output vector (see ``layout``).
        """
        if self._tick is None or self._structure_versions() != self._structure:
            self._build()  # first use, or a task's gains or geometry changed since the build
        params = self.parameters()
        if self._external:
            self._external_rows(q, v, params)
        out = np.empty(self._size)
        status = self._tick.compute(q, v, alpha, params, contact_torque, out)
        for task, index in self._integrators:
            task.integral = float(params[index])
        return status, out

    def output(self, q: np.ndarray, v: np.ndarray, alpha: np.ndarray, contact_torque, start: float):
        """One tick as a :class:`~ghc_gym.controller.base.ControlOutput`.

        Raises:
            QPSolveError: the QP failed (the message says how).
            ValueError: the torque is not finite.
        """
        status, out = self.compute(q, v, alpha, contact_torque)
        ctrl = self._controller
        if status:
            message = _STATUS.get(status, f"engine status {status}")
            if status == 4:
                raise ValueError(message)
            raise QPSolveError(
                f"solver {COMPILED_SOLVER!r}: {message}", self.last_problem(), None, COMPILED_SOLVER
            )
        s = self._slices
        t = self._times
        times = out[t : t + 5].tolist()
        stats = out[self._stats : self._stats + 3].tolist()
        n_active = int(stats[1])
        if n_active:
            names = self._limit_names
            codes = out[self._active : self._active + n_active].tolist()
            active = tuple(names[int(c)] for c in codes)
        else:
            active = ()
        nt, n = self._shape
        diag = ControlDiagnostics(
            controller=ctrl.name,
            solver=COMPILED_SOLVER,
            status="optimal",
            n_qp=1,
            solve_time=times[4],
            compute_time=0.0,
            phase_times={
                "dynamics": times[0],
                "tasks": times[1],
                "projectors": times[2],
                "assembly": times[3],
                "solve": times[4],
            },
            qdd=out[s["qdd"]],
            qdd_task=out[s["qdd_task"]].reshape(nt, n),
            task_errors=out[s["task_errors"]],
            acceleration_errors=out[s["acceleration_errors"]],
            slack=out[s["slack"]],
            active_limits=active,
            projectors=out[s["projectors"]].reshape(nt, n, n),
            engine="compiled",
            solver_iterations=int(stats[0]),
        )
        diag.compute_time = time.perf_counter() - start
        tau = out[s["tau"]]
        if not math.isfinite(tau.dot(tau)):
            raise ValueError("non-finite torque computed; inputs were probably ill-conditioned")
        return ControlOutput(tau=tau, diagnostics=diag)
