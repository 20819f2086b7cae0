"""Gymnasium environments on MuJoCo (this layer owns the simulation; it builds no QP)."""

from ghc_gym.envs.action_layers import (
    ActionContext,
    ActionLayer,
    HierarchyLayer,
    PriorityLayer,
    PriorityRateLayer,
)
from ghc_gym.envs.base import GHCEnv
from ghc_gym.envs.conditions import Conditions
from ghc_gym.envs.crossing import KukaCrossingEnv
from ghc_gym.envs.direct_layers import JointTargetLayer, TaskTargetLayer, TorqueLayer
from ghc_gym.envs.force import KukaForceEnv
from ghc_gym.envs.layers import ACTION_LAYERS, make_action_layer
from ghc_gym.envs.lemniscate import KukaLemniscateEnv
from ghc_gym.envs.observation import ObsEntry, ObservationLayout
from ghc_gym.envs.obstacle import KukaObstacleEnv
from ghc_gym.envs.priority_switch import KukaPrioritySwitchEnv
from ghc_gym.envs.simulation import Simulation
from ghc_gym.envs.wrappers import EpisodeLimit, HierarchyActions

__all__ = [
    "ACTION_LAYERS",
    "ActionContext",
    "ActionLayer",
    "Conditions",
    "EpisodeLimit",
    "GHCEnv",
    "KukaCrossingEnv",
    "HierarchyActions",
    "HierarchyLayer",
    "JointTargetLayer",
    "KukaForceEnv",
    "KukaLemniscateEnv",
    "KukaObstacleEnv",
    "KukaPrioritySwitchEnv",
    "ObsEntry",
    "ObservationLayout",
    "PriorityLayer",
    "PriorityRateLayer",
    "Simulation",
    "TaskTargetLayer",
    "TorqueLayer",
    "make_action_layer",
]
