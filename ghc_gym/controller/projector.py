"""Generalized projectors (paper section 4.2, eq. 11, Algorithms 1 and 2).

:func:`orthonormal_basis` and :func:`generalized_projector` follow Algorithms 1 and 2 line by line
and serve as the reference. :func:`generalized_projectors` computes the projectors of all tasks at
once on a faster path (rows with zero priority dropped, one Householder QR through LAPACK per
longest row order, shared by the tasks whose orders are prefixes of it; without LAPACK,
Gram-Schmidt with re-orthogonalisation); tests prove it equal to the reference.
"""

from __future__ import annotations

import bisect
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ghc_gym.controller._linalg import identity

try:  # LAPACK's QR without numpy.linalg's per-call overhead (scipy comes with qpsolvers)
    from scipy.linalg.lapack import dgeqrf as _dgeqrf
    from scipy.linalg.lapack import dorgqr as _dorgqr
except ImportError:  # pragma: no cover
    _dgeqrf = _dorgqr = None

__all__ = [
    "DEFAULT_EPS",
    "generalized_projector",
    "generalized_projectors",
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

    Each row of ``J`` is orthogonalised against the basis rows found so far (modified Gram-Schmidt);
    it joins the basis if the remainder's norm exceeds ``eps``. The loop stops once ``n`` rows are
    found.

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
        row = J[k].copy()
        for j in range(i):
            row -= (row @ B[j]) * B[j]
        norm = np.linalg.norm(row)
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


class _Basis:
    """State of Algorithm 1 after some rows: ``B[:r]`` orthonormal, ``origin`` their row indices.

    :meth:`extend` continues the loop over further rows by classical Gram-Schmidt with one
    re-orthogonalisation pass per row (CGS2): as accurate as the modified Gram-Schmidt of
    :func:`orthonormal_basis` and the same basis (each row's remainder is the same vector, the
    rows join under the same test ``norm > eps``), with a handful of vector operations per row.
    """

    __slots__ = ("B", "origin", "r")

    def __init__(self, B: np.ndarray, r: int, origin: list[int]) -> None:
        self.B = B
        self.r = r
        self.origin = origin

    @classmethod
    def empty(cls, n: int) -> _Basis:
        return cls(np.empty((n, n)), 0, [])

    def snapshot(self) -> _Basis:
        """The current state; it stays valid while ``self`` is extended (rows past ``r`` only)."""
        return _Basis(self.B, self.r, list(self.origin))

    def resume(self) -> _Basis:
        """An independent copy to extend."""
        return _Basis(self.B.copy(), self.r, list(self.origin))

    def extend(self, J: np.ndarray, start: int, stop: int, eps: float) -> None:
        """Run Algorithm 1's loop over rows ``start:stop`` of ``J``."""
        B = self.B
        n = B.shape[1]
        r = self.r
        for k in range(start, stop):
            if r >= n:
                break
            a = J[k]
            if r:
                Bv = B[:r]
                w = a - Bv.dot(a).dot(Bv)
                w -= Bv.dot(w).dot(Bv)
            else:
                w = a
            norm = math.sqrt(w.dot(w))
            if norm > eps:
                B[r] = w / norm
                self.origin.append(k)
                r += 1
        self.r = r

    def result(self) -> tuple[np.ndarray, np.ndarray]:
        return self.B[: self.r].copy(), np.array(self.origin, dtype=int)


def _householder(A: np.ndarray, eps: float) -> tuple[np.ndarray | None, np.ndarray | None, list[int]]:
    """Algorithm 1 on the rows of ``A`` by Householder QR (LAPACK), dependent rows dropped.

    The QR of ``A^T`` is Gram-Schmidt's factorisation up to the signs of the columns of ``Q``:
    ``|R_kk|`` is the norm of row ``k``'s remainder against the rows before it, the quantity
    Algorithm 1 compares with ``eps``. At the first row whose remainder is not above ``eps``, the
    rows before it are settled; it is dropped and the QR redone (Householder's next reflections
    would otherwise include its direction of rounding noise). A last row that fails needs no
    redo. At most ``n`` rows are taken, as Algorithm 1 stops with ``n`` basis rows.

    Returns:
        ``(qr, tau, origin)``: ``dgeqrf``'s output for the rows ``origin`` (indices into ``A``,
        increasing) that form the basis, whose first ``len(origin)`` reflections give it; None
        for no basis row.
    """
    n = A.shape[1]
    keep = list(range(A.shape[0]))
    dropped = False
    while keep:
        take = keep[:n]
        qr, tau, _, _ = _dgeqrf((A[take] if dropped else A[: len(take)]).T)
        bad = next((j for j, d in enumerate(qr.diagonal().tolist()) if not abs(d) > eps), None)
        if bad is None:
            return qr, tau, take
        if bad == len(keep) - 1:
            return qr, tau, take[:bad]
        del keep[bad]
        dropped = True
    return None, None, []


def _fast_basis(J: np.ndarray, eps: float = DEFAULT_EPS) -> tuple[np.ndarray, np.ndarray]:
    """Same result as :func:`orthonormal_basis`, without its checks (fast path)."""
    m, n = J.shape
    if _dgeqrf is None:
        basis = _Basis.empty(n)
        basis.extend(J, 0, m, eps)
        return basis.result()
    qr, tau, origin = _householder(J, eps)
    r = len(origin)
    if r == 0:
        return np.zeros((0, n)), np.zeros(0, dtype=int)
    Q = _dorgqr(qr[:, :r], tau[:r])[0]
    Q *= np.sign(qr.diagonal()[:r])  # Gram-Schmidt's signs: R_kk > 0
    return Q.T.copy(), np.array(origin, dtype=int)


def _null_space(J: np.ndarray, eps: float = DEFAULT_EPS) -> np.ndarray:
    """Orthonormal basis ``(n, n - r)`` of the null space of the rows of ``J`` (``r``: rank).

    ``r`` is the number of rows of :func:`orthonormal_basis`; the columns span the orthogonal
    complement of its rows.
    """
    m, n = J.shape
    if _dgeqrf is not None:
        qr, tau, origin = _householder(J, eps)
        r = len(origin)
        if r == 0:
            return np.eye(n)
        if r == n:
            return np.zeros((n, 0))
        full = np.zeros((n, n), order="F")
        full[:, :r] = qr[:, :r]
        return _dorgqr(full, tau[:r])[0][:, r:]
    B, _ = _fast_basis(J, eps)
    if B.shape[0] == 0:
        return np.eye(n)
    _, _, vt = np.linalg.svd(B, full_matrices=True)
    return vt[B.shape[0] :].T


def generalized_projectors(
    jacobian: np.ndarray,
    alpha: np.ndarray,
    task_dims: Sequence[int],
    eps: float = DEFAULT_EPS,
) -> np.ndarray:
    """Projectors of all tasks at once (fast path, equal to :func:`generalized_projector`).

    The rows of task ``i``'s augmented Jacobian sort by the priorities ``alpha[i, j]`` of the
    tasks they belong to, ties in row order: the same order as sorting the *tasks* stably by
    ``alpha[i, :]`` and taking each task's rows in order. Rows of zero priority come last and
    weigh nothing, so they are dropped. Algorithm 1 is sequential, so its basis for a row order
    that is a prefix of another (in a strict hierarchy, every task's order is a prefix of the one
    of the task below it) is the first part of the longer one's: it is computed once per longest
    order, by Householder QR (:func:`_householder`; without LAPACK, by Gram-Schmidt with
    re-orthogonalisation, :class:`_Basis`). The projector ``I - B^T A B`` does not depend on the
    signs of the basis rows.

    Args:
        jacobian: ``(m, n)`` augmented Jacobian, task blocks stacked in task order.
        alpha: ``(nt, nt)`` priority matrix; row ``i`` gives the diagonal blocks of ``A_i``.
        task_dims: ``(nt,)`` number of rows of each task, summing to ``m``.
        eps: dependence threshold of Algorithm 1.

    Returns:
        ``(nt, n, n)`` array, ``[i]`` the projector ``P_i(A_i)``.
    """
    eps = _check_eps(eps)
    J = np.asarray(jacobian, dtype=float)
    dims = task_dims if type(task_dims) is tuple else tuple(int(d) for d in task_dims)
    nt = len(dims)
    a = np.asarray(alpha, dtype=float)
    if a.shape != (nt, nt):
        raise ValueError(f"alpha must have shape ({nt}, {nt}) for {nt} tasks, got {a.shape}")
    m = sum(dims)
    if J.ndim != 2 or J.shape[0] != m:
        raise ValueError(f"jacobian must have {m} rows (sum of task_dims), got {J.shape}")
    plan = _plan(a.tobytes(), dims)
    if _dgeqrf is None:
        return _cgs_projectors(J, plan, eps)
    return _qr_projectors(J, plan, eps)


def _qr_projectors(J: np.ndarray, plan: _Plan, eps: float) -> np.ndarray:
    """:func:`generalized_projectors` by Householder QR, one per longest row order."""
    n = J.shape[1]
    eye = identity(n)
    out = np.empty((len(plan.tasks), n, n))
    chains = []
    for index, rows in plan.chains:
        qr, tau, origin = _householder(J[index], eps)
        Q = _dorgqr(qr[:, : len(origin)], tau[: len(origin)])[0] if origin else None
        chains.append((Q, origin, rows))
    for i, (chain, n_rows, row_weight) in enumerate(plan.tasks):
        if chain < 0:
            out[i] = eye
            continue
        Q, origin, rows = chains[chain]
        r = bisect.bisect_left(origin, n_rows)  # basis rows that come from this task's rows
        if r == 0:
            out[i] = eye
            continue
        Qr = Q[:, :r]
        if row_weight is None:  # every kept row has priority 1 (a strict hierarchy)
            np.subtract(eye, Qr.dot(Qr.T), out=out[i])
        else:
            weights = [row_weight[rows[k]] for k in origin[:r]]
            np.subtract(eye, (Qr * weights).dot(Qr.T), out=out[i])
    return out


def _cgs_projectors(J: np.ndarray, plan: _Plan, eps: float) -> np.ndarray:
    """:func:`generalized_projectors` by Gram-Schmidt (:class:`_Basis`), prefixes shared."""
    n = J.shape[1]
    eye = identity(n)
    out = np.empty((len(plan.tasks), n, n))
    states: dict[tuple[int, ...], _Basis] = {}
    for i, (key, (_, _, row_weight)) in enumerate(zip(plan.keys, plan.tasks, strict=True)):
        if not key:
            out[i] = eye
            continue
        done = len(key)
        while done and key[:done] not in states:
            done -= 1
        basis = states[key[:done]].resume() if done else _Basis.empty(n)
        for pos in range(done, len(key)):
            start, stop = plan.blocks[key[pos]]
            basis.extend(J, start, stop, eps)
            states[key[: pos + 1]] = basis.snapshot()
        r = basis.r
        if r == 0:
            out[i] = eye
            continue
        B = basis.B[:r]
        if row_weight is None:
            np.subtract(eye, B.T.dot(B), out=out[i])
        else:
            weights = [row_weight[k] for k in basis.origin]
            np.subtract(eye, (B.T * weights).dot(B), out=out[i])
    return out


@dataclass(frozen=True)
class _Plan:
    """What :func:`generalized_projectors` does for given priorities and task dimensions.

    Attributes:
        keys: per task, the tasks whose rows enter Algorithm 1, in order (sorted stably by
            ``alpha[i, :]``, zero priorities dropped).
        blocks: per task ``j``, its row range ``(start, stop)`` in ``J``.
        chains: the rows of every longest order (an order that is no prefix of another), as
            an index into ``J`` (a slice if they are consecutive) and as a list.
        tasks: per task, ``(chain, n_rows, row_weight)``: the chain its order is a prefix of
            (-1 for an empty order), the number of rows of its order, and the priority of every
            row of ``J`` (None when every task of the order has priority 1).
    """

    keys: tuple[tuple[int, ...], ...]
    blocks: tuple[tuple[int, int], ...]
    chains: tuple[tuple[np.ndarray | slice, list[int]], ...]
    tasks: tuple[tuple[int, int, list[float] | None], ...]


@functools.lru_cache(maxsize=256)
def _plan(alpha_bytes: bytes, dims: tuple[int, ...]) -> _Plan:
    """The :class:`_Plan` of ``alpha`` (as bytes, for the cache) and the task dimensions."""
    nt = len(dims)
    priorities = np.frombuffer(alpha_bytes).reshape(nt, nt).tolist()
    offsets = [0]
    for d in dims:
        offsets.append(offsets[-1] + d)
    blocks = tuple((offsets[j], offsets[j + 1]) for j in range(nt))
    row_task = [j for j, d in enumerate(dims) for _ in range(d)]
    keys = []
    for p in priorities:
        ranked = sorted(range(nt), key=p.__getitem__, reverse=True)  # stable: ties keep task order
        keys.append(tuple(j for j in ranked if p[j] > 0.0 and dims[j] > 0))
    longest = [
        key
        for key in dict.fromkeys(keys)
        if key and not any(len(other) > len(key) and other[: len(key)] == key for other in keys)
    ]
    chains = []
    for key in longest:
        rows = [r for j in key for r in range(*blocks[j])]
        contiguous = rows == list(range(rows[0], rows[0] + len(rows)))
        chains.append((slice(rows[0], rows[0] + len(rows)) if contiguous else np.array(rows), rows))
    tasks = []
    for key, p in zip(keys, priorities, strict=True):
        if not key:
            tasks.append((-1, 0, None))
            continue
        chain = next(c for c, long in enumerate(longest) if long[: len(key)] == key)
        strict = all(p[j] == 1.0 for j in key)
        row_weight = None if strict else [p[t] for t in row_task]
        tasks.append((chain, sum(dims[j] for j in key), row_weight))
    return _Plan(tuple(keys), blocks, tuple(chains), tuple(tasks))
