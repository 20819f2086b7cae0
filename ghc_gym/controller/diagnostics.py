"""What a control tick returns: the torques and the diagnostics of how they were found."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ControlDiagnostics", "ControlOutput"]


@dataclass
class ControlDiagnostics:
    """What happened in one control tick.

    Attributes:
        controller: controller name (``"ghc"``, ``"hqp"``, ``"weighted"``).
        solver: qpsolvers backend.
        status: ``"optimal"``, or ``"optimal (k QP retried)"`` when ``retries`` > 0; failures
            raise :class:`~ghc_gym.controller.errors.QPSolveError`.
        n_qp: number of QPs solved (HQP: one per priority level).
        solve_time: time spent in the solver [s].
        compute_time: time of the whole tick [s].
        phase_times: seconds spent per phase: dynamics, tasks, projectors, assembly, solve
            (the solver calls and the recovery of the variables from their solution).
        qdd: ``(n,)`` joint accelerations [rad/s^2].
        qdd_task: ``(nt, n)``: GHC: the intermediate accelerations ``qdd'_i``; HQP: the solution
            of the level that holds task ``i`` (NaN for deleted tasks); weighted: ``qdd`` per row.
        task_errors: ``(nt,)`` norms of the task errors ``x* - x``.
        acceleration_errors: ``(nt,)`` norms of ``J_i qdd + Jdot_i v - xdd_i^d``.
        slack: ``(n,)`` excess of the next velocity over its bound [rad/s], zero when the limits
            hold.
        active_limits: names of the bounds active at the solution, e.g. ``"tau_max[joint2]"``,
            ``"v_max[joint1]"``, ``"q_min[joint4]"`` (braking-distance row).
        projectors: ``(nt, n, n)`` generalized projectors (GHC only, else None).
        levels: priority levels used (HQP only, else None).
        weights: ``(nt,)`` task weights (weighted QP only, else None).
        engine: the engine that computed the tick, ``"compiled"`` or ``"reference"``.
        solver_iterations: iterations of the compiled engine's active-set solver (constraints
            added and dropped), None on the reference engine.
        retries: QPs of the tick that the reference engine's backend solved only at its second
            attempt (:data:`~ghc_gym.controller.qp.SOLVER_RETRY`); 0 on the compiled engine.
    """

    controller: str
    solver: str
    status: str
    n_qp: int
    solve_time: float
    compute_time: float
    phase_times: dict[str, float]
    qdd: np.ndarray
    qdd_task: np.ndarray
    task_errors: np.ndarray
    acceleration_errors: np.ndarray
    slack: np.ndarray
    active_limits: tuple[str, ...]
    projectors: np.ndarray | None = None
    levels: list[list[int]] | None = None
    weights: np.ndarray | None = None
    engine: str = "reference"
    solver_iterations: int | None = None
    retries: int = 0


@dataclass
class ControlOutput:
    """Torques and diagnostics of one tick.

    Attributes:
        tau: ``(n,)`` joint torques [N m], finite and within the torque bounds.
        diagnostics: see :class:`ControlDiagnostics`.
    """

    tau: np.ndarray
    diagnostics: ControlDiagnostics
