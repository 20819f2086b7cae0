"""The env set-up a learned policy was trained in (what the evaluation plays it in)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["RunSetup"]


@dataclass(frozen=True)
class RunSetup:
    """The env a learned policy was trained in: id, keyword arguments, episode limit.

    Attributes:
        env_id: the env id.
        env_kwargs: its keyword arguments (``max_episode_steps`` apart).
        max_episode_steps: the episode limit (None: the registered one).
    """

    env_id: str
    env_kwargs: dict[str, Any]
    max_episode_steps: int | None
