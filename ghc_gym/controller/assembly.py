"""The reference engine's QP assembly: one cost, one constraint block per limit.

Every controller solves for acceleration variables ``u`` with ``qdd = offset + S u`` (GHC: the
per-task ``qdd'_i`` and ``S = [P_1 ... P_nt]``; the baselines: ``qdd`` itself or a null-space
parametrisation) and, with limits, one slack ``s_j`` per joint [rad/s^2] on the velocity rows.
The torque is eliminated through the equation of motion, ``tau = M qdd + h - J_c^T w``, so the
torque bounds are linear rows on ``u``.

The decision vector is ``x = [u; s]``. The cost (see :func:`objective`) is
``u^T H u + 2 g^T u + slack_weight sum(s) + sum(s^2)``; each limit is a
:class:`Constraint` ``G x <= h`` (:func:`torque_constraint`, :func:`velocity_constraint`,
:func:`slack_constraint`), and :func:`quadratic_program` stacks them into one
:class:`~ghc_gym.controller.qp.QuadraticProblem`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ghc_gym.controller.limits import VelocityBounds
from ghc_gym.controller.qp import QuadraticProblem

__all__ = [
    "Constraint",
    "Objective",
    "objective",
    "quadratic_program",
    "slack_constraint",
    "torque_constraint",
    "velocity_constraint",
]


class Objective(NamedTuple):
    """The cost ``u^T H u + 2 g^T u`` on the acceleration variables.

    Attributes:
        H: ``(k, k)`` symmetric positive definite.
        g: ``(k,)``.
    """

    H: np.ndarray
    g: np.ndarray


class Constraint(NamedTuple):
    """Rows ``G x <= h`` on ``x = [u; s]``.

    Attributes:
        G: ``(p, k + ns)``.
        h: ``(p,)``.
    """

    G: np.ndarray
    h: np.ndarray


def objective(
    S: np.ndarray,
    cost_blocks: Sequence[tuple[np.ndarray, np.ndarray, float]],
    mass_matrix: np.ndarray,
    v: np.ndarray,
    regularization: float,
    torque_regularization: float,
    damping: float,
    offset: np.ndarray | None = None,
) -> Objective:
    """The tasks' least squares and the regularization (:mod:`ghc_gym.controller.base`).

    ``sum weight ||R u - y||^2`` over ``cost_blocks``, plus ``w_r sum_b ||u_b + d v||^2`` over the
    ``n``-blocks ``u_b`` of ``u`` (GHC's ``qdd'_i``; with an ``offset``: ``w_r ||qdd + d v||^2``)
    and ``w_tau ||M qdd||^2 = w_tau ||tau - tau_0||^2``.

    Args:
        S: ``(n, k)`` map from ``u`` to ``qdd``.
        cost_blocks: ``(R, y, weight)`` with ``R`` of shape ``(m, k)``.
        mass_matrix: ``(n, n)`` ``M(q)``.
        v: ``(n,)`` joint velocities [rad/s].
        regularization: ``w_r``.
        torque_regularization: ``w_tau``.
        damping: ``d`` [1/s].
        offset: ``(n,)`` fixed part of ``qdd`` (HQP's higher levels), or None.
    """
    n, k = S.shape
    H = np.zeros((k, k))
    g = np.zeros(k)
    for R, y, weight in cost_blocks:
        H += weight * R.T @ R
        g -= weight * R.T @ y
    if offset is None:
        H += regularization * np.eye(k)
        g += regularization * damping * np.tile(v, k // n)
        qdd0 = np.zeros(n)
    else:
        H += regularization * S.T @ S
        g += regularization * S.T @ (offset + damping * v)
        qdd0 = offset
    MS = mass_matrix @ S
    H += torque_regularization * MS.T @ MS
    g += torque_regularization * MS.T @ (mass_matrix @ qdd0)
    return Objective(H, g)


def torque_constraint(
    MS: np.ndarray, tau_offset: np.ndarray, tau_max: np.ndarray, ns: int, margin: float = 0.0
) -> Constraint:
    """``-tau_max <= M S u + tau_offset <= tau_max`` (the torque bounds [N m]).

    Args:
        MS: ``(n, k)`` ``M S``.
        tau_offset: ``(n,)`` the torque at ``u = 0``: ``M offset + h - J_c^T w``.
        tau_max: ``(n,)`` bounds.
        ns: number of slack columns (0 or ``n``; the torque rows do not use them).
        margin: added to the right-hand sides (HQP's cascade).
    """
    n, k = MS.shape
    zero = np.zeros((n, ns))
    G = np.block([[MS, zero], [-MS, zero]])
    h = np.concatenate([tau_max - tau_offset, tau_max + tau_offset]) + margin
    return Constraint(G, h)


def velocity_constraint(
    S: np.ndarray,
    offset: np.ndarray,
    v: np.ndarray,
    bounds: VelocityBounds,
    dt: float,
    ns: int,
    fixed_slack: np.ndarray | None = None,
    margin: float = 0.0,
) -> Constraint:
    """``lower <= v + dt (offset + S u - s) `` and ``v + dt (offset + S u - s) <= upper`` per joint.

    In acceleration units: ``S_j u - s_j <= (upper_j - v_j) / dt - offset_j`` and
    ``-S_j u - s_j <= (v_j - lower_j) / dt + offset_j``, for the finite bounds only.

    Args:
        S: ``(n, k)`` map from ``u`` to ``qdd``.
        offset: ``(n,)`` fixed part of ``qdd``.
        v: ``(n,)`` joint velocities [rad/s].
        bounds: bounds on the next velocity (:func:`~ghc_gym.controller.limits.next_velocity_bounds`).
        dt: control period [s].
        ns: number of slack columns: ``n`` (one per joint) or 0 (none; then ``fixed_slack``).
        fixed_slack: ``(n,)`` slacks [rad/s^2] decided by an earlier QP (HQP's lower levels).
        margin: added to the right-hand sides.
    """
    n, k = S.shape
    up = np.isfinite(bounds.upper)
    lo = np.isfinite(bounds.lower)
    extra = np.zeros(n) if fixed_slack is None else fixed_slack
    slack_columns = -np.eye(n) if ns else np.zeros((n, 0))
    G = np.block([[S[up], slack_columns[up]], [-S[lo], slack_columns[lo]]])
    h_up = (bounds.upper - v) / dt - offset + extra
    h_lo = (v - bounds.lower) / dt + offset + extra
    return Constraint(G, np.concatenate([h_up[up], h_lo[lo]]) + margin)


def slack_constraint(k: int, ns: int) -> Constraint:
    """``s >= 0``: ``-s <= 0``."""
    return Constraint(np.hstack([np.zeros((ns, k)), -np.eye(ns)]), np.zeros(ns))


def quadratic_program(
    cost: Objective, constraints: Sequence[Constraint], ns: int, slack_weight: float
) -> QuadraticProblem:
    """The QP over ``x = [u; s]``: ``1/2 x^T P x + q^T x`` with ``G x <= h``.

    ``P = 2 blockdiag(H, I)`` and ``q = [2 g; slack_weight]``: the cost of :class:`Objective`
    plus ``slack_weight sum(s) + sum(s^2)`` (an exact L1 penalty: the slacks are zero whenever
    the limits can be met).
    """
    k = cost.H.shape[0]
    P = np.zeros((k + ns, k + ns))
    P[:k, :k] = 2.0 * cost.H
    P[k:, k:] = 2.0 * np.eye(ns)
    q = np.concatenate([2.0 * cost.g, np.full(ns, slack_weight)])
    blocks = [c for c in constraints if c.G.shape[0]]
    if not blocks:
        return QuadraticProblem(P=P, q=q)
    G = np.vstack([c.G for c in blocks])
    return QuadraticProblem(P=P, q=q, G=G, h=np.concatenate([c.h for c in blocks]))
