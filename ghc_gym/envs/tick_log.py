"""The control ticks of one env step, a row each, for the meters to reduce once per step."""

from __future__ import annotations

import numpy as np

__all__ = ["TickLog"]


class TickLog:
    """Per tick of the current step: the torques commanded and applied [N m], the state reached.

    Args:
        n: number of joints.
    """

    def __init__(self, n: int) -> None:
        self._rows = np.empty((8, 5, n))  # grown when a step has more ticks
        self.count = 0
        #: Whether every tick of the step applied the torque it commanded (no copy of it then).
        self._as_applied = True

    def start_step(self) -> None:
        """Forget the previous step's ticks."""
        self.count = 0
        self._as_applied = True

    def add(
        self, tau: np.ndarray, q: np.ndarray, v: np.ndarray, qacc: np.ndarray, commanded: np.ndarray
    ) -> None:
        """Record a tick: ``tau`` applied, ``q`` [rad], ``v`` [rad/s], ``qacc`` [rad/s^2] reached.

        ``commanded`` is the torque the controller commanded (``tau`` but for a delay); when it is
        ``tau`` itself it is not copied a second time.
        """
        k = self.count
        rows = self._rows
        if k == len(rows):
            rows = self._rows = np.concatenate([rows, np.empty_like(rows)])
        row = rows[k]
        row[0] = tau
        row[1] = q
        row[2] = v
        row[3] = qacc
        if commanded is not tau:
            if self._as_applied:  # the earlier ticks of the step commanded what they applied
                rows[:k, 4] = rows[:k, 0]
                self._as_applied = False
            row[4] = commanded
        elif not self._as_applied:
            row[4] = tau
        self.count = k + 1

    @property
    def tau(self) -> np.ndarray:
        """``(ticks, n)`` torques applied [N m]."""
        return self._rows[: self.count, 0]

    @property
    def q(self) -> np.ndarray:
        """``(ticks, n)`` joint positions after each tick [rad]."""
        return self._rows[: self.count, 1]

    @property
    def v(self) -> np.ndarray:
        """``(ticks, n)`` joint velocities after each tick [rad/s]."""
        return self._rows[: self.count, 2]

    @property
    def qacc(self) -> np.ndarray:
        """``(ticks, n)`` joint accelerations of each tick [rad/s^2]."""
        return self._rows[: self.count, 3]

    @property
    def commanded(self) -> np.ndarray:
        """``(ticks, n)`` torques commanded (before a delay) [N m]."""
        return self._rows[: self.count, 0 if self._as_applied else 4]
