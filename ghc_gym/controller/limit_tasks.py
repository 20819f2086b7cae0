"""A task on the distance to the joint position limits.

The QP's braking-distance rows keep a joint within its range whenever braking is possible; they
act only at the limit. :class:`JointLimitTask` asks for a margin: ranked in a hierarchy like any
task, it lets an agent decide how much the other tasks may crowd a joint towards its limits.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ghc_gym.controller.limits import JointLimits
from ghc_gym.controller.model import RobotState
from ghc_gym.controller.tasks import STATIC_GAINS, Task, TaskTerms, _engine_module, _gain

__all__ = ["JointLimitTask"]


class JointLimitTask(Task):
    """Keep every joint at least ``margin`` from its position limits: one row per joint.

    A joint closer than ``margin`` to a limit has the row ``e_j^T`` (``J = I`` there), the error
    ``e_j = max(q_min + margin - q_j, 0) - max(q_j - q_max + margin, 0)`` [rad] and the desired
    acceleration ``kp e_j - kd v_j``; the other joints' rows are zero, so the task does not act
    on them (Algorithm 1 leaves zero rows out of the projectors). Its error is zero when every
    joint is inside its range by at least the margin.

    Args:
        name: task name.
        limits: the joint limits (their ``q_min`` and ``q_max``).
        margin: the distance to keep from each limit [rad], less than half of every joint's range.
        kp: stiffness gain [s^-2].
        kd: damping gain [s^-1].

    Raises:
        TypeError: ``limits`` is not a :class:`~ghc_gym.controller.limits.JointLimits`.
        ValueError: the margin is not positive or leaves a joint no room.
    """

    error_unit = "rad"

    def __init__(
        self,
        name: str,
        limits: JointLimits,
        margin: float = 0.1,
        kp: float = STATIC_GAINS[0],
        kd: float = STATIC_GAINS[1],
    ) -> None:
        if not isinstance(limits, JointLimits):
            raise TypeError(f"limits must be a JointLimits, got {type(limits).__name__}")
        super().__init__(name, limits.n)
        margin = float(margin)
        room = float(np.min(limits.q_max - limits.q_min)) / 2.0
        if not (np.isfinite(margin) and 0.0 < margin < room):
            raise ValueError(
                f"margin must be in (0, {room:.4g}) rad (half the narrowest range), got {margin!r}"
            )
        self.margin = margin
        self.lower = limits.q_min + margin
        self.upper = limits.q_max - margin
        self.kp = _gain(kp, "kp")
        self.kd = _gain(kd, "kd")
        self._drift = np.zeros(limits.n)

    def compiled_law(self, frames: Sequence[str]) -> Any:
        """See :meth:`Task.compiled_law` (``JointLimitLaw`` in ``cpp/task_laws.hpp``)."""
        law = _engine_module().JointLimitLaw()
        law.lower, law.upper, law.kp, law.kd = self.lower, self.upper, self.kp, self.kd
        return law

    def terms(self, state: RobotState, dt: float) -> TaskTerms:
        """See :meth:`Task.terms`."""
        q, v = state.q, state.v
        if q.size != self.dim:
            raise ValueError(f"joint-limit task {self.name!r} has {self.dim} joints, robot has {q.size}")
        err = np.maximum(self.lower - q, 0.0) - np.maximum(q - self.upper, 0.0)
        near = (err != 0.0).astype(float)
        return TaskTerms(np.diag(near), self._drift, near * (self.kp * err - self.kd * v), err)
