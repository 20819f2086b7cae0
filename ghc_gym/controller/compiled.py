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
import operator
import time
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ghc_gym.controller.constants import ACTIVE_TOL, PENALTY_GROWTH, TORQUE_REL_TOL, TORQUE_TOL
from ghc_gym.controller.diagnostics import ControlDiagnostics, ControlOutput
from ghc_gym.controller.errors import QPSolveError
from ghc_gym.controller.model import FrameState, RobotState
from ghc_gym.controller.qp import QuadraticProblem
from ghc_gym.controller.tasks import (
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

__all__ = [
    "COMPILED_SOLVER",
    "COMPILED_SOLVERS",
    "COMPILED_SOLVER_OPTIONS",
    "CompiledEngine",
    "unsupported_reason",
]

#: The compiled engine's default QP solver (``benchmarks/solvers.py`` measures the choice).
COMPILED_SOLVER = "dual_active_set"
#: Every QP solver of the compiled engine, the default first (as the engine names them).
COMPILED_SOLVERS: tuple[str, ...] = (
    tuple(_engine.qp_solver_names()) if _engine is not None else (COMPILED_SOLVER,)
)
#: Options of the compiled solvers: none (an active-set method has no tolerance to set).
COMPILED_SOLVER_OPTIONS: frozenset[str] = frozenset()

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
        if isinstance(task, PostureTask) and task.dim != controller.model.nv:
            return f"posture task {task.name!r} has {task.dim} joints, the model {controller.model.nv}"
        frame = getattr(task, "frame", None)
        if frame is not None and frame not in controller.model.frame_names:
            return f"task {task.name!r} tracks frame {frame!r}, which the model does not track"
    if solver is not None and solver not in COMPILED_SOLVERS:
        return f"the compiled engine's solvers are {list(COMPILED_SOLVERS)}, not {solver!r}"
    try:
        CompiledEngine.check_solver_options(solver_options)
    except ValueError as exc:
        return str(exc)
    return ""


def has_compiled_law(task: Task) -> bool:
    """Whether ``task`` runs a compiled law.

    It does when its class defines ``compiled_law`` where it defines ``terms``: a subclass that
    overrides ``terms`` runs its own ``terms`` in Python.
    """
    mro = type(task).__mro__
    law_owner = next(c for c in mro if "compiled_law" in vars(c))
    terms_owner = next(c for c in mro if "terms" in vars(c))
    return law_owner is terms_owner and law_owner is not Task


def _owner(task: Task, dotted: str) -> tuple[Any, str]:
    """The object holding the attribute ``dotted`` (``"force.integral"``) and its last name."""
    *path, attr = dotted.split(".")
    obj = task
    for name in path:
        obj = getattr(obj, name)
    return obj, attr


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
        solver: one of :data:`COMPILED_SOLVERS`.
    """

    name = "compiled"

    def __init__(self, controller: GHCController, solver: str = COMPILED_SOLVER) -> None:
        if solver not in COMPILED_SOLVERS:
            raise ValueError(f"solver must be one of {list(COMPILED_SOLVERS)}, got {solver!r}")
        self._controller = controller
        self.solver = solver
        self._build()

    def invalidate(self) -> None:
        """The controller's settings changed: rebuild the C++ tick before the next one."""
        self._tick = None

    @staticmethod
    def check_solver_options(options: dict) -> None:
        """Raise ValueError: the compiled solvers take no options."""
        unknown = sorted(set(options) - COMPILED_SOLVER_OPTIONS)
        if unknown:
            raise ValueError(f"the compiled engine's solvers take no options, got {unknown}")

    def _build(self) -> None:
        ctrl = self._controller
        model = ctrl.model
        frames = list(model.frame_names)
        n = model.nv
        self._n = n
        laws = []
        for task in ctrl.tasks:
            if has_compiled_law(task):
                laws.append(task.compiled_law(frames))
            else:
                law = _engine.ExternalLaw()
                law.dim = task.dim
                laws.append(law)
        # Every task object whose gains and geometry the engine copied (a hybrid task's force task too).
        inner = [getattr(task, "force", None) for task in ctrl.tasks]
        self._watched = [*ctrl.tasks, *(t for t in inner if t is not None)]
        self._structure = self._structure_versions()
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
            laws,
            limits is not None,
            *[np.ascontiguousarray(a, dtype=float) for a in arrays],
            enabled,
            settings,
            self.solver,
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
        self._kinematics_size = self._tick.kinematics_size
        self._layout_inputs(laws)
        self._frame_offsets = {name: n * n + n + k * (24 + 6 * n) for k, name in enumerate(frames)}
        self._stats = layout["stats"]
        self._active = layout["active"]
        names = model.joint_names
        kinds = ("tau_max", "tau_min", "v_max", "q_max", "v_min", "q_min")
        self._limit_names = [f"{kind}[{name}]" for kind in kinds for name in names]
        self._shape = (nt, n)

    def __getstate__(self) -> dict[str, Any]:
        return {"_controller": self._controller, "solver": self.solver}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self._controller = state["_controller"]
        self.solver = state.get("solver", COMPILED_SOLVER)
        self._tick = None  # rebuilt on first use: the controller may still be unpickling

    def _structure_versions(self) -> list[int]:
        return [getattr(t, "structure_version", 0) for t in self._watched]

    def last_problem(self) -> QuadraticProblem:
        """The last QP the engine solved, eq. 13 reduced: over ``[xi; s]``, ``qdd = qdd_0 + L xi``."""
        P, c, G, h = self._tick.last_problem()
        return QuadraticProblem(P=P, q=c, G=G if G.size else None, h=h if h.size else None)

    def _layout_inputs(self, laws: list) -> None:
        """Where each task's inputs lie in the parameter vector, by the names the engine reports."""
        self._params = np.zeros(self._tick.n_params)
        buf = self._params
        self._scalars: list[tuple[int, Callable[[Task], Any], Task]] = []
        self._vectors: list[tuple[slice, Callable[[Task], Any], Task]] = []
        self._matrices: list[tuple[np.ndarray, Callable[[Task], Any], Task]] = []
        self._written: list[tuple[Any, str, int]] = []  # (object, attribute, index): integrators
        #: (task, offset of its rows) of the tasks that run their own ``terms``.
        self._external: list[tuple[Task, dict[str, int]]] = []
        for task, law, fields in zip(self._controller.tasks, laws, self._tick.inputs, strict=True):
            if isinstance(law, _engine.ExternalLaw):
                self._external.append((task, {name: at for name, _, _, _, at in fields}))
                continue
            for name, rows, cols, written, at in fields:
                get = operator.attrgetter(name)
                if rows * cols == 1:
                    self._scalars.append((at, get, task))
                elif cols == 1:
                    self._vectors.append((slice(at, at + rows), get, task))
                else:
                    self._matrices.append((buf[at : at + rows * cols].reshape(rows, cols), get, task))
                if written:
                    self._written.append((*_owner(task, name), at))

    def parameters(self) -> np.ndarray:
        """The tasks' inputs as the engine reads them (filled by name), ``(n_params,)``.

        The rows of the tasks without a compiled law are written per tick by :meth:`compute`.
        """
        buf = self._params
        for at, get, task in self._scalars:
            buf[at] = get(task)
        for sl, get, task in self._vectors:
            buf[sl] = get(task)
        for view, get, task in self._matrices:
            view[...] = get(task)
        return buf

    def _state(self, q: np.ndarray, v: np.ndarray) -> RobotState:
        """The :class:`RobotState` of ``(q, v)`` from the engine's kinematics.

        Fresh arrays every tick (a task may keep what it is given); a frame's :class:`FrameState`
        is built when a task asks for it.
        """
        n = self._n
        buf = np.empty(self._kinematics_size)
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
        for task, at in self._external:
            terms = task.terms(state, dt)
            m = task.dim
            if terms.jacobian.shape != (m, n):
                raise ValueError(f"task {task.name!r} returned a Jacobian of shape {terms.jacobian.shape}")
            params[at["jacobian"] : at["jacobian"] + m * n] = terms.jacobian.reshape(-1)
            params[at["y"] : at["y"] + m] = terms.desired_acceleration - terms.drift
            params[at["error"] : at["error"] + m] = terms.error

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
        for obj, attr, index in self._written:
            setattr(obj, attr, float(params[index]))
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
            raise QPSolveError(f"solver {self.solver!r}: {message}", self.last_problem(), None, self.solver)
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
            solver=self.solver,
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
