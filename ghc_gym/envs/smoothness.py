"""Smoothness of the motion, measured at every control tick: the torque rate and the joint jerk.

Both are measured at the control rate, not at the policy rate: a policy that switches the
hierarchy every step makes the torque jump at one tick, and only a per-tick measure sees it.

- **Torque rate.** ``r_k = (tau_k - tau_{k-1}) / (tau_max dt)`` per joint [1/s] (the fraction of
  the torque range per second). The reward term of an env built with ``torque_rate_weight = w > 0``
  is ``-w min(sum_k dt |r_k|_1, 10)`` over the step's ticks: the integral of the absolute torque
  rate over the step, in torque ranges (the torque's total variation). It charges every change
  of the torque by its size, however fast: a policy that switches the hierarchy back and forth
  pays for each switch, a steady one pays only for the motion the task needs. ``info`` also has
  ``torque_rate``, the root mean square of ``|r_k|`` over the step's ticks [1/s].
- **Joint jerk.** ``sum_k |qdd_k - qdd_{k-1}|_1`` over the step's ticks [rad/s^2]: summed over an
  episode it is the integral of the absolute joint jerk over time. An env built with
  ``jerk_weight = w > 0`` pays ``-w min(jerk, 1000)`` per step (the term ``jerk``): no id registers
  it; it charges training for the quantity the tables report.

The first tick after a reset has no predecessor and counts for neither.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["MAX_JERK_TERM", "MAX_TORQUE_RATE_TERM", "SmoothnessMeter"]

#: Bound of the step's torque variation in the reward term [torque ranges] (it sets the worst step).
MAX_TORQUE_RATE_TERM = 10.0
#: Bound of the step's joint jerk in the reward term [rad/s^2] (about 100 times a tuned rule's mean
#: step on KukaObstacle-v2; it sets the worst step).
MAX_JERK_TERM = 1000.0


class SmoothnessMeter:
    """The torque rate and the joint jerk of the control ticks of one env step (:meth:`add_step`).

    Args:
        tau_max: ``(n,)`` torque bounds [N m].
        dt: control period [s].
    """

    def __init__(self, tau_max: np.ndarray, dt: float) -> None:
        self._inverse_tau_max = 1.0 / np.asarray(tau_max, dtype=float)
        self._inverse_dt = 1.0 / dt
        self.reset()

    def reset(self) -> None:
        """Forget the previous tick (a new episode) and clear the step's sums."""
        self._tau: np.ndarray | None = None
        self._qacc: np.ndarray | None = None
        self._clear()

    def _clear(self) -> None:
        self._rate_sq = 0.0
        self._ticks = 0
        #: The step's torque variation ``sum_k |tau_k - tau_{k-1}|_1 / tau_max`` [torque ranges].
        self.variation = 0.0
        #: The step's joint jerk ``sum_k |qdd_k - qdd_{k-1}|_1`` [rad/s^2].
        self.jerk = 0.0

    def add_step(self, tau: np.ndarray, qacc: np.ndarray) -> None:
        """The step's sums from its ticks: ``(ticks, n)`` torques applied and accelerations produced."""
        self._clear()
        if not len(tau):
            return
        tau = tau * self._inverse_tau_max
        if self._tau is not None:  # the step's first tick against the previous step's last
            d = np.diff(tau, axis=0, prepend=self._tau[None])
            jerk = np.diff(qacc, axis=0, prepend=self._qacc[None])
        else:
            d = np.diff(tau, axis=0)
            jerk = np.diff(qacc, axis=0)
        self._rate_sq = float(np.einsum("ij,ij->", d, d))
        self.variation = float(np.abs(d).sum())
        self._ticks = len(d)
        self.jerk = float(np.abs(jerk).sum())
        self._tau, self._qacc = tau[-1].copy(), qacc[-1].copy()

    @property
    def torque_rate(self) -> float:
        """Root mean square of ``|r_k|`` over the step's ticks [1/s] (0 before a second tick)."""
        if not self._ticks:
            return 0.0
        return float(np.sqrt(self._rate_sq / self._ticks)) * self._inverse_dt

    def term(self, weight: float) -> float:
        """The step's reward term ``-weight min(variation, 10)``."""
        return -weight * min(self.variation, MAX_TORQUE_RATE_TERM)

    def jerk_term(self, weight: float) -> float:
        """The step's jerk term ``-weight min(jerk, 1000)``."""
        return -weight * min(self.jerk, MAX_JERK_TERM)

    def get_state(self) -> dict[str, Any]:
        """The previous tick (what the next step's first tick compares with)."""
        return {
            "tau": None if self._tau is None else self._tau.copy(),
            "qacc": None if self._qacc is None else self._qacc.copy(),
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`get_state`."""
        self.reset()
        if state["tau"] is not None:
            self._tau = np.array(state["tau"], dtype=float)
            self._qacc = np.array(state["qacc"], dtype=float)
