"""The solver layer: a quadratic program as arrays, solved by any qpsolvers backend by name.

Convention (qpsolvers): minimise ``1/2 x^T P x + q^T x`` subject to ``G x <= h``, ``A x = b`` and
``lb <= x <= ub``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import qpsolvers

from ghc_gym.controller.errors import QPSolveError

__all__ = ["DEFAULT_SOLVER", "QPResult", "QuadraticProblem", "available_solvers", "solve"]

#: The default backend.
DEFAULT_SOLVER = "piqp"

#: Backend settings applied unless overridden. piqp: its Ruiz preconditioner made it stall or
#: declare feasible problems infeasible when bounds of very different scales meet (velocity rows
#: of ~1e3 rad/s^2 beside torque rows, HQP levels whose feasible set is thin); without it, piqp
#: solved all of ~9,000 controller problems recorded along closed-loop runs (with it: 12
#: failures), and a tighter infeasibility tolerance guards the slack-heavy cases.
SOLVER_DEFAULTS: dict[str, dict] = {"piqp": {"preconditioner_iter": 0, "eps_primal_inf": 1e-8}}


def available_solvers() -> list[str]:
    """Names of the installed qpsolvers backends."""
    return list(qpsolvers.available_solvers)


def check_solver(name: str) -> str:
    """Return ``name`` if it is an installed backend.

    Raises:
        ValueError: naming the installed backends otherwise.
    """
    if name not in qpsolvers.available_solvers:
        raise ValueError(
            f"solver {name!r} is not an installed qpsolvers backend; installed: "
            f"{sorted(qpsolvers.available_solvers)}"
        )
    return name


@dataclass
class QuadraticProblem:
    """A QP in qpsolvers' form (see the module docstring); unused parts are None.

    Attributes:
        P: ``(k, k)`` symmetric positive semi-definite cost matrix.
        q: ``(k,)`` linear cost.
        G: ``(p, k)`` inequality matrix.
        h: ``(p,)`` inequality bound.
        A: ``(e, k)`` equality matrix.
        b: ``(e,)`` equality right-hand side.
        lb: ``(k,)`` lower bounds.
        ub: ``(k,)`` upper bounds.
    """

    P: np.ndarray
    q: np.ndarray
    G: np.ndarray | None = None
    h: np.ndarray | None = None
    A: np.ndarray | None = None
    b: np.ndarray | None = None
    lb: np.ndarray | None = None
    ub: np.ndarray | None = None

    def objective(self, x: np.ndarray) -> float:
        """Cost ``1/2 x^T P x + q^T x`` at ``x``."""
        return float(0.5 * x @ self.P @ x + self.q @ x)

    def max_violation(self, x: np.ndarray) -> float:
        """Largest violation of any constraint at ``x`` (0 when feasible)."""
        worst = 0.0
        if self.G is not None:
            worst = max(worst, float(np.max(self.G @ x - self.h, initial=0.0)))
        if self.A is not None:
            worst = max(worst, float(np.max(np.abs(self.A @ x - self.b), initial=0.0)))
        if self.lb is not None:
            worst = max(worst, float(np.max(self.lb - x, initial=0.0)))
        if self.ub is not None:
            worst = max(worst, float(np.max(x - self.ub, initial=0.0)))
        return worst


@dataclass(frozen=True)
class QPResult:
    """A solved QP.

    Attributes:
        x: ``(k,)`` primal solution.
        solve_time: wall time of the solver call [s].
        status: ``"optimal"``.
    """

    x: np.ndarray
    solve_time: float
    status: str


def solve(problem: QuadraticProblem, solver: str = DEFAULT_SOLVER, level: int = 0, **options) -> QPResult:
    """Solve ``problem`` with the named backend.

    Args:
        problem: the QP.
        solver: qpsolvers backend name.
        level: index of this QP in a cascade, carried by the exception.
        **options: passed to the backend, over :data:`SOLVER_DEFAULTS`.

    Raises:
        QPSolveError: the backend raised, found no solution, or returned non-finite values.
    """
    qp = qpsolvers.Problem(
        problem.P, problem.q, problem.G, problem.h, problem.A, problem.b, problem.lb, problem.ub
    )
    start = time.perf_counter()
    try:
        sol = qpsolvers.solve_problem(qp, solver=solver, **{**SOLVER_DEFAULTS.get(solver, {}), **options})
    except Exception as exc:  # noqa: BLE001 - any backend failure becomes a typed error
        raise QPSolveError(
            f"solver {solver!r} raised {type(exc).__name__}: {exc}", problem, None, solver, level
        ) from exc
    elapsed = time.perf_counter() - start
    if not sol.found or sol.x is None:
        raise QPSolveError(f"solver {solver!r} found no solution", problem, sol, solver, level)
    x = np.asarray(sol.x, dtype=float)
    if not np.all(np.isfinite(x)):
        raise QPSolveError(f"solver {solver!r} returned non-finite values", problem, sol, solver, level)
    return QPResult(x=x, solve_time=elapsed, status="optimal")
