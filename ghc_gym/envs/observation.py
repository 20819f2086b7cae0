"""The observation of the envs: joint state, task errors, priorities and each env's own entries."""

from __future__ import annotations

import numpy as np

__all__ = ["OBS_BOUND", "OBS_TIME_BOUND", "Observation"]

#: Bound of unbounded observation entries (errors [m, rad], targets [m], forces [N]).
OBS_BOUND = 1e3
#: Upper bound of the observation's last entry, the time since the reset [s].
OBS_TIME_BOUND = 1e6


class Observation:
    """Observation, its bounds and the task errors of :class:`~ghc_gym.envs.base.GHCEnv` (a mixin)."""

    def _task_errors(self) -> list[np.ndarray]:
        """Error vector of each task at the current state (computed once per state).

        The observation, the reward and ``info`` all need them after a step: the dynamics are
        evaluated once, and again only after the simulation has moved (or been reset).
        """
        key = (self._episode, self.sim.data.time)
        if self._errors_key != key:
            state = self.controller.model.compute(self.sim.q, self.sim.v)
            # dt = 0: integrating tasks (force) do not advance their integrators here.
            self._errors = [t.terms(state, 0.0).error for t in self.tasks]
            self._errors_key = key
        return self._errors

    def _named_errors(self) -> dict[str, float]:
        return {
            t.name: float(np.linalg.norm(e)) for t, e in zip(self.tasks, self._task_errors(), strict=True)
        }

    def _observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Generous finite bounds for the observation.

        Joints +-2 pi rad, velocities +-100 rad/s, errors and env-specific entries +-OBS_BOUND,
        priorities [0, 1], time [0, OBS_TIME_BOUND].
        """
        n = self.robot.n_joints
        nt = len(self.tasks)
        extra_low, extra_high = self._extra_observation_bounds()
        low = np.concatenate(
            [
                np.full(n, -2 * np.pi),
                np.full(n, -100.0),
                np.full(sum(t.dim for t in self.tasks), -OBS_BOUND),
                np.zeros(nt * nt),
                extra_low,
                [0.0],
            ]
        )
        high = np.concatenate(
            [
                np.full(n, 2 * np.pi),
                np.full(n, 100.0),
                np.full(sum(t.dim for t in self.tasks), OBS_BOUND),
                np.ones(nt * nt),
                extra_high,
                [OBS_TIME_BOUND],
            ]
        )
        return low, high

    def _extra_observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of :meth:`_extra_observation` (default: +-OBS_BOUND)."""
        size = self._extra_observation().size
        return np.full(size, -OBS_BOUND), np.full(size, OBS_BOUND)

    def _observation(self) -> np.ndarray:
        return np.concatenate(
            [
                self.sim.q,
                self.sim.v,
                *self._task_errors(),
                self._alpha.ravel(),
                self._extra_observation(),
                [self.sim.time],
            ]
        )
