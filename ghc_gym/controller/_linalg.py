"""Small dense linear algebra through LAPACK (scipy), without numpy.linalg's per-call overhead.

The controllers call these a few times per 1 kHz tick on matrices of a few dozen rows, where
numpy.linalg's Python-level checks cost more than the factorisation. scipy comes with qpsolvers;
without it, numpy.linalg does the same work.
"""

from __future__ import annotations

import functools

import numpy as np

try:
    from scipy.linalg import lapack
except ImportError:  # pragma: no cover
    lapack = None

__all__ = ["cholesky", "identity", "solve_lower_transposed", "solve_spd"]


@functools.lru_cache(maxsize=16)
def identity(n: int) -> np.ndarray:
    """A read-only ``(n, n)`` identity matrix, shared (cheaper than ``np.eye`` every tick)."""
    eye = np.eye(n)
    eye.flags.writeable = False
    return eye


def solve_spd(A: np.ndarray, B: np.ndarray, overwrite: bool = False) -> np.ndarray:
    """``A^-1 B`` for a symmetric positive definite ``A``.

    Args:
        A: ``(n, n)`` matrix.
        B: ``(n,)`` or ``(n, k)`` right-hand side.
        overwrite: whether ``A`` and ``B`` may be overwritten (then pass them in Fortran order,
            e.g. ``A.T`` for a symmetric C-ordered ``A``, to save copies).

    Raises:
        numpy.linalg.LinAlgError: ``A`` is not positive definite.
    """
    if lapack is not None:
        _, X, info = lapack.dposv(A, B, overwrite_a=int(overwrite), overwrite_b=int(overwrite))
        if info == 0:
            return X
        raise np.linalg.LinAlgError(f"matrix not positive definite (dposv info {info})")
    L = np.linalg.cholesky(A)
    return np.linalg.solve(L.T, np.linalg.solve(L, B))


def cholesky(A: np.ndarray) -> np.ndarray:
    """Lower Cholesky factor of a symmetric positive definite ``A`` (its lower triangle is read).

    Raises:
        numpy.linalg.LinAlgError: ``A`` is not positive definite.
    """
    if lapack is not None:
        L, info = lapack.dpotrf(A, lower=1)
        if info == 0:
            return L
        raise np.linalg.LinAlgError(f"matrix not positive definite (dpotrf info {info})")
    return np.linalg.cholesky(np.tril(A) + np.tril(A, -1).T)


def solve_lower_transposed(L: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``L^-T b`` for a lower-triangular ``L``."""
    if lapack is not None:
        x, info = lapack.dtrtrs(L, b, lower=1, trans=1)
        if info == 0:
            return x
    return np.linalg.solve(L.T, b)
