"""Exceptions raised by the controllers."""

from __future__ import annotations

from typing import Any

__all__ = ["ControllerError", "QPSolveError"]


class ControllerError(RuntimeError):
    """Base class of controller failures (bad input raises ValueError instead)."""


class QPSolveError(ControllerError):
    """A quadratic program could not be solved.

    Attributes:
        problem: the :class:`~ghc_gym.controller.qp.QuadraticProblem` that failed.
        solution: the solver's answer (a ``qpsolvers.Solution``) or None if it raised.
        solver: name of the qpsolvers backend.
        level: index of the failed QP in a cascade (0 for single-QP controllers).
    """

    def __init__(
        self, message: str, problem: Any, solution: Any = None, solver: str = "", level: int = 0
    ) -> None:
        super().__init__(message)
        self.problem = problem
        self.solution = solution
        self.solver = solver
        self.level = level
