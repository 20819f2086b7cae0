"""The reference engine's solver layer: a quadratic program as arrays, solved by a qpsolvers backend.

Convention (qpsolvers): minimise ``1/2 x^T P x + q^T x`` subject to ``G x <= h``, ``A x = b`` and
``lb <= x <= ub``. Every backend is called through ``qpsolvers.solve_problem``; a failure raises
:class:`~ghc_gym.controller.errors.QPSolveError` carrying the problem and qpsolvers' answer.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import qpsolvers

from ghc_gym.controller.errors import QPSolveError

__all__ = [
    "DEFAULT_SOLVER",
    "QPResult",
    "QuadraticProblem",
    "available_solvers",
    "check_solver",
    "check_solver_options",
    "solve",
]

#: The reference engine's default backend.
DEFAULT_SOLVER = "piqp"

#: Backend settings applied unless overridden. piqp: its Ruiz preconditioner made it stall or
#: declare feasible problems infeasible when bounds of very different scales meet (velocity rows
#: of ~1e3 rad/s^2 beside torque rows, HQP levels whose feasible set is thin); without it, piqp
#: solved all of ~9,000 controller problems recorded along closed-loop runs (with it: 12
#: failures), and a tighter infeasibility tolerance guards the slack-heavy cases.
SOLVER_DEFAULTS: dict[str, dict] = {"piqp": {"preconditioner_iter": 0, "eps_primal_inf": 1e-8}}

#: Settings of a second attempt when a backend fails with its defaults. piqp: a few problems that
#: its preconditioner-free run cannot solve (small HQP levels with a vanishing regularization)
#: are solved with its default preconditioner. A retry is reported (:attr:`QPResult.attempts`,
#: and the controllers' diagnostics). Not used when the user sets any of these keys.
SOLVER_RETRY: dict[str, dict] = {"piqp": {"preconditioner_iter": 10, "eps_primal_inf": 1e-8}}

#: Options qpsolvers itself takes for every backend.
_QPSOLVERS_OPTIONS = frozenset({"initvals", "verbose"})


def available_solvers() -> list[str]:
    """Names of the installed qpsolvers backends."""
    return list(qpsolvers.available_solvers)


def check_solver(name: str) -> str:
    """Return ``name`` if it is an installed backend.

    Raises:
        TypeError: ``name`` is not a string.
        ValueError: naming the installed backends otherwise.
    """
    if not isinstance(name, str):
        raise TypeError(f"solver must be a solver name, got {name!r}")
    if name not in qpsolvers.available_solvers:
        raise ValueError(
            f"solver {name!r} is not an installed qpsolvers backend; installed: "
            f"{sorted(qpsolvers.available_solvers)}"
        )
    return name


@functools.cache
def _backend_options(solver: str) -> frozenset[str] | None:
    """The settings ``solver`` accepts through qpsolvers, or None when they cannot be listed."""
    if solver == "piqp":
        import piqp

        names = {a for a in dir(piqp.DenseSolver().settings) if not a.startswith("_")} | {"backend"}
    elif solver == "daqp":
        import daqp

        names = set(daqp.Model().settings)
    elif solver == "proxqp":
        import proxsuite

        names = {a for a in dir(proxsuite.proxqp.Settings()) if not a.startswith("_")} | {"backend"}
    elif solver == "quadprog":
        names = set()
    else:
        return None
    return frozenset(names | _QPSOLVERS_OPTIONS)


def check_solver_options(solver: str, options: dict[str, Any]) -> dict[str, Any]:
    """Check ``options`` against the settings of ``solver`` (at construction, not per tick).

    Known names are required for piqp, daqp, proxqp and quadprog (other backends' options are
    passed to qpsolvers as they are). Numbers must be finite; iteration limits (names with
    ``iter``) positive integers; tolerances (names starting with ``eps`` or holding ``tol``)
    positive: values that would make every solve fail are refused here.

    Raises:
        TypeError: ``options`` is not a dict, or a key is not a string.
        ValueError: an unknown name (the message lists the known ones) or a value out of range.
    """
    if not isinstance(options, dict):
        raise TypeError(f"solver_options must be a dict, got {options!r}")
    known = _backend_options(solver)
    for key, value in options.items():
        if not isinstance(key, str):
            raise TypeError(f"solver_options keys must be strings, got {key!r}")
        if known is not None and key not in known:
            raise ValueError(
                f"solver_options[{key!r}] is not a setting of solver {solver!r}; known: {sorted(known)}"
            )
        if isinstance(value, bool) or not isinstance(value, int | float):
            continue
        if not math.isfinite(value):
            raise ValueError(f"solver_options[{key!r}] must be finite, got {value!r}")
        if "iter" in key and not (float(value).is_integer() and value >= 1):
            raise ValueError(f"solver_options[{key!r}] must be a positive integer, got {value!r}")
        if (key.startswith("eps") or "tol" in key) and not value > 0:
            raise ValueError(f"solver_options[{key!r}] must be positive, got {value!r}")
    return dict(options)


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
        solve_time: wall time of the solver calls [s].
        attempts: 1, or 2 when the first attempt failed and :data:`SOLVER_RETRY`'s settings
            solved it.
    """

    x: np.ndarray
    solve_time: float
    attempts: int = 1


def _attempt(problem: QuadraticProblem, solver: str, level: int, options: dict) -> tuple[np.ndarray, Any]:
    qp = qpsolvers.Problem(
        problem.P, problem.q, problem.G, problem.h, problem.A, problem.b, problem.lb, problem.ub
    )
    try:
        sol = qpsolvers.solve_problem(qp, solver=solver, **options)
    except Exception as exc:  # noqa: BLE001 - any backend failure becomes a typed error
        raise QPSolveError(
            f"solver {solver!r} raised {type(exc).__name__}: {exc}", problem, None, solver, level
        ) from exc
    if not sol.found or sol.x is None:
        raise QPSolveError(f"solver {solver!r} found no solution", problem, sol, solver, level)
    x = np.asarray(sol.x, dtype=float)
    if not np.isfinite(x).all():
        raise QPSolveError(f"solver {solver!r} returned non-finite values", problem, sol, solver, level)
    return x, sol


def solve(problem: QuadraticProblem, solver: str = DEFAULT_SOLVER, level: int = 0, **options) -> QPResult:
    """Solve ``problem`` with the named backend (through qpsolvers).

    Args:
        problem: the QP.
        solver: qpsolvers backend name.
        level: index of this QP in a cascade, carried by the exception.
        **options: passed to the backend, over :data:`SOLVER_DEFAULTS`.

    Raises:
        QPSolveError: the backend raised, found no solution, or returned non-finite values (after
            the :data:`SOLVER_RETRY` attempt where one applies).
    """
    start = time.perf_counter()
    try:
        x, _ = _attempt(problem, solver, level, {**SOLVER_DEFAULTS.get(solver, {}), **options})
    except QPSolveError as first:
        retry = SOLVER_RETRY.get(solver)
        if retry is None or any(key in options for key in retry):
            raise
        try:
            x, _ = _attempt(problem, solver, level, {**options, **retry})
        except QPSolveError:
            raise first from None
        return QPResult(x=x, solve_time=time.perf_counter() - start, attempts=2)
    return QPResult(x=x, solve_time=time.perf_counter() - start)
