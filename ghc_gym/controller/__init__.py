"""Generalized hierarchical control and its baselines: arrays in, arrays out (no MuJoCo here)."""

from __future__ import annotations

from typing import Any

from ghc_gym.controller.base import ENGINES, ControlDiagnostics, Controller, ControlOutput
from ghc_gym.controller.compiled import COMPILED_SOLVER, COMPILED_SOLVERS
from ghc_gym.controller.errors import ControllerError, QPSolveError
from ghc_gym.controller.ghc import GHCController
from ghc_gym.controller.hqp import HQPController
from ghc_gym.controller.limit_tasks import JointLimitTask
from ghc_gym.controller.limits import JointLimits, next_velocity_bounds
from ghc_gym.controller.model import FrameState, RobotModel, RobotState
from ghc_gym.controller.priorities import (
    parse_hierarchy,
    strict_levels,
    transition_alpha,
    validate_alpha,
)
from ghc_gym.controller.projector import (
    DEFAULT_EPS,
    generalized_projector,
    generalized_projectors,
    null_space_basis,
    orthonormal_basis,
)
from ghc_gym.controller.qp import DEFAULT_SOLVER, QuadraticProblem, available_solvers
from ghc_gym.controller.tasks import (
    STATIC_GAINS,
    TRACKING_GAINS,
    ForceTask,
    FrameOrientationTask,
    FramePositionTask,
    PostureTask,
    Task,
    TaskTerms,
)
from ghc_gym.controller.weighted import WeightedQPController, task_weights

#: Controllers selectable by name.
CONTROLLERS: dict[str, type[Controller]] = {
    "ghc": GHCController,
    "hqp": HQPController,
    "weighted": WeightedQPController,
}


def make_controller(name: str, *args: Any, **kwargs: Any) -> Controller:
    """Build a controller by name (``"ghc"``, ``"hqp"`` or ``"weighted"``).

    Args:
        name: controller name.
        *args: positional arguments of :class:`Controller` (model, tasks, limits).
        **kwargs: keyword arguments of the controller class.

    Raises:
        TypeError: ``name`` is not a string.
        ValueError: unknown name (the message lists the known ones).
    """
    if not isinstance(name, str):
        raise TypeError(f"name must be a controller name, one of {sorted(CONTROLLERS)}; got {name!r}")
    try:
        cls = CONTROLLERS[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; choose from {sorted(CONTROLLERS)}") from None
    return cls(*args, **kwargs)


__all__ = [
    "COMPILED_SOLVER",
    "COMPILED_SOLVERS",
    "CONTROLLERS",
    "DEFAULT_EPS",
    "DEFAULT_SOLVER",
    "ENGINES",
    "STATIC_GAINS",
    "TRACKING_GAINS",
    "ControlDiagnostics",
    "ControlOutput",
    "Controller",
    "ControllerError",
    "ForceTask",
    "FrameOrientationTask",
    "FramePositionTask",
    "FrameState",
    "GHCController",
    "HQPController",
    "JointLimitTask",
    "JointLimits",
    "PostureTask",
    "QPSolveError",
    "QuadraticProblem",
    "RobotModel",
    "RobotState",
    "Task",
    "TaskTerms",
    "WeightedQPController",
    "available_solvers",
    "generalized_projector",
    "generalized_projectors",
    "make_controller",
    "next_velocity_bounds",
    "null_space_basis",
    "orthonormal_basis",
    "parse_hierarchy",
    "strict_levels",
    "task_weights",
    "transition_alpha",
    "validate_alpha",
]
