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

    def start_step(self) -> None:
        """Forget the previous step's ticks."""
        self.count = 0

    def add(
        self, tau: np.ndarray, q: np.ndarray, v: np.ndarray, qacc: np.ndarray, commanded: np.ndarray
    ) -> None:
        """Record a tick: ``tau`` applied, ``q`` [rad], ``v`` [rad/s], ``qacc`` [rad/s^2] reached.

        ``commanded`` is the torque the controller commanded (``tau`` but for a delay).
        """
        k = self.count
        if k == len(self._rows):
            self._rows = np.concatenate([self._rows, np.empty_like(self._rows)])
        row = self._rows[k]
        row[0] = tau
        row[1] = q
        row[2] = v
        row[3] = qacc
        row[4] = commanded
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
        return self._rows[: self.count, 4]
