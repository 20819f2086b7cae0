"""Gymnasium environments on MuJoCo (this layer owns the simulation; it builds no QP)."""

from ghc_gym.envs.base import GHCEnv
from ghc_gym.envs.force import KukaForceEnv
from ghc_gym.envs.lemniscate import KukaLemniscateEnv
from ghc_gym.envs.obstacle import KukaObstacleEnv
from ghc_gym.envs.priority_switch import KukaPrioritySwitchEnv
from ghc_gym.envs.simulation import Simulation
from ghc_gym.envs.wrappers import HierarchyActions

__all__ = [
    "GHCEnv",
    "HierarchyActions",
    "KukaForceEnv",
    "KukaLemniscateEnv",
    "KukaObstacleEnv",
    "KukaPrioritySwitchEnv",
    "Simulation",
]
