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
    """Base class: implement :meth:`act`; :meth:`predict` batches and unbatches around it.

    A policy that keeps a state or honours ``deterministic`` (a trained model) overrides
    :meth:`predict_batch` instead.
    """

    def act(self, observations: np.ndarray) -> np.ndarray:
        """The actions ``(n, ...)`` for observations ``(n, obs_dim)``."""
        raise NotImplementedError

    def predict_batch(
        self, observations: np.ndarray, state: Any, episode_start: np.ndarray | None, deterministic: bool
    ) -> tuple[np.ndarray, Any]:
        """``(actions, state)`` for a batch ``(n, obs_dim)``; by default :meth:`act`, state unchanged."""
        return self.act(observations), state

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
            state: returned unchanged, unless :meth:`predict_batch` keeps one.
            episode_start: passed to :meth:`predict_batch` (unused by :meth:`act`).
            deterministic: passed to :meth:`predict_batch` (unused by :meth:`act`).
        """
        obs = np.asarray(observation, dtype=float)
        single = obs.ndim == 1
        actions, state = self.predict_batch(obs[None] if single else obs, state, episode_start, deterministic)
        return (actions[0] if single else actions), state
