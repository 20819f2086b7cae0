"""Priority matrices, hierarchy strings and smooth priority transitions (paper section 3, eq. 15).

Convention (paper, eq. 4): ``alpha[i, j]`` is the priority of task ``j`` with respect to task ``i``:

* ``alpha[i, j] = 1``: task ``j`` is strictly above task ``i`` (``i`` may not disturb ``j``);
* ``alpha[i, j] = 0``: task ``j`` is strictly below task ``i``;
* in between: a non-strict priority, the larger the more ``j`` restricts ``i``;
* ``alpha[i, i] = 1`` deletes task ``i`` (it is projected into its own null space), ``0`` keeps it.

Hierarchy strings number tasks from 1: ``"3>2>1"`` is a strict chain (task 3 on top), tasks absent
from the text are deleted (``"1>3"`` removes task 2), and several chains separated by commas form a
priority network closed transitively (``"1>2>3, 4>5>6, 2>5"``). Pairs that the network leaves
unrelated get the non-strict value 0.5 both ways, so ``alpha[j, i] = 1 - alpha[i, j]`` off the
diagonal.
"""

from __future__ import annotations

import math
import re

import numpy as np

__all__ = [
    "parse_hierarchy",
    "strict_levels",
    "transition_alpha",
    "transition_profile",
    "validate_alpha",
]

_TOKEN = re.compile(r"^\s*(\d+)\s*$")


def validate_alpha(alpha: np.ndarray, n_tasks: int | None = None, name: str = "alpha") -> np.ndarray:
    """Check a priority matrix and return it as a float array.

    Args:
        alpha: ``(nt, nt)`` priority matrix with entries in [0, 1].
        n_tasks: expected number of tasks, or None to accept any square shape.
        name: argument name used in error messages.

    Returns:
        A float64 copy of ``alpha``.

    Raises:
        ValueError: wrong shape, NaN or infinite entries, or entries outside [0, 1].
    """
    a = np.array(alpha, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise ValueError(f"{name} must be a square (n_tasks, n_tasks) matrix, got shape {a.shape}")
    if n_tasks is not None and a.shape != (n_tasks, n_tasks):
        raise ValueError(f"{name} must have shape ({n_tasks}, {n_tasks}), got {a.shape}")
    if a.size and 0.0 <= a.min() and a.max() <= 1.0:  # False with NaN: checked below
        return a
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or infinite entries")
    if np.any(a < 0.0) or np.any(a > 1.0):
        raise ValueError(f"{name} entries must lie in [0, 1]; got min {a.min():.6g}, max {a.max():.6g}")
    return a


def parse_hierarchy(text: str, n_tasks: int) -> np.ndarray:
    """Turn a hierarchy string into a priority matrix.

    Args:
        text: chains of 1-based task numbers joined by ``>`` (higher first), separated by commas,
            e.g. ``"3>2>1"``, ``"1>3"`` or ``"1>2>3, 4>5>6, 2>5"``. A lone number keeps just that
            task.
        n_tasks: number of tasks of the controller.

    Returns:
        ``(n_tasks, n_tasks)`` priority matrix (see the module docstring for the semantics).

    Raises:
        ValueError: bad syntax, a task number outside ``1..n_tasks``, a cycle such as
            ``"1>2, 2>1"`` or ``"1>2>1"``, or an empty hierarchy.
    """
    if not isinstance(text, str):
        raise ValueError(f"hierarchy must be a string, got {type(text).__name__}")
    if not isinstance(n_tasks, (int, np.integer)) or n_tasks < 1:
        raise ValueError(f"n_tasks must be a positive integer, got {n_tasks!r}")
    if not text.strip():
        raise ValueError("hierarchy is empty: name at least one task, e.g. '1>2>3'")
    above = np.zeros((n_tasks, n_tasks), dtype=bool)  # above[a, b]: a strictly above b
    active = np.zeros(n_tasks, dtype=bool)
    for chain in text.split(","):
        parts = chain.split(">")
        tasks = []
        for part in parts:
            match = _TOKEN.match(part)
            if match is None:
                raise ValueError(
                    f"bad hierarchy syntax in {text!r}: {part.strip()!r} is not a task number "
                    "(expected chains such as '1>2>3' separated by commas)"
                )
            task = int(match.group(1))
            if not 1 <= task <= n_tasks:
                raise ValueError(
                    f"unknown task {task} in hierarchy {text!r}: tasks are numbered 1..{n_tasks}"
                )
            tasks.append(task - 1)
        active[tasks] = True
        for hi, lo in zip(tasks[:-1], tasks[1:], strict=True):
            above[hi, lo] = True
    # Transitive closure (Floyd-Warshall on booleans).
    for k in range(n_tasks):
        above |= above[:, [k]] & above[[k], :]
    if np.any(np.diag(above)):
        cyc = [str(i + 1) for i in np.flatnonzero(np.diag(above))]
        raise ValueError(f"hierarchy {text!r} has a cycle through tasks {', '.join(cyc)}")
    alpha = np.full((n_tasks, n_tasks), 0.5)
    # alpha[i, j] = 1 when j is above i.
    alpha[above.T] = 1.0
    alpha[above] = 0.0
    for d in np.flatnonzero(~active):
        alpha[:, d] = 0.0  # a deleted task restricts no task
        alpha[d, :] = 1.0
    both_deleted = np.outer(~active, ~active)
    alpha[both_deleted] = 0.5
    np.fill_diagonal(alpha, np.where(active, 0.0, 1.0))
    return alpha


def transition_profile(elapsed: float, duration: float) -> float:
    """The share of an eq. 15 transition done ``elapsed`` seconds after its start.

    ``0.5 - 0.5 cos(pi elapsed / duration)``, 0 before the start and 1 from ``duration`` on (a
    step at the start when ``duration`` is 0). The caller checks that both are finite.
    """
    if duration <= 0.0:
        return 0.0 if elapsed < 0.0 else 1.0
    tau = min(max(elapsed / duration, 0.0), 1.0)
    return 0.5 - 0.5 * math.cos(math.pi * tau)


def transition_alpha(
    alpha_from: np.ndarray, alpha_to: np.ndarray, t: float, t1: float, t2: float
) -> np.ndarray:
    """Priority matrix during a smooth transition (eq. 15, applied entrywise).

    ``alpha(t) = alpha_from + (alpha_to - alpha_from) * (0.5 - 0.5 cos(pi (t - t1) / (t2 - t1)))``
    for ``t`` in ``[t1, t2]``, ``alpha_from`` before and ``alpha_to`` after. With ``t2 == t1`` the
    change is a step at ``t1``.

    Args:
        alpha_from: ``(nt, nt)`` priorities before the transition.
        alpha_to: ``(nt, nt)`` priorities after it.
        t: current time [s].
        t1: start of the transition [s].
        t2: end of the transition [s], ``t2 >= t1``.

    Raises:
        ValueError: ``t2 < t1``, non-finite times, or invalid matrices.
    """
    a0 = validate_alpha(alpha_from, name="alpha_from")
    a1 = validate_alpha(alpha_to, a0.shape[0], name="alpha_to")
    for label, value in (("t", t), ("t1", t1), ("t2", t2)):
        if not math.isfinite(value):
            raise ValueError(f"{label} must be finite, got {value!r}")
    if t2 < t1:
        raise ValueError(f"transition end t2={t2} is before its start t1={t1}")
    return a0 + (a1 - a0) * transition_profile(t - t1, t2 - t1)


def strict_levels(alpha: np.ndarray) -> list[list[int]]:
    """Derive a strict order of priority levels from a priority matrix, by rounding at 0.5.

    Task ``i`` is active when ``alpha[i, i] < 0.5``. An active task ``j`` counts as above an active
    task ``i`` when ``alpha[i, j] > 0.5``. A task's level is the number of active tasks above it;
    tasks with the same count share a level. This is how the strict-hierarchy baselines (HQP)
    read a priority matrix: non-strict values are rounded, 0.5 means "same level".

    Args:
        alpha: ``(nt, nt)`` priority matrix.

    Returns:
        Levels from highest to lowest, each a sorted list of 0-based task indices. Deleted tasks
        appear in no level.
    """
    a = validate_alpha(alpha)
    active = np.diag(a) < 0.5
    idx = np.flatnonzero(active)
    sub = a[np.ix_(idx, idx)].copy()
    np.fill_diagonal(sub, 0.0)
    n_above = (sub > 0.5).sum(axis=1)
    levels: list[list[int]] = []
    for count in np.unique(n_above):
        levels.append(sorted(int(i) for i in idx[n_above == count]))
    return levels
