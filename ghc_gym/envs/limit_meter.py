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
        none = np.empty((0, len(self._v_max)))
        self.add_step(none, none, none)

    def add_step(self, tau: np.ndarray, q: np.ndarray, v: np.ndarray) -> None:
        """Count the step's ticks: ``(ticks, n)`` torques applied [N m] and the ``(q, v)`` reached."""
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
