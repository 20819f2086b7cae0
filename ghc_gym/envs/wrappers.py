"""Wrappers: the episode limit in force, and the ``-v1`` discrete action over named hierarchies."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import RecordConstructorArgs

__all__ = ["EpisodeLimit", "HierarchyActions"]


class EpisodeLimit(gym.Wrapper, RecordConstructorArgs):
    """Tells a ghc_gym env the step limit of the time limit below it (registered with every id).

    ``gymnasium.make`` applies this wrapper above its :class:`~gymnasium.wrappers.TimeLimit`, so
    that the env's failure penalty (the worst step reward times the episode's limit) uses the
    limit in force, ``gymnasium.make(..., max_episode_steps=N)`` included. Without a time limit
    (``max_episode_steps=-1``) the env keeps its default. Steps pass through unchanged.
    """

    def __init__(self, env: gym.Env) -> None:
        RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)
        self._sync()

    def _sync(self) -> None:
        inner: Any = self.env
        while isinstance(inner, gym.Wrapper):
            if isinstance(inner, gym.wrappers.TimeLimit):
                self.env.unwrapped.set_episode_limit(inner._max_episode_steps)
                return
            inner = inner.env
        self.env.unwrapped.set_episode_limit(None)

    def __setstate__(self, state: dict[str, Any]) -> None:
        # A pickled env is rebuilt by its constructor: tell the copy its limit again.
        self.__dict__.update(state)
        self._sync()


class HierarchyActions(gym.ActionWrapper):
    """A ``Discrete`` action that picks one of a list of hierarchies (the ``-v1`` way; usable by DQN).

    ``action="hierarchies"`` is the same choice as an action layer of the env itself; this
    wrapper stays for runs and models made with it. Action ``k`` commands ``hierarchies[k]``; the
    env switches to it along eq. 15 over ``transition_time`` seconds, evaluated at every control
    tick.

    Args:
        env: a ghc_gym env with ``action="priorities"`` (``action_mode="alpha"``).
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
            raise ValueError("HierarchyActions needs an env with action='priorities' (action_mode='alpha')")
        if not hierarchies:
            raise ValueError("hierarchies must name at least one hierarchy")
        if transition_time is not None:  # checked by the env's action layer
            base.transition_time = transition_time
        self.transition_time = base.transition_time
        self.hierarchies = list(hierarchies)
        self._actions = [base.encode_action(h) for h in self.hierarchies]
        self.action_space = spaces.Discrete(len(self._actions))

    def __setstate__(self, state: dict[str, Any]) -> None:
        # A pickled env is rebuilt by its constructor: put this wrapper's transition time back.
        self.__dict__.update(state)
        self.env.unwrapped.transition_time = self.transition_time

    def action(self, action: int) -> np.ndarray:
        """The continuous action of hierarchy ``action``."""
        if not self.action_space.contains(int(action)) or int(action) != action:
            raise ValueError(f"action must be an integer in [0, {len(self._actions)}), got {action!r}")
        return self._actions[int(action)]
