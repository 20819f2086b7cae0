"""What happens when a tick fails: the safe torque, MuJoCo's instabilities, unsafe states, the penalty.

An episode ends before its time limit on a failure, truncated
(``truncated=True``): more than ``max_fallback_ticks`` consecutive QP failures, an unstable
simulation (MuJoCo's ``mjWARN_BADQACC``/``BADQVEL``/``BADQPOS`` counters, read after every
tick: MuJoCo then resets its data inside ``mj_step``; the state before that tick is put back
and returned) or a non-finite state; and terminated (``terminated=True``) on an unsafe joint
state or an env's own condition. Either way ``info["termination_reason"]`` says why and the
step's reward is ``GHCEnv.failure_penalty``, the lowest reward of one step times the episode's
step limit (``GHCEnv.episode_limit``: the limit of the ``gymnasium.make`` time limit in force,
``max_episode_steps`` included): ending early never pays more than carrying on to the limit.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from ghc_gym.controller import Controller, QPSolveError

if TYPE_CHECKING:
    from ghc_gym.envs.simulation import Simulation

__all__ = [
    "MAX_FALLBACK_TICKS",
    "SAFE_DAMPING",
    "UNSAFE_POSITION_MARGIN",
    "UNSAFE_VELOCITY_FACTOR",
    "UNSTABLE_WARNINGS",
    "FailureMonitor",
    "StepRecord",
    "controlled_torque",
]

#: Joint damping of the safe torque applied when a QP fails, as a multiple of diag(M) [1/s].
SAFE_DAMPING = 10.0
#: An episode terminates when a joint exceeds its position limit by this much [rad] ...
UNSAFE_POSITION_MARGIN = 0.05
#: ... or its velocity bound by this factor.
UNSAFE_VELOCITY_FACTOR = 2.0
#: Default of ``max_fallback_ticks``: consecutive QP failures (safe torque) before the episode ends.
MAX_FALLBACK_TICKS = 50
#: MuJoCo warnings that mean an unstable simulation (MuJoCo then resets its data inside mj_step).
UNSTABLE_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
)
#: Their counters are consecutive in ``MjData.warning`` (read as one slice every tick).
_UNSTABLE_SLICE = slice(int(UNSTABLE_WARNINGS[0]), int(UNSTABLE_WARNINGS[-1]) + 1)


class FailureMonitor:
    """The failure rules of an env (see :class:`~ghc_gym.envs.base.GHCEnv`): safe torque, checked steps.

    Args:
        sim: the env's simulation.
        mass_matrix: function of ``(q, v)`` returning the controller model's mass matrix.
        max_fallback_ticks: consecutive QP failures tolerated before the episode ends.
    """

    def __init__(
        self,
        sim: Simulation,
        mass_matrix: Callable[[np.ndarray, np.ndarray], np.ndarray],
        max_fallback_ticks: int,
    ) -> None:
        self.sim = sim
        self._mass_matrix = mass_matrix
        self.max_fallback_ticks = max_fallback_ticks
        #: Consecutive control ticks on the safe torque.
        self.fallback_run = 0
        self._pre_step = (np.empty(sim.model.nq), np.empty(sim.model.nv))

    def safe_torque(self) -> np.ndarray:
        """Gravity and Coriolis compensation with joint damping, saturated (QP failure fallback)."""
        diag_m = np.diag(self._mass_matrix(self.sim.q, self.sim.v))
        tau = self.sim.bias - SAFE_DAMPING * diag_m * self.sim.v
        tau = np.nan_to_num(tau, nan=0.0, posinf=0.0, neginf=0.0)
        return np.clip(tau, -self.sim.limits.tau_max, self.sim.limits.tau_max)

    def qp_failed(self) -> str:
        """Count a failed QP; return why the episode ends ("" while the fallback is tolerated)."""
        self.fallback_run += 1
        if self.fallback_run > self.max_fallback_ticks:
            return (
                f"QP failed on {self.fallback_run} consecutive control ticks "
                f"(max_fallback_ticks={self.max_fallback_ticks})"
            )
        return ""

    def checked_step(self, tau: np.ndarray) -> str:
        """Step MuJoCo once; on an unstable simulation restore the state before it and say why.

        MuJoCo resets its data inside ``mj_step`` when accelerations, velocities or positions blow
        up (and counts a warning); a non-finite state may also slip through. Either way the state
        before the step is put back (the episode ends there, never from a reset state).

        Returns:
            ``""``, or the failure's description.
        """
        data = self.sim.data
        qpos, qvel = self._pre_step
        np.copyto(qpos, data.qpos)
        np.copyto(qvel, data.qvel)
        time = data.time
        counts = data.warning.number  # a view of MuJoCo's counters: read before and after
        before = counts[_UNSTABLE_SLICE].tolist()
        self.sim.step(tau)
        failure = ""
        after = counts[_UNSTABLE_SLICE].tolist()
        if after != before:
            grown = [w for w, a, b in zip(UNSTABLE_WARNINGS, after, before, strict=True) if a > b]
            names = ", ".join(w.name for w in grown)
            failure = f"unstable simulation: MuJoCo reported {names} and reset its data"
        elif not math.isfinite(data.qvel.dot(data.qvel)):
            # The velocities suffice: the positions integrate them (q += dt v) from finite values.
            failure = "non-finite state"
        if failure:
            data.qpos[:], data.qvel[:], data.time = qpos, qvel, time
            self.sim.forward()  # MuJoCo's warning counters keep the record
        return failure

    def unsafe(self) -> tuple[bool, str]:
        """Whether the joint state is unsafe (far past a limit, or not finite), and why."""
        q, v = self.sim.q, self.sim.v
        lim = self.sim.limits
        # One reduction per check (this runs every tick); numpy's max propagates NaN.
        over_q = max(float((q - lim.q_max).max()), float((lim.q_min - q).max()))
        over_v = float((np.abs(v) - UNSAFE_VELOCITY_FACTOR * lim.v_max).max())
        if not (np.isfinite(over_q) and np.isfinite(over_v)):
            return True, "non-finite state"
        if over_q > UNSAFE_POSITION_MARGIN:
            return True, "joint position limit exceeded"
        if over_v > 0.0:
            return True, "joint velocity far beyond its bound"
        return False, ""


@dataclass
class StepRecord:
    """What the control ticks of one env step report in ``info``."""

    solve_time: float = 0.0
    controller_time: float = 0.0
    fallback_ticks: int = 0
    active: set[str] = field(default_factory=set)
    slack_max: float = 0.0
    status: str = "optimal"
    tau_ratio: float = 0.0


def controlled_torque(
    controller: Controller,
    failures: FailureMonitor,
    q: np.ndarray,
    v: np.ndarray,
    alpha: np.ndarray,
    contact: tuple[np.ndarray, np.ndarray] | None,
    record: StepRecord,
    strict: bool,
) -> tuple[np.ndarray | None, str]:
    """The controller's torque of one tick, the safe torque when its QP fails, or why the episode ends.

    Returns:
        ``(tau, "")``, or ``(None, reason)`` when the failures went past ``max_fallback_ticks``.

    Raises:
        QPSolveError: the QP failed and ``strict`` is set (the message says when).
    """
    try:
        out = controller.compute(q, v, alpha, *(contact if contact is not None else (None, None)))
    except QPSolveError as exc:
        if strict:
            raise QPSolveError(
                f"{exc} (at t = {failures.sim.time:.6g} s; strict=True raises at the first QP failure)",
                exc.problem,
                exc.solution,
                exc.solver,
                exc.level,
            ) from exc
        record.status = f"failed: {exc}"
        failure = failures.qp_failed()
        if failure:
            return None, failure
        record.fallback_ticks += 1
        return failures.safe_torque(), ""
    d = out.diagnostics
    if d.status != "optimal" and not record.status.startswith("failed"):
        record.status = d.status
    record.solve_time += d.solve_time
    record.controller_time += d.compute_time
    record.active.update(d.active_limits)
    record.slack_max = max(record.slack_max, *d.slack.tolist())
    failures.fallback_run = 0
    return out.tau, ""
