"""The priorities an env applies at each tick: commands, eq. 15 transitions and rate integration."""

from __future__ import annotations

import numpy as np

from ghc_gym.controller.priorities import transition_alpha
from ghc_gym.envs.validation import check_real

__all__ = ["PriorityState"]


class PriorityState:
    """How :class:`~ghc_gym.envs.base.GHCEnv` moves its priorities from tick to tick (a mixin)."""

    @property
    def transition_time(self) -> float:
        """Duration [s] of the eq. 15 transition to a new command (``"alpha"`` mode).

        Setting it (as :class:`~ghc_gym.envs.HierarchyActions` does) also sets the value a pickled
        copy is constructed with.
        """
        return self._transition_time

    @transition_time.setter
    def transition_time(self, value: float) -> None:
        self._transition_time = check_real("transition_time", value, low=0.0, unit="s")
        if hasattr(self, "_ezpickle_kwargs"):
            self._ezpickle_kwargs["transition_time"] = self._transition_time

    def _params_of(self, alpha: np.ndarray) -> np.ndarray:
        """Parameters of ``alpha`` (``"alpha_rate"`` mode integrates them; it needs them exact)."""
        if self.action_mode == "alpha_rate":
            return self.parametrization.encode(alpha)
        return np.zeros(self.parametrization.size)

    def _command_alpha(self, target: np.ndarray) -> None:
        """Start an eq. 15 transition to ``target`` unless it is already the target."""
        if float(np.abs(target - self._alpha_to).max()) <= 1e-9:  # cheaper than np.allclose per tick
            return
        self._alpha_from = self._alpha.copy()
        self._alpha_to = target
        self._transition_start = self.sim.time

    def _advance_alpha(self, rate: np.ndarray | None) -> None:
        if rate is not None:
            self._params = np.clip(self._params + rate * self.sim.dt, 0.0, 1.0)
            self._alpha = self.parametrization.decode(self._params)
            return
        t1 = self._transition_start
        t2 = t1 + self.transition_time
        now = self.sim.data.time
        settled = self._settled
        # After the transition the priorities stay put: reuse them (no per-tick re-validation).
        if (
            settled is not None
            and now >= t2
            and settled[0] is self._alpha_from
            and settled[1] is self._alpha_to
            and settled[2] == t1
        ):
            self._alpha = settled[3]
            return
        self._alpha = transition_alpha(self._alpha_from, self._alpha_to, now, t1, t2)
        self._settled = (self._alpha_from, self._alpha_to, t1, self._alpha) if now >= t2 else None
