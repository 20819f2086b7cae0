"""What every control tick does to the robot's limits and energy, reported per step in ``info``.

==========================  ==================================================================
``info`` entry              per step: the ticks (or energy) of the step
==========================  ==================================================================
``velocity_violations``     ticks at which a joint's speed exceeds its bound ``v_max`` by 0.1 %
``position_violations``     ticks at which a joint lies outside ``[q_min, q_max]`` by 1 mrad
``saturated_ticks``         ticks at which a joint's torque is at its bound ``tau_max``
``energy``                  the mechanical work of the torques, ``sum |tau . v| dt`` [J]
==========================  ==================================================================

The bounds are the controller's limits (not the env's termination thresholds), so a QP that keeps
them reports no violations (the tolerances are above the round-off between the QP's discrete
model of the next state and MuJoCo's integrator) and a direct action layer's are counted.
"""

from __future__ import annotations

import numpy as np

from ghc_gym.controller.limits import JointLimits

__all__ = ["POSITION_TOLERANCE", "SATURATION_TOLERANCE", "VELOCITY_TOLERANCE", "LimitMeter"]

#: A torque within this fraction of its bound counts as saturated.
SATURATION_TOLERANCE = 1e-6
#: A speed beyond its bound by this fraction counts as a violation ...
VELOCITY_TOLERANCE = 1e-3
#: ... and a position outside its range by this much [rad].
POSITION_TOLERANCE = 1e-3


class LimitMeter:
    """Per step: ticks beyond the velocity and position bounds, at the torque bound, and energy.

    Args:
        limits: the robot's limits.
        dt: the control tick [s].
    """

    def __init__(self, limits: JointLimits, dt: float) -> None:
        self._v_max = np.asarray(limits.v_max, dtype=float) * (1.0 + VELOCITY_TOLERANCE)
        self._q_min = np.asarray(limits.q_min, dtype=float) - POSITION_TOLERANCE
        self._q_max = np.asarray(limits.q_max, dtype=float) + POSITION_TOLERANCE
        self._tau_sat = np.asarray(limits.tau_max, dtype=float) * (1.0 - SATURATION_TOLERANCE)
        self._dt = float(dt)
        # The step's ticks as rows of (tau, q, v), reduced once at the end of the step.
        self._rows = np.empty((8, 3, len(self._v_max)))
        self.start_step()

    def start_step(self) -> None:
        """Zero the step's counts."""
        self._count = 0
        self.velocity_violations = 0
        self.position_violations = 0
        self.saturated_ticks = 0
        self.energy = 0.0

    def tick(self, tau: np.ndarray, q: np.ndarray, v: np.ndarray) -> None:
        """Record the tick that applied ``tau`` [N m] and reached ``(q, v)``."""
        k = self._count
        if k == len(self._rows):  # more ticks per step than seen so far
            self._rows = np.concatenate([self._rows, np.empty_like(self._rows)])
        row = self._rows[k]
        row[0] = tau
        row[1] = q
        row[2] = v
        self._count = k + 1

    def finish_step(self) -> None:
        """Count the step's recorded ticks (:meth:`info` reports them)."""
        rows = self._rows[: self._count]
        tau, q, v = rows[:, 0], rows[:, 1], rows[:, 2]
        self.velocity_violations = int(np.count_nonzero((np.abs(v) > self._v_max).any(axis=1)))
        self.position_violations = int(np.count_nonzero(((q > self._q_max) | (q < self._q_min)).any(axis=1)))
        self.saturated_ticks = int(np.count_nonzero((np.abs(tau) >= self._tau_sat).any(axis=1)))
        self.energy = float(np.abs(np.einsum("ij,ij->i", tau, v)).sum()) * self._dt

    def info(self) -> dict[str, float]:
        """The step's entries of ``info``."""
        return {
            "velocity_violations": self.velocity_violations,
            "position_violations": self.position_violations,
            "saturated_ticks": self.saturated_ticks,
            "energy": self.energy,
        }
