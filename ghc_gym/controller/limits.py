"""Joint limits as constraint rows on the joint accelerations.

For a control period ``dt`` the next velocity ``v + dt qdd`` must stay within

* the velocity bounds ``[-v_max, v_max]``, and
* the braking-distance bounds ``[-sqrt(2 a (q - q_min)), sqrt(2 a (q_max - q))]``: the velocity
  from which the joint can still stop before its position limit with deceleration ``a``
  (a one-step position bound would demand accelerations of order ``(q_max - q) / dt^2``).

Both are combined into one interval per joint. The rows get one slack per joint (reported, with a
large penalty) so the QP stays feasible from any state, e.g. past a velocity bound; torque bounds
are hard.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = ["JointLimits", "VelocityBounds", "next_velocity_bounds"]


def _array(value: Sequence[float] | np.ndarray, n: int, name: str, positive: bool) -> np.ndarray:
    arr = np.array(value, dtype=float).reshape(-1)
    if arr.size == 1:
        arr = np.full(n, float(arr[0]))
    if arr.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have {n} entries, got shape {np.shape(value)}")
    if np.any(np.isnan(arr)):
        raise ValueError(f"{name} contains NaN")
    if positive and np.any(arr <= 0.0):
        raise ValueError(f"{name} must be positive, got {arr}")
    return arr


@dataclass(frozen=True)
class JointLimits:
    """Joint limits of an ``n``-joint robot.

    Attributes:
        q_min: ``(n,)`` lower position limits [rad].
        q_max: ``(n,)`` upper position limits [rad].
        v_max: ``(n,)`` velocity bounds, symmetric [rad/s].
        tau_max: ``(n,)`` torque bounds, symmetric [N m].
        braking_acceleration: ``(n,)`` deceleration assumed available near position limits
            [rad/s^2].
        position: enforce the position limits.
        velocity: enforce the velocity bounds.
        torque: enforce the torque bounds.
    """

    q_min: np.ndarray
    q_max: np.ndarray
    v_max: np.ndarray
    tau_max: np.ndarray
    braking_acceleration: np.ndarray = field(default_factory=lambda: np.array([10.0]))
    position: bool = True
    velocity: bool = True
    torque: bool = True

    def __post_init__(self) -> None:
        n = np.array(self.q_min, dtype=float).reshape(-1).size
        object.__setattr__(self, "q_min", _array(self.q_min, n, "q_min", False))
        object.__setattr__(self, "q_max", _array(self.q_max, n, "q_max", False))
        if np.any(self.q_max <= self.q_min):
            raise ValueError("q_max must exceed q_min for every joint")
        for name in ("v_max", "tau_max", "braking_acceleration"):
            object.__setattr__(self, name, _array(getattr(self, name), n, name, True))

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.q_min.size

    @functools.cached_property
    def _stacked(self) -> tuple[np.ndarray, np.ndarray]:
        """``(2 a, v_max)`` each repeated for the upper and the lower side (``(2n,)``)."""
        two_a = 2.0 * self.braking_acceleration
        return np.concatenate([two_a, two_a]), np.concatenate([self.v_max, self.v_max])

    def replace(self, **changes) -> JointLimits:
        """A copy with some fields changed (unknown names raise TypeError)."""
        values = {k: getattr(self, k) for k in self.__dataclass_fields__}
        unknown = set(changes) - set(values)
        if unknown:
            raise TypeError(f"unknown JointLimits fields {sorted(unknown)}; known: {sorted(values)}")
        values.update(changes)
        return JointLimits(**values)


@dataclass(frozen=True)
class VelocityBounds:
    """Bounds on the next joint velocity.

    Attributes:
        lower: ``(n,)`` [rad/s], ``<= 0``.
        upper: ``(n,)`` [rad/s], ``>= 0``.
        upper_is_position: ``(n,)`` True where the braking-distance bound is the tighter one.
        lower_is_position: ``(n,)`` likewise for the lower bound.
    """

    lower: np.ndarray
    upper: np.ndarray
    upper_is_position: np.ndarray
    lower_is_position: np.ndarray


def next_velocity_bounds(limits: JointLimits, q: np.ndarray, v: np.ndarray) -> VelocityBounds:
    """Combined velocity and braking-distance bounds on the next velocity.

    Returns infinite bounds for the parts that are disabled. Past a position limit the bound on
    the velocity towards it is zero.
    """
    n = limits.n
    if limits.position and limits.velocity:
        # Both sides at once, ``[upper; -lower]``: the same values as the general case below.
        two_a, v_max = limits._stacked
        room = np.empty(2 * n)
        np.subtract(limits.q_max, q, out=room[:n])
        np.subtract(q, limits.q_min, out=room[n:])
        np.maximum(room, 0.0, out=room)
        room *= two_a
        np.sqrt(room, out=room)  # the braking-distance bounds
        bound = np.minimum(v_max, room)
        is_position = room < v_max
        return VelocityBounds(
            lower=-bound[n:],
            upper=bound[:n],
            upper_is_position=is_position[:n],
            lower_is_position=is_position[n:],
        )
    inf = np.full(n, np.inf)
    upper_v = limits.v_max if limits.velocity else inf
    lower_v = -limits.v_max if limits.velocity else -inf
    if limits.position:
        a = limits.braking_acceleration
        upper_p = np.sqrt(2.0 * a * np.maximum(limits.q_max - q, 0.0))
        lower_p = -np.sqrt(2.0 * a * np.maximum(q - limits.q_min, 0.0))
    else:
        upper_p, lower_p = inf, -inf
    return VelocityBounds(
        lower=np.maximum(lower_v, lower_p),
        upper=np.minimum(upper_v, upper_p),
        upper_is_position=upper_p < upper_v,
        lower_is_position=lower_p > lower_v,
    )
