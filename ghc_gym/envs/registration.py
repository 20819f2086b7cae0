"""Registration of the ghc_gym environments with Gymnasium (done on ``import ghc_gym``).

Each id is an env class with registered keyword arguments and a step limit
(:data:`ENV_VERSIONS`). The ``-v1`` ids are the classes' defaults: the paper's 1 kHz control and a
decision every 20 ms. The ``-v2`` ids are the set-ups that learn (:data:`LEARNING_SETUP`): 250 Hz
control, a decision every 0.1 s, an eq. 15 transition of 0.1 s to each new command and the
reward's torque-rate term; their episodes last as long as the ``-v1`` ones. Every argument of a
``-v2`` id can still be given to ``gymnasium.make`` (``timestep=0.001, control_substeps=100``
is the paper's 1 kHz control at the same decision rate).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import gymnasium as gym
from gymnasium.envs.registration import WrapperSpec

from ghc_gym.envs.base import GHCEnv
from ghc_gym.envs.crossing import KukaCrossingEnv
from ghc_gym.envs.force import KukaForceEnv
from ghc_gym.envs.lemniscate import KukaLemniscateEnv
from ghc_gym.envs.obstacle import KukaObstacleEnv
from ghc_gym.envs.priority_switch import KukaPrioritySwitchEnv

__all__ = [
    "ENV_CLASSES",
    "ENV_KWARGS",
    "ENV_SPECS",
    "ENV_VERSIONS",
    "LATEST_IDS",
    "LEARNING_SETUP",
    "EnvVersion",
    "register_envs",
]

#: The registered defaults of every ``-v2`` id (chosen on selection seeds; see the README's
#: "Learning set-ups"): 250 Hz control, a decision every 0.1 s, an eq. 15 transition over the
#: whole decision period, the torque-rate reward term, and rewards per 0.1 s (so that the
#: return keeps its units when ``control_substeps`` changes the decision rate).
LEARNING_SETUP: Mapping[str, Any] = MappingProxyType(
    {
        "timestep": 0.004,
        "control_substeps": 25,
        "transition_time": 0.1,
        "torque_rate_weight": 0.03,
        "reward_period": 0.1,
    }
)
#: Decision period of the ``-v2`` ids [s].
_V2_PERIOD = LEARNING_SETUP["timestep"] * LEARNING_SETUP["control_substeps"]
#: Decision period of the classes' defaults (the ``-v1`` ids) [s].
_V1_PERIOD = 0.001 * 20


@dataclass(frozen=True)
class EnvVersion:
    """One registered id: its class, the keyword arguments registered with it and its step limit."""

    cls: type[GHCEnv]
    kwargs: Mapping[str, Any] = field(default_factory=dict)
    max_episode_steps: int = 0

    @property
    def entry_point(self) -> str:
        """``module:Class`` of :attr:`cls`."""
        return f"{self.cls.__module__}:{self.cls.__name__}"


def _v1(cls: type[GHCEnv]) -> EnvVersion:
    return EnvVersion(cls, MappingProxyType({}), cls.default_episode_steps)


def _v2(cls: type[GHCEnv], **kwargs: Any) -> EnvVersion:
    steps = round(cls.default_episode_steps * _V1_PERIOD / _V2_PERIOD)
    return EnvVersion(cls, MappingProxyType({**LEARNING_SETUP, **kwargs}), steps)


#: Every registered id.
ENV_VERSIONS: dict[str, EnvVersion] = {
    "ghc_gym/KukaPrioritySwitch-v1": _v1(KukaPrioritySwitchEnv),
    "ghc_gym/KukaLemniscate-v1": _v1(KukaLemniscateEnv),
    "ghc_gym/KukaForce-v1": _v1(KukaForceEnv),
    "ghc_gym/KukaObstacle-v1": _v1(KukaObstacleEnv),
    "ghc_gym/KukaPrioritySwitch-v2": _v2(KukaPrioritySwitchEnv, action="hierarchies"),
    "ghc_gym/KukaPrioritySwitchRandom-v1": _v2(
        KukaPrioritySwitchEnv, action="hierarchies", phase_hierarchies="random"
    ),
    "ghc_gym/KukaLemniscate-v2": _v2(KukaLemniscateEnv, action="hierarchies"),
    "ghc_gym/KukaForce-v2": _v2(KukaForceEnv, action="hierarchies"),
    "ghc_gym/KukaObstacle-v2": _v2(KukaObstacleEnv, action="hierarchies"),
    "ghc_gym/KukaCrossing-v1": _v2(KukaCrossingEnv, action="hierarchies"),
}

#: id -> env class.
ENV_CLASSES: dict[str, type[GHCEnv]] = {env_id: v.cls for env_id, v in ENV_VERSIONS.items()}
#: id -> (entry point, max_episode_steps).
ENV_SPECS: dict[str, tuple[str, int]] = {
    env_id: (v.entry_point, v.max_episode_steps) for env_id, v in ENV_VERSIONS.items()
}
#: id -> the keyword arguments registered with it.
ENV_KWARGS: dict[str, Mapping[str, Any]] = {env_id: v.kwargs for env_id, v in ENV_VERSIONS.items()}
#: The newest version of each env (what the README's table and the learning results use).
LATEST_IDS: tuple[str, ...] = tuple(
    sorted(
        {
            env_id.rsplit("-v", 1)[0]: env_id
            for env_id in sorted(ENV_VERSIONS, key=lambda e: int(e.rsplit("-v", 1)[1]))
        }.values()
    )
)

#: Applied above the time limit: tells the env the limit in force (see EpisodeLimit).
_EPISODE_LIMIT = WrapperSpec("EpisodeLimit", "ghc_gym.envs.wrappers:EpisodeLimit", {})


def register_envs() -> None:
    """Register every id of :data:`ENV_VERSIONS` (idempotent)."""
    for env_id, version in ENV_VERSIONS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point=version.entry_point,
                max_episode_steps=version.max_episode_steps,
                kwargs=dict(version.kwargs),
                additional_wrappers=(_EPISODE_LIMIT,),
            )
