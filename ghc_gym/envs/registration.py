"""Registration of the ghc_gym environments with Gymnasium (done on ``import ghc_gym``)."""

from __future__ import annotations

import gymnasium as gym
from gymnasium.envs.registration import WrapperSpec

from ghc_gym.envs.base import GHCEnv
from ghc_gym.envs.force import KukaForceEnv
from ghc_gym.envs.lemniscate import KukaLemniscateEnv
from ghc_gym.envs.obstacle import KukaObstacleEnv
from ghc_gym.envs.priority_switch import KukaPrioritySwitchEnv

__all__ = ["ENV_CLASSES", "ENV_SPECS", "register_envs"]

#: id -> env class; each id's step limit is its class's ``default_episode_steps``.
ENV_CLASSES: dict[str, type[GHCEnv]] = {
    "ghc_gym/KukaPrioritySwitch-v1": KukaPrioritySwitchEnv,
    "ghc_gym/KukaLemniscate-v1": KukaLemniscateEnv,
    "ghc_gym/KukaForce-v1": KukaForceEnv,
    "ghc_gym/KukaObstacle-v1": KukaObstacleEnv,
}

#: id -> (entry point, max_episode_steps), derived from :data:`ENV_CLASSES`.
ENV_SPECS: dict[str, tuple[str, int]] = {
    env_id: (f"{cls.__module__}:{cls.__name__}", cls.default_episode_steps)
    for env_id, cls in ENV_CLASSES.items()
}

#: Applied above the time limit: tells the env the limit in force (see EpisodeLimit).
_EPISODE_LIMIT = WrapperSpec("EpisodeLimit", "ghc_gym.envs.wrappers:EpisodeLimit", {})


def register_envs() -> None:
    """Register every environment of :data:`ENV_SPECS` (idempotent)."""
    for env_id, (entry_point, max_steps) in ENV_SPECS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point=entry_point,
                max_episode_steps=max_steps,
                additional_wrappers=(_EPISODE_LIMIT,),
            )
