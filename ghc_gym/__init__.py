"""ghc_gym: Gymnasium environments whose action is the task priorities of a GHC-controlled KUKA arm.

Importing the package registers the environments (namespace ``ghc_gym``, e.g.
``gymnasium.make("ghc_gym/KukaPrioritySwitch-v1")``).
"""

from __future__ import annotations

from ghc_gym.envs.registration import register_envs

__version__ = "0.1.0"

register_envs()

__all__ = ["__version__", "register_envs"]
