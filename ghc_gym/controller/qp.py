"""The solver layer: a quadratic program as arrays, solved by any qpsolvers backend by name.

Convention (qpsolvers): minimise ``1/2 x^T P x + q^T x`` subject to ``G x <= h``, ``A x = b`` and
``lb <= x <= ub``.

piqp and daqp are called through their own APIs (:class:`QPSolver`, which keeps their workspace
from one control tick to the next), every other backend through qpsolvers
(:func:`solve_generic`); both paths give the same solutions within solver tolerance.
"""

from __future__ import annotations

import functools
import importlib.metadata
import math
import re
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import qpsolvers

from ghc_gym.controller.errors import QPSolveError

try:
    import piqp
except ImportError:  # pragma: no cover - piqp is a dependency
    piqp = None
try:
    import daqp
except ImportError:  # pragma: no cover - optional
    daqp = None

__all__ = [
    "DEFAULT_SOLVER",
    "QPResult",
    "QPSolver",
    "QuadraticProblem",
    "available_solvers",
    "solve",
    "solve_generic",
]

#: The default backend.
DEFAULT_SOLVER = "piqp"

#: Backend settings applied unless overridden. piqp: its Ruiz preconditioner made it stall or
#: declare feasible problems infeasible when bounds of very different scales meet (velocity rows
#: of ~1e3 rad/s^2 beside torque rows, HQP levels whose feasible set is thin); without it, piqp
#: solved all of ~9,000 controller problems recorded along closed-loop runs (with it: 12
#: failures), and a tighter infeasibility tolerance guards the slack-heavy cases.
SOLVER_DEFAULTS: dict[str, dict] = {"piqp": {"preconditioner_iter": 0, "eps_primal_inf": 1e-8}}

#: Settings of a second attempt when a backend fails with its defaults. piqp: a few problems that
#: its preconditioner-free run cannot solve (small HQP levels with a vanishing regularization)
#: are solved with its default preconditioner. A retry is reported: the result's status says so
#: and the controllers' diagnostics carry it. Not used when the user sets any of these keys.
SOLVER_RETRY: dict[str, dict] = {"piqp": {"preconditioner_iter": 10, "eps_primal_inf": 1e-8}}


@functools.cache
def _version(package: str) -> tuple[int, ...]:
    """``(major, minor)`` of an installed distribution, ``(0,)`` if unknown."""
    try:
        text = importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return (0,)
    return tuple(int(part) for part in re.findall(r"\d+", text)[:2])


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
        status: ``"optimal"``, or ``"optimal (retried)"`` when :data:`SOLVER_RETRY` was needed.
    """

    x: np.ndarray
    solve_time: float
    status: str


def solve(problem: QuadraticProblem, solver: str = DEFAULT_SOLVER, level: int = 0, **options) -> QPResult:
    """Solve ``problem`` with the named backend.

    piqp and daqp are called through their own APIs (see :class:`QPSolver`), any other backend
    through qpsolvers (:func:`solve_generic`).

    Args:
        problem: the QP.
        solver: qpsolvers backend name.
        level: index of this QP in a cascade, carried by the exception.
        **options: passed to the backend, over :data:`SOLVER_DEFAULTS`.

    Raises:
        QPSolveError: the backend raised, found no solution, or returned non-finite values.
    """
    return QPSolver(solver, **options).solve(problem, level)


def solve_generic(
    problem: QuadraticProblem, solver: str = DEFAULT_SOLVER, level: int = 0, **options
) -> QPResult:
    """Solve ``problem`` through qpsolvers, for any backend (the reference path of :func:`solve`).

    Args and exceptions as in :func:`solve`.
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
    return _result(np.asarray(sol.x, dtype=float), elapsed, problem, sol, solver, level)


def _result(
    x: np.ndarray, elapsed: float, problem: QuadraticProblem, sol: Any, solver: str, level: int
) -> QPResult:
    if not math.isfinite(x.dot(x)) and not np.isfinite(x).all():  # a cheap first test
        raise QPSolveError(f"solver {solver!r} returned non-finite values", problem, sol, solver, level)
    return QPResult(x=x, solve_time=elapsed, status="optimal")


def _failed_solution(problem: QuadraticProblem, x: np.ndarray | None, extras: dict) -> qpsolvers.Solution:
    """The ``qpsolvers.Solution`` a failed direct call is reported with (as qpsolvers would)."""
    qp = qpsolvers.Problem(
        problem.P, problem.q, problem.G, problem.h, problem.A, problem.b, problem.lb, problem.ub
    )
    return qpsolvers.Solution(qp, extras=extras, found=False, x=x)


class _Direct:
    """A backend called through its own API, keeping its workspace while the dimensions repeat."""

    name = ""

    def __init__(self, options: dict) -> None:
        self.options = options
        self._workspace: Any = None
        self._dims: tuple | None = None
        self._cached_bounds: tuple | None = None
        self._bounds: dict = {}

    def __getstate__(self) -> dict:
        return {
            "options": self.options,
            "_workspace": None,
            "_dims": None,
            "_cached_bounds": None,
            "_bounds": {},
        }

    @classmethod
    def accepts(cls, options: dict) -> bool:
        """Whether every option is a setting of the backend (else qpsolvers handles the call)."""
        raise NotImplementedError

    def run(self, problem: QuadraticProblem, level: int) -> tuple[np.ndarray, float]:
        """Return the solution and the solver's wall time, or raise :class:`QPSolveError`.

        A backend exception or a failed status drops the workspace (the next call sets up anew).
        """
        start = time.perf_counter()
        try:
            x, solved, x_reported, extras = self._solve(problem, _dims(problem))
        except Exception as exc:  # noqa: BLE001 - any backend failure becomes a typed error
            self._workspace = self._dims = None
            raise QPSolveError(
                f"solver {self.name!r} raised {type(exc).__name__}: {exc}", problem, None, self.name, level
            ) from exc
        elapsed = time.perf_counter() - start
        x = np.array(x, dtype=float)  # the backend's buffer is reused
        if not solved:
            self._workspace = self._dims = None
            sol = _failed_solution(problem, x if x_reported else None, extras)
            raise QPSolveError(f"solver {self.name!r} found no solution", problem, sol, self.name, level)
        return x, elapsed

    def _solve(self, problem: QuadraticProblem, dims: tuple) -> tuple[Any, bool, bool, dict]:
        """Set up or update the workspace and solve.

        Returns:
            ``(x, solved, report x on failure, extras of the failed solution)``.
        """
        raise NotImplementedError


def _dims(problem: QuadraticProblem) -> tuple:
    return (
        problem.q.shape[0],
        None if problem.G is None else problem.G.shape[0],
        None if problem.A is None else problem.A.shape[0],
        problem.lb is None,
        problem.ub is None,
    )


class _Piqp(_Direct):
    """piqp's dense solver: ``setup`` once, then ``update`` while the dimensions repeat.

    piqp is an interior-point method that starts every solve afresh, so an updated workspace
    returns the same iterates as a new one (and as qpsolvers, which sets a new one up per call).
    """

    name = "piqp"

    @classmethod
    def accepts(cls, options: dict) -> bool:
        return _piqp_accepts(tuple(sorted(options)))

    def _new(self) -> Any:
        workspace = piqp.DenseSolver()
        workspace.settings.verbose = False  # as qpsolvers, unless the options say otherwise
        for key, value in self.options.items():
            setattr(workspace.settings, key, value)
        return workspace

    def _solve(self, problem: QuadraticProblem, dims: tuple) -> tuple[Any, bool, bool, dict]:
        data = {  # piqp converts to its (Fortran) order itself
            "P": problem.P,
            "c": problem.q,
            "A": problem.A,
            "b": problem.b,
            "G": problem.G,
            "h_u": problem.h,
            "x_l": problem.lb,
            "x_u": problem.ub,
        }
        workspace = self._workspace
        if workspace is None or dims != self._dims:
            self._workspace = self._dims = None
            workspace = self._new()
            workspace.setup(**data)
            self._workspace, self._dims = workspace, dims
        else:
            # Read-only bounds that the workspace already holds (the controllers' templates)
            # need not be copied again.
            for key, value in (("x_l", problem.lb), ("x_u", problem.ub)):
                if value is not None and value is self._bounds.get(key) and not value.flags.writeable:
                    data[key] = None
            workspace.update(**data)
        self._bounds = {"x_l": problem.lb, "x_u": problem.ub}
        status = workspace.solve()
        return workspace.result.x, status == piqp.PIQP_SOLVED, True, {"info": workspace.result.info}


class _Daqp(_Direct):
    """daqp's reusable ``Model``: ``setup`` once, then ``update`` while the dimensions repeat.

    Each solve starts from an empty working set (no warm start), as qpsolvers' calls do; the
    problem is passed as qpsolvers passes it (bounds as daqp's simple bounds on every variable).
    """

    name = "daqp"

    @classmethod
    def accepts(cls, options: dict) -> bool:
        return _daqp_accepts(tuple(sorted(options)))

    def _solve(self, problem: QuadraticProblem, dims: tuple) -> tuple[Any, bool, bool, dict]:
        upper, lower, A, n_eq = self._rows(problem)
        m = upper.shape[0]
        sense = np.zeros(m, dtype=np.intc)  # new every call: daqp marks the active set in it
        if n_eq:
            sense[m - n_eq :] = 5  # equality rows
        H = np.ascontiguousarray(problem.P, dtype=float)
        f = np.ascontiguousarray(problem.q, dtype=float)
        model = self._workspace
        # daqp's update() fails (IndexError) on problems without constraint rows, every second
        # call: those get a fresh setup each time.
        if model is None or dims != self._dims or m == 0:
            self._workspace = self._dims = None
            model = daqp.Model()
            if self.options:
                model.settings = dict(self.options)
            flag = model.setup(H, f, A, upper, lower, sense)
            flag = flag[0] if isinstance(flag, tuple) else flag
            if flag < 0:
                raise RuntimeError(f"daqp setup failed with exit flag {flag}")
            self._workspace, self._dims = model, dims
        else:
            flag = model.update(H=H, f=f, A=A, bupper=upper, blower=lower, sense=sense)
            if flag < 0:
                raise RuntimeError(f"daqp update failed with exit flag {flag}")
        x, _, exitflag, info = model.solve()
        return x, exitflag > 0, False, {"exitflag": exitflag, "info": info}

    def _rows(self, problem: QuadraticProblem) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """The ``bupper``, ``blower``, constraint matrix and number of equality rows of daqp.

        As qpsolvers builds them: with bounds, every variable gets a simple bound (``+-1e30`` where
        there is none), then the rows of ``G`` and of ``A``. The parts that only depend on a
        read-only ``lb`` are kept from the last call.
        """
        n = problem.q.shape[0]
        G, A, lb, ub = problem.G, problem.A, problem.lb, problem.ub
        if A is None and ub is None and G is not None:  # the controllers' problems
            n_simple = 0 if lb is None else n
            key = (n, G.shape[0], lb is None)
            cached = self._cached_bounds
            if (
                cached is None
                or cached[0] != key
                or cached[1] is not lb
                or (lb is not None and lb.flags.writeable)
            ):
                lower = np.full(n_simple + G.shape[0], -1e30)
                if lb is not None:
                    lower[:n] = lb
                cached = self._cached_bounds = (key, lb, lower, np.full(n_simple, 1e30))
            upper = np.concatenate((cached[3], problem.h)) if n_simple else problem.h
            return upper, cached[2], G, 0
        blocks = [matrix for matrix in (G, A) if matrix is not None]
        matrix = np.vstack(blocks) if len(blocks) > 1 else blocks[0] if blocks else np.zeros((0, n))
        bounded = lb is not None or ub is not None
        n_simple = n if bounded else 0
        m = n_simple + matrix.shape[0]
        upper = np.empty(m)
        lower = np.full(m, -1e30)
        if bounded:
            upper[:n] = 1e30 if ub is None else ub
            if lb is not None:
                lower[:n] = lb
        row = n_simple
        for block, rhs in ((G, problem.h), (A, problem.b)):
            if block is not None:
                upper[row : row + block.shape[0]] = rhs
                row += block.shape[0]
        return upper, lower, np.ascontiguousarray(matrix, dtype=float), 0 if A is None else A.shape[0]


@functools.lru_cache(maxsize=64)
def _piqp_accepts(keys: tuple[str, ...]) -> bool:
    if piqp is None or _version("piqp") < (0, 6):  # older piqp: another setup signature
        return False
    settings = piqp.DenseSolver().settings
    return all(hasattr(settings, key) for key in keys)


@functools.lru_cache(maxsize=64)
def _daqp_accepts(keys: tuple[str, ...]) -> bool:
    if daqp is None or not hasattr(daqp, "Model"):
        return False
    settings = daqp.Model().settings
    return all(key in settings for key in keys)


_DIRECT: dict[str, type[_Direct]] = {"piqp": _Piqp, "daqp": _Daqp}


class QPSolver:
    """One backend with fixed settings, for a sequence of QPs (one per control tick).

    piqp and daqp are called through their own APIs, keeping their workspace from one problem to
    the next while the dimensions repeat; this saves qpsolvers' conversions and the solvers'
    setup. Their results equal those of :func:`solve_generic` within solver tolerance (tests check
    it). Other backends, or options that are not settings of the backend (e.g. qpsolvers'
    ``backend`` or ``initvals``), go through qpsolvers.

    Args:
        solver: qpsolvers backend name.
        **options: backend settings, over :data:`SOLVER_DEFAULTS`.
    """

    def __init__(self, solver: str = DEFAULT_SOLVER, **options) -> None:
        self.solver = check_solver(solver)
        self.options = dict(options)
        settings = {**SOLVER_DEFAULTS.get(solver, {}), **options}
        direct = _DIRECT.get(solver)
        self._direct = direct(settings) if direct is not None and direct.accepts(settings) else None

    @property
    def direct(self) -> bool:
        """Whether the backend is called through its own API (else through qpsolvers)."""
        return self._direct is not None

    def solve(self, problem: QuadraticProblem, level: int = 0) -> QPResult:
        """Solve ``problem``; see :func:`solve`."""
        if self._direct is None:
            return solve_generic(problem, self.solver, level, **self.options)
        try:
            x, elapsed = self._direct.run(problem, level)
        except QPSolveError as first:
            retry = SOLVER_RETRY.get(self.solver)
            if retry is None or any(key in self.options for key in retry):
                raise
            try:
                again = solve_generic(problem, self.solver, level, **{**self.options, **retry})
            except QPSolveError:
                raise first from None
            return QPResult(x=again.x, solve_time=again.solve_time, status="optimal (retried)")
        return _result(x, elapsed, problem, None, self.solver, level)
