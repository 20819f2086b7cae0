"""The hooks an env implements on top of :class:`~ghc_gym.envs.base.GHCEnv`.

An env of the suite is a scene, its tasks, a reward, its own observation entries and these hooks;
:class:`~ghc_gym.envs.base.GHCEnv` runs them in its data path (see its module docstring). The
abstract ones must be implemented; the others default to nothing.
"""

from __future__ import annotations

from abc import abstractmethod
from typing import Any

import numpy as np

from ghc_gym.controller import Task
from ghc_gym.envs.observation import ObsEntry
from ghc_gym.envs.simulation import Marker, SceneBuilder

__all__ = ["EnvHooks"]


class EnvHooks:
    """The subclass hooks of an env (``self`` is the :class:`~ghc_gym.envs.base.GHCEnv`)."""

    tasks: list[Task]

    def _scene_builder(self) -> SceneBuilder | None:
        """Function adding the scene's bodies to the robot's MjSpec (default: none)."""
        return None

    @abstractmethod
    def _make_tasks(self) -> list[Task]:
        """The controller's tasks, in priority-matrix order."""

    def _deletable_tasks(self) -> tuple[str, ...]:
        """Names of the tasks the action may delete (default: all but ``"posture"``)."""
        return tuple(t.name for t in self.tasks if t.name != "posture")

    def _tracked_frames(self) -> tuple[str, ...]:
        """Frames the robot model must track."""
        return (self.robot.ee_site, self.robot.elbow_site)

    @abstractmethod
    def _reset_episode(
        self, rng: np.random.Generator, options: dict[str, Any]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Draw targets and return the initial ``(q, alpha)``."""

    def _after_reset(self) -> None:
        """Set what depends on the start state (called after the simulation is reset)."""

    def _worst_step_reward(self) -> float:
        """The lowest reward one step can pay (every term at its bound); sets the failure penalty."""
        return -10.0

    def _extra_state(self) -> dict[str, Any]:
        """Env-specific state for :meth:`get_state` (phases, obstacle motion, measurements)."""
        return {}

    def _set_extra_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`_extra_state` returned."""

    def _start_step(self) -> None:
        """Reset the per-step accumulators (called before a step's first tick)."""

    def _before_tick(self) -> None:
        """Update time-varying targets and measurements before a control tick."""

    def _contact(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Measured contact ``(jacobian, wrench on the robot)`` for the controller, or None."""
        return None

    def _after_tick(self) -> None:
        """Accumulate per-tick quantities after a simulation step."""

    def _observation_entries(self) -> list[ObsEntry]:
        """The env's own observation entries (targets, phase, forces, obstacle)."""
        return []

    def _observation_values(self) -> list[np.ndarray]:
        """The values of :meth:`_observation_entries`, in order."""
        return []

    @abstractmethod
    def _reward(self) -> tuple[float, dict[str, float]]:
        """Reward of the last env step and its named terms (reads the state, changes nothing)."""

    def _extra_info(self) -> dict[str, Any]:
        """Env-specific ``info`` entries of a step."""
        return {}

    def _terminate(self) -> tuple[bool, str]:
        """Whether the episode ends (beyond the common unsafe-state check), and why."""
        return False, ""

    def _render_markers(self) -> list[Marker]:
        """Targets and paths drawn into rendered frames (default: none)."""
        return []
