"""The interface every non-SB3 policy of ghc_gym shares: stable-baselines3's ``predict``.

A policy maps a batch of (unnormalized) observations to a batch of actions in :meth:`BatchPolicy.act`;
``predict`` takes one observation or a batch, as a stable-baselines3 model does, and returns the
state it was given (these policies keep none), so schedules, rules, profiles and trained agents
are evaluated alike.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["BatchPolicy"]


class BatchPolicy:
    """Base class: implement :meth:`act`; :meth:`predict` batches and unbatches around it."""

    def act(self, observations: np.ndarray) -> np.ndarray:
        """The actions ``(n, ...)`` for observations ``(n, obs_dim)``."""
        raise NotImplementedError

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Return ``(action, state)`` like a stable-baselines3 model.

        Args:
            observation: one observation ``(obs_dim,)`` or a batch ``(n_envs, obs_dim)``.
            state: returned unchanged.
            episode_start: unused (these policies keep no state across steps).
            deterministic: unused (the policy decides how it acts).
        """
        obs = np.asarray(observation, dtype=float)
        single = obs.ndim == 1
        actions = self.act(obs[None] if single else obs)
        return (actions[0] if single else actions), state
