"""Tasks for contact and obstacles: hybrid position/force of a frame, distance to an obstacle."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ghc_gym.controller.constants import MIN_DISTANCE
from ghc_gym.controller.model import RobotState
from ghc_gym.controller.tasks import STATIC_GAINS, ForceTask, Task, TaskTerms, _engine_module, _gain, _vector

__all__ = ["DistanceTask", "HybridForcePositionTask"]


class HybridForcePositionTask(Task):
    """A frame's position in the plane normal to ``direction``, plus position *or* force along it.

    The paper's section 6.2 task 1: before contact a 3-D motion task; once the measured force
    exceeds ``contact_threshold`` the row along ``direction`` becomes a force task (eq. 3,
    :class:`~ghc_gym.controller.tasks.ForceTask`) while the two other rows (task 1a) keep the
    position. The rows stay the same (``[t1, t2, u]`` with ``u = direction``), so the priority
    matrix and the projectors see a 3-D task throughout.

    Sign convention: ``direction`` is where the robot pushes (e.g. ``(0, 0, -1)`` onto a table);
    :meth:`set_measured_force` takes the force the robot exerts on the environment along it.

    Args:
        name: task name.
        frame: tracked frame at the contact point.
        target: ``(3,)`` target position [m]; along ``direction`` it only matters before contact.
        direction: ``(3,)`` pushing direction.
        desired_force: ``f*`` [N] once in contact.
        contact_threshold: measured force [N] above which the force row takes over.
        release_ticks: consecutive updates below the threshold after which the motion row
            returns (hysteresis: a bouncing contact does not flip the row every tick).
        kp: position stiffness [s^-2].
        kd: position damping [s^-1].
        force_gains: keyword arguments of the inner :class:`ForceTask` (``kp``, ``ki``,
            ``kd_velocity``, ``wrench_in_dynamics``, ``integral_limit``).
    """

    error_unit = "m, N"

    def __init__(
        self,
        name: str,
        frame: str,
        target: Sequence[float] | np.ndarray,
        direction: Sequence[float] | np.ndarray,
        desired_force: float,
        contact_threshold: float = 0.1,
        release_ticks: int = 50,
        kp: float = STATIC_GAINS[0],
        kd: float = STATIC_GAINS[1],
        force_gains: dict | None = None,
    ) -> None:
        super().__init__(name, 3)
        self.frame = frame
        self.force = ForceTask(name + "_force", frame, direction, desired_force, **(force_gains or {}))
        u = self.force.direction
        t1 = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
        t1 /= np.linalg.norm(t1)
        self.axes = np.vstack([t1, np.cross(u, t1), u])  # rows: two tangents, then the push direction
        self.kp = _gain(kp, "kp")
        self.kd = _gain(kd, "kd")
        self.contact_threshold = _gain(contact_threshold, "contact_threshold")
        if int(release_ticks) < 1:
            raise ValueError(f"release_ticks must be >= 1, got {release_ticks!r}")
        self.release_ticks = int(release_ticks)
        self.set_target(target)
        self.in_contact = False
        self._below = 0

    def set_target(self, position: Sequence[float] | np.ndarray) -> None:
        """Set the target position ``(3,)`` [m]."""
        self.target = _vector(position, 3, "target position")

    def set_desired_force(self, force: float) -> None:
        """Set the desired force [N]."""
        self.force.set_target(force)

    def set_measured_force(self, force: float) -> None:
        """Measured force the robot exerts along ``direction`` [N], once per tick; switches the row.

        The force row takes over as soon as the force exceeds ``contact_threshold`` and hands back
        to the motion row after ``release_ticks`` consecutive updates below it.
        """
        self.force.set_measured_force(force)
        if self.force.measured_force > self.contact_threshold:
            self.in_contact = True
            self._below = 0
        elif self.in_contact:
            self._below += 1
            if self._below >= self.release_ticks:
                self.in_contact = False
                self._below = 0

    def reset(self) -> None:
        """Clear the force integrator and the contact state."""
        self.force.reset()
        self.in_contact = False
        self._below = 0

    def compiled_law(self, frames: Sequence[str]) -> Any:
        """See :meth:`Task.compiled_law`."""
        law = _engine_module().HybridForcePositionLaw()
        law.frame, law.axes, law.kp, law.kd = list(frames).index(self.frame), self.axes, self.kp, self.kd
        law.gains = self.force.compiled_gains()
        return law

    def terms(self, state: RobotState, dt: float) -> TaskTerms:
        """See :meth:`Task.terms`; rows ``[tangent 1, tangent 2, direction]``."""
        f = state.frame(self.frame)
        jac = self.axes @ f.jacobian[:3]
        drift = self.axes @ f.jdot_v[:3]
        err = self.axes @ (self.target - f.position)
        vel = self.axes @ f.velocity[:3]
        acc = self.kp * err - self.kd * vel
        if self.in_contact:
            force_terms = self.force.terms(state, dt)
            acc[2] = force_terms.desired_acceleration[0]
            err[2] = force_terms.error[0]
        elif dt > 0.0:
            self.force.reset()  # no integral wind-up while flying
        return TaskTerms(jac, drift, acc, err)


class DistanceTask(Task):
    """Keep a frame at least ``safe_distance`` from a moving point (an obstacle's centre).

    A 1-D task along ``n = (p - o) / |p - o|``: ``J = n^T J_p``, drift ``n^T Jdot_p v``, and
    ``xdd^d = kp max(safe_distance - d, 0) - kd (d_dot)`` with ``d_dot = n . (p_dot - o_dot)``.
    Far from the obstacle it only damps the motion along ``n``: such a task restricts the others
    when ranked above them, which is why a good schedule raises it only when the obstacle is near.
    The error is ``max(safe_distance - d, 0)`` [m].

    Args:
        name: task name.
        frame: tracked frame to keep away.
        safe_distance: [m].
        kp: [s^-2].
        kd: [s^-1].
    """

    error_unit = "m"

    def __init__(
        self, name: str, frame: str, safe_distance: float, kp: float = 100.0, kd: float = 20.0
    ) -> None:
        super().__init__(name, 1)
        self.frame = frame
        self.safe_distance = _gain(safe_distance, "safe_distance")
        self.kp = _gain(kp, "kp")
        self.kd = _gain(kd, "kd")
        self.set_obstacle(np.full(3, 1e3))

    def set_obstacle(
        self, position: Sequence[float] | np.ndarray, velocity: Sequence[float] | np.ndarray | None = None
    ) -> None:
        """Set the obstacle's centre [m] and velocity [m/s].

        Both are copies the task owns and reads at every tick: an owner that moves the obstacle
        every tick may write finite values into them in place instead (as the obstacle env does).
        """
        self.obstacle = _vector(position, 3, "obstacle position")
        self.obstacle_velocity = (
            np.zeros(3) if velocity is None else _vector(velocity, 3, "obstacle velocity")
        )

    def compiled_law(self, frames: Sequence[str]) -> Any:
        """See :meth:`Task.compiled_law`."""
        law = _engine_module().DistanceLaw()
        law.frame, law.safe_distance, law.kp, law.kd = (
            list(frames).index(self.frame),
            self.safe_distance,
            self.kp,
            self.kd,
        )
        law.min_distance = MIN_DISTANCE
        return law

    def terms(self, state: RobotState, dt: float) -> TaskTerms:
        """See :meth:`Task.terms`."""
        f = state.frame(self.frame)
        rel = f.position - self.obstacle
        d = float(np.linalg.norm(rel))
        n = rel / d if d > MIN_DISTANCE else np.array([0.0, 0.0, 1.0])
        jac = (n @ f.jacobian[:3])[None, :]
        drift = np.array([n @ f.jdot_v[:3]])
        d_dot = float(n @ (f.velocity[:3] - self.obstacle_velocity))
        gap = max(self.safe_distance - d, 0.0)
        acc = np.array([self.kp * gap - self.kd * d_dot])
        return TaskTerms(jac, drift, acc, np.array([gap]))
