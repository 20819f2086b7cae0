"""Wrappers: a discrete action over named hierarchies."""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces

__all__ = ["HierarchyActions"]


class HierarchyActions(gym.ActionWrapper):
    """A ``Discrete`` action that picks one of a list of hierarchies (usable by DQN).

    Action ``k`` commands ``hierarchies[k]``; the env switches to it along eq. 15 over
    ``transition_time`` seconds, evaluated at every control tick.

    Args:
        env: a ghc_gym env in ``action_mode="alpha"``.
        hierarchies: hierarchy strings (``"1>2>3"``) or ``(nt, nt)`` priority matrices.
        transition_time: eq. 15 transition duration [s]; None keeps the env's.
    """

    def __init__(
        self,
        env: gym.Env,
        hierarchies: Sequence[str | np.ndarray],
        transition_time: float | None = None,
    ) -> None:
        super().__init__(env)
        base = env.unwrapped
        if getattr(base, "action_mode", None) != "alpha":
            raise ValueError("HierarchyActions needs an env with action_mode='alpha'")
        if not hierarchies:
            raise ValueError("hierarchies must name at least one hierarchy")
        if transition_time is not None:  # the env checks it and keeps it for pickled copies
            base.transition_time = transition_time
        self.hierarchies = list(hierarchies)
        self._actions = [base.encode_action(h) for h in self.hierarchies]
        self.action_space = spaces.Discrete(len(self._actions))

    def action(self, action: int) -> np.ndarray:
        """The continuous action of hierarchy ``action``."""
        if not self.action_space.contains(int(action)) or int(action) != action:
            raise ValueError(f"action must be an integer in [0, {len(self._actions)}), got {action!r}")
        return self._actions[int(action)]
