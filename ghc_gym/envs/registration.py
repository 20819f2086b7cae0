"""Registration of the ghc_gym environments with Gymnasium (done on ``import ghc_gym``)."""

from __future__ import annotations

import gymnasium as gym

__all__ = ["ENV_SPECS", "register_envs"]

#: id -> (entry point, max_episode_steps)
ENV_SPECS: dict[str, tuple[str, int]] = {
    "ghc_gym/KukaPrioritySwitch-v1": ("ghc_gym.envs.priority_switch:KukaPrioritySwitchEnv", 2500),
    "ghc_gym/KukaLemniscate-v1": ("ghc_gym.envs.lemniscate:KukaLemniscateEnv", 2500),
    "ghc_gym/KukaForce-v1": ("ghc_gym.envs.force:KukaForceEnv", 500),
    "ghc_gym/KukaObstacle-v1": ("ghc_gym.envs.obstacle:KukaObstacleEnv", 1000),
}


def register_envs() -> None:
    """Register every environment of :data:`ENV_SPECS` (idempotent)."""
    for env_id, (entry_point, max_steps) in ENV_SPECS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, max_episode_steps=max_steps)
