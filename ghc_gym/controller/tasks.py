"""Control tasks: each gives its Jacobian, drift and desired acceleration (paper section 3).

A task ``i`` relates its acceleration to the joints by ``xdd_i = J_i qdd + drift_i`` (eq. 2, with
``drift_i = Jdot_i v``) and asks for ``xdd_i^d`` through a local controller:

* static target: ``xdd^d = kp e + kd (0 - xd)`` with the paper's ``kp = 30 s^-2``, ``kd = 20 s^-1``;
* tracking: ``xdd^d = xdd* + kp e + kd (xd* - xd)`` with ``kp = 100 s^-2``, ``kd = 20 s^-1``
  (:data:`TRACKING_GAINS`);

where ``e = x* - x`` is the task error. A force task is turned into a motion task through the
inverse operational-space inertia (eq. 3).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any, ClassVar, NamedTuple

import numpy as np
import pinocchio as pin

from ghc_gym.controller.model import RobotState

__all__ = [
    "STATIC_GAINS",
    "TRACKING_GAINS",
    "ForceTask",
    "FrameOrientationTask",
    "FramePositionTask",
    "PostureTask",
    "Task",
    "TaskTerms",
]

#: (kp [s^-2], kd [s^-1]) for static targets (paper, section 6).
STATIC_GAINS = (30.0, 20.0)
#: (kp [s^-2], kd [s^-1]) for tracking a trajectory with feed-forward (paper, section 6).
TRACKING_GAINS = (100.0, 20.0)


class TaskTerms(NamedTuple):
    """What a task contributes to the controller at one instant.

    Attributes:
        jacobian: ``(m, n)`` task Jacobian ``J_i``.
        drift: ``(m,)`` task drift ``Jdot_i v``.
        desired_acceleration: ``(m,)`` ``xdd_i^d`` from the local controller.
        error: ``(m,)`` task error ``x* - x`` (for a force task: desired minus measured force [N]).
    """

    jacobian: np.ndarray
    drift: np.ndarray
    desired_acceleration: np.ndarray
    error: np.ndarray


def _vector(value: Sequence[float] | np.ndarray, size: int, name: str) -> np.ndarray:
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (size,):
        arr = value.copy()  # the common case (targets set every tick): no conversion to do
    else:
        try:
            arr = np.array(value, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise TypeError(f"{name} must be {size} numbers, got {value!r}") from None
    if arr.shape != (size,):
        raise ValueError(f"{name} must have {size} entries, got shape {np.shape(value)}")
    # A finite sum of squares means finite entries (cheap: targets are set every tick).
    if not math.isfinite(arr.dot(arr)) and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return arr


def _engine_module() -> Any:
    """The compiled engine's module (only asked for by the compiled engine, which is built)."""
    from ghc_gym.controller import _engine

    return _engine


def _gain(value: float, name: str) -> float:
    value = float(value)
    if not np.isfinite(value) or value < 0.0:
        raise ValueError(f"{name} must be a finite non-negative gain, got {value!r}")
    return value


class Task(ABC):
    """Base class of all tasks.

    Args:
        name: task name (used in diagnostics and observations).
        dim: task dimension ``m``.
    """

    #: Attributes a compiled engine reads once (gains, geometry); setting one bumps
    #: :attr:`structure_version`, so an engine built before rebuilds its copy.
    _STRUCTURE = frozenset(
        {
            "frame",
            "axes",
            "direction",
            "kp",
            "kd",
            "ki",
            "kd_velocity",
            "integral_limit",
            "wrench_in_dynamics",
            "safe_distance",
            "lower",
            "upper",
            "dim",
        }
    )

    #: Unit of the task's error (observation tables; "" when mixed or none).
    error_unit: ClassVar[str] = ""

    def __init__(self, name: str, dim: int) -> None:
        if not isinstance(name, str) or not name:
            raise ValueError(f"task name must be a non-empty string, got {name!r}")
        self.name = name
        self.dim = int(dim)

    def __setattr__(self, name: str, value: object) -> None:
        if name in Task._STRUCTURE:
            object.__setattr__(self, "structure_version", getattr(self, "structure_version", 0) + 1)
        object.__setattr__(self, name, value)

    def compiled_law(self, frames: Sequence[str]) -> Any:
        """The compiled engine's typed description of this task's law (None: none).

        A task without one runs its :meth:`terms` in Python on the compiled engine's kinematics.

        Args:
            frames: the tracked frames, in the engine's order (a law names its frame by index).
        """
        return None

    @abstractmethod
    def terms(self, state: RobotState, dt: float) -> TaskTerms:
        """Jacobian, drift, desired acceleration and error at ``state``.

        Args:
            state: robot state from :meth:`RobotModel.compute`.
            dt: control period [s] (used by integrating controllers).
        """

    def reset(self) -> None:  # noqa: B027 - optional hook, most tasks have no state
        """Clear internal state (integrators); targets are kept."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, dim={self.dim})"


class FramePositionTask(Task):
    """Position of a frame's origin, on all three world axes or a subset.

    Args:
        name: task name.
        frame: tracked frame of the :class:`RobotModel`.
        target: ``(3,)`` target position in world axes [m].
        axes: world axes controlled, e.g. ``(0, 1)`` for the horizontal plane.
        kp: stiffness gain [s^-2].
        kd: damping gain [s^-1].
    """

    error_unit = "m"

    def __init__(
        self,
        name: str,
        frame: str,
        target: Sequence[float] | np.ndarray,
        axes: Sequence[int] = (0, 1, 2),
        kp: float = STATIC_GAINS[0],
        kd: float = STATIC_GAINS[1],
    ) -> None:
        axes_t = tuple(int(a) for a in axes)
        if not axes_t or len(set(axes_t)) != len(axes_t) or any(a not in (0, 1, 2) for a in axes_t):
            raise ValueError(f"axes must be distinct values among 0, 1, 2; got {axes!r}")
        super().__init__(name, len(axes_t))
        self.frame = frame
        self.axes = axes_t
        # Consecutive axes select a slice (a view, no copy), others a list of indices.
        consecutive = list(axes_t) == list(range(axes_t[0], axes_t[0] + len(axes_t)))
        self._rows: slice | list[int] = (
            slice(axes_t[0], axes_t[0] + len(axes_t)) if consecutive else list(axes_t)
        )
        self.kp = _gain(kp, "kp")
        self.kd = _gain(kd, "kd")
        self.set_target(target)

    def set_target(
        self,
        position: Sequence[float] | np.ndarray,
        velocity: Sequence[float] | np.ndarray | None = None,
        acceleration: Sequence[float] | np.ndarray | None = None,
    ) -> None:
        """Set the target (3-D, world axes); velocity and acceleration are the feed-forward.

        The three arrays are copies the task owns and reads at every tick: an owner that moves
        the target every tick may write finite values into them in place instead (as the
        lemniscate env does), which skips the copies and checks.

        Args:
            position: ``(3,)`` target position [m].
            velocity: ``(3,)`` target velocity [m/s], zero if None.
            acceleration: ``(3,)`` target acceleration [m/s^2], zero if None.
        """
        self.target = _vector(position, 3, "target position")
        self.target_velocity = np.zeros(3) if velocity is None else _vector(velocity, 3, "velocity")
        self.target_acceleration = (
            np.zeros(3) if acceleration is None else _vector(acceleration, 3, "acceleration")
        )

    def compiled_law(self, frames: Sequence[str]) -> Any:
        """See :meth:`Task.compiled_law`."""
        law = _engine_module().FramePositionLaw()
        law.frame, law.axes, law.kp, law.kd = (
            list(frames).index(self.frame),
            list(self.axes),
            self.kp,
            self.kd,
        )
        return law

    def terms(self, state: RobotState, dt: float) -> TaskTerms:
        """See :meth:`Task.terms`."""
        f = state.frame(self.frame)
        ax = self._rows
        jac = f.jacobian[ax]
        xd = f.velocity[ax]
        err = (self.target - f.position)[ax]
        acc = self.target_acceleration[ax] + self.kp * err + self.kd * (self.target_velocity[ax] - xd)
        return TaskTerms(jac, f.jdot_v[ax], acc, err)


class FrameOrientationTask(Task):
    """Orientation of a frame; the error is ``log3(R* R^T)`` in world axes [rad].

    Args:
        name: task name.
        frame: tracked frame of the :class:`RobotModel`.
        target: ``(3, 3)`` target rotation matrix (frame axes in world coordinates).
        kp: stiffness gain [s^-2].
        kd: damping gain [s^-1].
    """

    error_unit = "rad"

    def __init__(
        self,
        name: str,
        frame: str,
        target: np.ndarray,
        kp: float = STATIC_GAINS[0],
        kd: float = STATIC_GAINS[1],
    ) -> None:
        super().__init__(name, 3)
        self.frame = frame
        self.kp = _gain(kp, "kp")
        self.kd = _gain(kd, "kd")
        self.set_target(target)

    def set_target(
        self,
        rotation: np.ndarray,
        angular_velocity: Sequence[float] | np.ndarray | None = None,
        angular_acceleration: Sequence[float] | np.ndarray | None = None,
    ) -> None:
        """Set the target rotation and its feed-forward (world axes, rad/s and rad/s^2)."""
        rot = np.array(rotation, dtype=float)
        if rot.shape != (3, 3) or not np.all(np.isfinite(rot)):
            raise ValueError(f"target rotation must be a finite (3, 3) matrix, got {rot.shape}")
        if not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6) or np.linalg.det(rot) < 0:
            raise ValueError("target rotation must be a proper rotation matrix")
        self.target = rot
        self.target_velocity = (
            np.zeros(3) if angular_velocity is None else _vector(angular_velocity, 3, "angular_velocity")
        )
        self.target_acceleration = (
            np.zeros(3)
            if angular_acceleration is None
            else _vector(angular_acceleration, 3, "angular_acceleration")
        )

    def compiled_law(self, frames: Sequence[str]) -> Any:
        """See :meth:`Task.compiled_law`."""
        law = _engine_module().FrameOrientationLaw()
        law.frame, law.kp, law.kd = list(frames).index(self.frame), self.kp, self.kd
        return law

    def terms(self, state: RobotState, dt: float) -> TaskTerms:
        """See :meth:`Task.terms`."""
        f = state.frame(self.frame)
        err = np.array(pin.log3(self.target @ f.rotation.T))
        acc = self.target_acceleration + self.kp * err + self.kd * (self.target_velocity - f.velocity[3:])
        return TaskTerms(f.jacobian[3:], f.jdot_v[3:], acc, err)


class PostureTask(Task):
    """Joint posture: ``J = I``, no drift.

    Args:
        name: task name.
        target: ``(n,)`` target joint positions [rad].
        kp: stiffness gain [s^-2].
        kd: damping gain [s^-1].
    """

    error_unit = "rad"

    def __init__(
        self,
        name: str,
        target: Sequence[float] | np.ndarray,
        kp: float = STATIC_GAINS[0],
        kd: float = STATIC_GAINS[1],
    ) -> None:
        tgt = np.array(target, dtype=float).reshape(-1)
        super().__init__(name, tgt.size)
        self.kp = _gain(kp, "kp")
        self.kd = _gain(kd, "kd")
        self.set_target(tgt)
        # Zero drift (and J = I), the same read-only arrays every tick.
        self._no_drift = np.zeros(0)

    def set_target(self, position: Sequence[float] | np.ndarray) -> None:
        """Set the target posture ``(n,)`` [rad]."""
        self.target = _vector(position, self.dim, "posture target")

    def compiled_law(self, frames: Sequence[str]) -> Any:
        """See :meth:`Task.compiled_law`."""
        law = _engine_module().PostureLaw()
        law.kp, law.kd = self.kp, self.kd
        return law

    def terms(self, state: RobotState, dt: float) -> TaskTerms:
        """See :meth:`Task.terms`."""
        n = state.q.size
        if n != self.dim:
            raise ValueError(f"posture task {self.name!r} has {self.dim} joints, robot has {n}")
        err = self.target - state.q
        acc = self.kp * err - self.kd * state.v
        if self._no_drift.shape[0] != n:
            self._no_drift = np.zeros(n)
            self._no_drift.flags.writeable = False
            self._eye = np.eye(n)
            self._eye.flags.writeable = False
        return TaskTerms(self._eye, self._no_drift, acc, err)


class ForceTask(Task):
    """Force along a world direction, turned into a motion task through eq. 3.

    Sign convention: ``direction`` is the unit vector along which the robot pushes on the
    environment, and forces are what the robot exerts on the environment along it (positive =
    pushing). The measured force comes from :meth:`set_measured_force` each tick.

    The commanded force is a PI law, ``f_c = f_ff + kp_f e_f + ki_f int(e_f)`` with
    ``e_f = f* - f_measured``, mapped to an acceleration by the inverse operational-space inertia
    ``Lambda^-1 = J M^-1 J^T`` (eq. 3), plus a damping term on the velocity along the direction:
    ``xdd^d = Lambda^-1 f_c - kd_v xd``.

    When the controller's equation of motion already contains the measured contact wrench
    (``wrench_in_dynamics=True``, the default), its torques already reproduce the measured force
    and ``f_c`` is the correction to add: ``f_ff = 0``. Without it ``f_ff = f*``. The correction
    is not applied in full: against a stiff surface the force changes within a tick by about
    ``g kp_f e_f``, where ``g = Lambda_zz (Lambda^-1)_zz >= 1`` couples the pushing direction with
    the others (``g`` ~ 9 for the LWR at the first contact of ``KukaForce-v1``, ~1-1.5 once the
    tool points down), and the loop is stable for ``g kp_f < 2``: hence ``kp_f = 0.15`` and an
    integral gain that removes the remaining error within a fraction of a second.

    Args:
        name: task name.
        frame: tracked frame at the contact point.
        direction: ``(3,)`` pushing direction in world axes (normalised here).
        desired_force: ``f*`` [N].
        kp: proportional force gain (dimensionless).
        ki: integral force gain [s^-1].
        kd_velocity: damping on the velocity along ``direction`` [s^-1].
        wrench_in_dynamics: whether the controller is given the measured contact wrench.
        integral_limit: bound on ``|ki int(e_f)|`` [N] (anti wind-up).
    """

    error_unit = "N"

    def __init__(
        self,
        name: str,
        frame: str,
        direction: Sequence[float] | np.ndarray,
        desired_force: float,
        kp: float = 0.15,
        ki: float = 20.0,
        kd_velocity: float = 20.0,
        wrench_in_dynamics: bool = True,
        integral_limit: float = 50.0,
    ) -> None:
        super().__init__(name, 1)
        u = _vector(direction, 3, "direction")
        norm = np.linalg.norm(u)
        if norm < 1e-9:
            raise ValueError("direction must be a non-zero 3-vector")
        self.frame = frame
        self.direction = u / norm
        self.kp = _gain(kp, "kp")
        self.ki = _gain(ki, "ki")
        self.kd_velocity = _gain(kd_velocity, "kd_velocity")
        self.integral_limit = _gain(integral_limit, "integral_limit")
        self.wrench_in_dynamics = bool(wrench_in_dynamics)
        self.set_target(desired_force)
        self.measured_force = 0.0
        self.reset()

    def set_target(self, desired_force: float) -> None:
        """Set the desired force ``f*`` [N]."""
        value = float(desired_force)
        if not np.isfinite(value):
            raise ValueError(f"desired_force must be finite, got {desired_force!r}")
        self.target = value

    def set_measured_force(self, force: float) -> None:
        """Set the measured force the robot exerts along ``direction`` [N]."""
        value = float(force)
        if not math.isfinite(value):
            raise ValueError(f"measured force must be finite, got {force!r}")
        self.measured_force = value

    def reset(self) -> None:
        """Clear the force integrator."""
        self.integral = 0.0

    def commanded_force(self, dt: float) -> float:
        """Advance the integrator by ``dt`` and return ``f_c`` [N]."""
        err = self.target - self.measured_force
        if self.ki > 0.0:
            bound = self.integral_limit / self.ki
            self.integral = float(np.clip(self.integral + err * dt, -bound, bound))
        feedforward = 0.0 if self.wrench_in_dynamics else self.target
        return feedforward + self.kp * err + self.ki * self.integral

    def compiled_gains(self) -> Any:
        """The PI law's gains as the compiled engine takes them."""
        gains = _engine_module().ForceGains()
        gains.kp, gains.ki, gains.kd_velocity = self.kp, self.ki, self.kd_velocity
        gains.integral_limit, gains.wrench_in_dynamics = self.integral_limit, self.wrench_in_dynamics
        return gains

    def compiled_law(self, frames: Sequence[str]) -> Any:
        """See :meth:`Task.compiled_law`."""
        law = _engine_module().ForceLaw()
        law.frame, law.direction, law.gains = (
            list(frames).index(self.frame),
            self.direction,
            self.compiled_gains(),
        )
        return law

    def terms(self, state: RobotState, dt: float) -> TaskTerms:
        """See :meth:`Task.terms`."""
        f = state.frame(self.frame)
        jac = (self.direction @ f.jacobian[:3])[None, :]
        drift = np.array([self.direction @ f.jdot_v[:3]])
        # Lambda^-1 = J M^-1 J^T (eq. 3); solve with M instead of inverting it.
        lam_inv = float(jac[0] @ np.linalg.solve(state.mass_matrix, jac[0]))
        xd = float(self.direction @ f.velocity[:3])
        acc = np.array([lam_inv * self.commanded_force(dt) - self.kd_velocity * xd])
        return TaskTerms(jac, drift, acc, np.array([self.target - self.measured_force]))
