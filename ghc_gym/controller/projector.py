"""Generalized projectors (paper section 4.2, eq. 11, Algorithms 1 and 2), written for reading.

:func:`orthonormal_basis` is Algorithm 1 and :func:`generalized_projector` Algorithm 2, line by
line; :func:`generalized_projectors` applies Algorithm 2 to every task and
:func:`null_space_basis` completes Algorithm 1's basis (the HQP baseline's parametrisation). This
is the reference engine's code and the compiled engine's specification (see
:mod:`ghc_gym.controller.compiled`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = [
    "DEFAULT_EPS",
    "generalized_projector",
    "generalized_projectors",
    "null_space_basis",
    "orthonormal_basis",
]

#: Threshold on the norm of an orthogonalised row below which the row counts as dependent
#: (Algorithm 1, line 11). Jacobian rows of the arms here have norms of order 0.1 to 1.
DEFAULT_EPS = 1e-6


def _check_eps(eps: float) -> float:
    eps = float(eps)
    if not eps > 0.0 or not math.isfinite(eps):
        raise ValueError(f"eps must be a positive finite number, got {eps!r}")
    return eps


def orthonormal_basis(jacobian: np.ndarray, eps: float = DEFAULT_EPS) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal basis of the row space of ``J``, rows taken in order (Algorithm 1).

    Each row of ``J`` is orthogonalised against the basis rows found so far; it joins the basis if
    the remainder's norm exceeds ``eps``. The loop stops once ``n`` rows are found. The
    orthogonalisation is classical Gram-Schmidt applied twice (one projection onto the basis,
    then the same on the remainder), as accurate as modified Gram-Schmidt and two matrix-vector
    products per row.

    Args:
        jacobian: ``(m, n)`` stacked Jacobian.
        eps: dependence threshold on the remainder's norm.

    Returns:
        ``(B, origin)``: ``B`` of shape ``(r, n)`` with orthonormal rows, ``r`` the numerical rank,
        and ``origin`` of shape ``(r,)``, the index in ``J`` of the row each basis row came from.
    """
    eps = _check_eps(eps)
    J = np.asarray(jacobian, dtype=float)
    if J.ndim != 2:
        raise ValueError(f"jacobian must be a 2-D array, got shape {J.shape}")
    m, n = J.shape
    B = np.zeros((min(m, n), n))
    origin = np.zeros(min(m, n), dtype=int)
    i = 0
    for k in range(m):
        if i >= n:
            break
        basis = B[:i]
        row = J[k] - (basis @ J[k]) @ basis
        row -= (basis @ row) @ basis
        norm = math.sqrt(row @ row)
        if norm > eps:
            B[i] = row / norm
            origin[i] = k
            i += 1
    return B[:i].copy(), origin[:i].copy()


def _check_alpha_rows(alpha_rows: np.ndarray, m: int) -> np.ndarray:
    a = np.asarray(alpha_rows, dtype=float)
    if a.shape != (m,):
        raise ValueError(f"alpha_rows must have one value per Jacobian row, shape ({m},); got {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(a < 0.0) or np.any(a > 1.0):
        raise ValueError("alpha_rows entries must be finite and lie in [0, 1]")
    return a


def generalized_projector(
    jacobian: np.ndarray, alpha_rows: np.ndarray, eps: float = DEFAULT_EPS
) -> np.ndarray:
    """Generalized projector ``P_i(A_i)`` of one task (Algorithm 2, eq. 11).

    Args:
        jacobian: ``(m, n)`` augmented Jacobian of all tasks (eq. 10).
        alpha_rows: ``(m,)`` diagonal of ``A_i``: the priority, with respect to task ``i``, of the
            task each row belongs to.
        eps: dependence threshold of Algorithm 1.

    Returns:
        ``(n, n)`` projector ``I - B^T A^{r,s} B``.
    """
    J = np.asarray(jacobian, dtype=float)
    if J.ndim != 2:
        raise ValueError(f"jacobian must be a 2-D array, got shape {J.shape}")
    a = _check_alpha_rows(alpha_rows, J.shape[0])
    n = J.shape[1]
    index = np.argsort(-a, kind="stable")  # descending, ties keep the row order
    a_sorted = a[index]
    J_sorted = J[index]
    B, origin = orthonormal_basis(J_sorted, eps)
    a_sub = a_sorted[origin]
    return np.eye(n) - B.T @ np.diag(a_sub) @ B


def generalized_projectors(
    jacobian: np.ndarray,
    alpha: np.ndarray,
    task_dims: Sequence[int],
    eps: float = DEFAULT_EPS,
) -> np.ndarray:
    """Projectors of all tasks: Algorithm 2 for each (:func:`generalized_projector`).

    Args:
        jacobian: ``(m, n)`` augmented Jacobian, task blocks stacked in task order.
        alpha: ``(nt, nt)`` priority matrix; row ``i`` gives the diagonal blocks of ``A_i``.
        task_dims: ``(nt,)`` number of rows of each task, summing to ``m``.
        eps: dependence threshold of Algorithm 1.

    Returns:
        ``(nt, n, n)`` array, ``[i]`` the projector ``P_i(A_i)``.
    """
    J = np.asarray(jacobian, dtype=float)
    dims = [int(d) for d in task_dims]
    nt = len(dims)
    a = np.asarray(alpha, dtype=float)
    if a.shape != (nt, nt):
        raise ValueError(f"alpha must have shape ({nt}, {nt}) for {nt} tasks, got {a.shape}")
    if J.ndim != 2 or J.shape[0] != sum(dims):
        raise ValueError(f"jacobian must have {sum(dims)} rows (sum of task_dims), got {J.shape}")
    task_of_row = np.repeat(np.arange(nt), dims)
    return np.array([generalized_projector(J, a[i][task_of_row], eps) for i in range(nt)])


def null_space_basis(jacobian: np.ndarray, eps: float = DEFAULT_EPS) -> np.ndarray:
    """Orthonormal basis ``(n, n - r)`` of the null space of the rows of ``J``.

    ``r`` is the rank Algorithm 1 finds (:func:`orthonormal_basis`); the columns span the
    orthogonal complement of its basis rows (the last columns of a complete QR of ``B^T``).
    """
    J = np.asarray(jacobian, dtype=float)
    n = J.shape[1]
    B, _ = orthonormal_basis(J, eps)
    if B.shape[0] == 0:
        return np.eye(n)
    Q, _ = np.linalg.qr(B.T, mode="complete")
    return Q[:, B.shape[0] :]
