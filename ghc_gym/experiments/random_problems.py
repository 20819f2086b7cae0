"""Closed-loop random problems: per-tick controller time of GHC, HQP and the weighted QP.

These are the random problems of the paper's section 7 (Fig. 12): a posture task plus a number of
3-D Cartesian position tasks with random goals, in a strict hierarchy ``1>2>...>k`` (task order, the
posture task last), for

* the KUKA LWR 4+ (7 DoF, from ``ghc_gym.robots``, ``"paper"`` or ``"real"`` preset) with 0 to 4
  Cartesian tasks (frames :data:`KUKA_FRAMES`), and
* the fixed-base iCub (32 DoF, the URDF of example-robot-data) with 0 to 6 Cartesian tasks (frames
  :data:`ICUB_FRAMES`).

Each configuration (robot, controller, solver, limits, number of Cartesian tasks) runs its own
closed loop, simulated with Pinocchio only: the robot is integrated with its own forward dynamics
(``pinocchio.aba``, semi-implicit Euler at :data:`DT` = 1 ms) under the torques the controller
returns, so the timed states are those a controller meets in operation. It starts from a bent
posture (KUKA: the robot's ``home``; iCub: the middle of the joint ranges); every ``hold`` ticks new
targets are drawn by :func:`target_schedule` (the same sequence for every controller and solver of a
robot, task count and seed). The limits are either ``"all"`` (torque, velocity and braking-distance
rows) or ``"eom"`` (only the equation of motion, as in the paper's Fig. 12). :func:`run_config`
returns the statistics of ``diagnostics.compute_time`` and of its phases; :data:`PAPER` holds the
paper's C++ numbers to compare with (GHC, 5 tasks, ``"eom"``).

Timing: take timings with ``OPENBLAS_NUM_THREADS=1`` (and ``OMP_NUM_THREADS=1``) in the environment,
set before numpy is first imported. The controller's matrices are a few dozen rows, where OpenBLAS's
threads only add synchronisation (on the 32-DoF iCub two threads made a GHC tick about 4 times slower
on a 2-core machine). This module does not set them: that is the caller's (script's) business.

Example:
    >>> from ghc_gym.experiments.random_problems import run_config
    >>> from ghc_gym.robots import kuka
    >>> r = run_config(kuka("paper"), "ghc", "piqp", "eom", 2, ticks=50, warmup=5, hold=25, seed=0)
    >>> r["mean_ms"]  # doctest: +SKIP
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from ghc_gym.controller import (
    FramePositionTask,
    PostureTask,
    QPSolveError,
    RobotState,
    Task,
    TaskTerms,
    make_controller,
    parse_hierarchy,
)
from ghc_gym.robots import ModelRobot

__all__ = [
    "DT",
    "FALLBACK_DAMPING",
    "LIMIT_CASES",
    "MAX_SPEED",
    "PAPER",
    "PHASES",
    "PROGRESS_EVERY",
    "PlainPositionTask",
    "run_config",
    "target_schedule",
]

#: Control period and integration step [s].
DT = 0.001
#: Limit cases: ``"all"`` (torque, velocity and braking-distance rows), ``"eom"`` (equation of motion only).
LIMIT_CASES = ("all", "eom")
#: Joint-space damping applied on a failed tick [1/s].
FALLBACK_DAMPING = 10.0
#: A joint faster than this [rad/s] means the loop diverged (the state is then reset).
MAX_SPEED = 50.0
#: Phases of ``diagnostics.phase_times`` reported (plus ``"rest"``, compute time minus the phases).
PHASES = ("dynamics", "tasks", "projectors", "assembly", "solve")
#: Ticks between two calls of the progress callback of :func:`run_config`.
PROGRESS_EVERY = 100
#: Section 7 / Fig. 12 of the paper: GHC, constraint (13b) only, a posture task plus 3-D Cartesian
#: tasks with random goals, mean time per iteration, C++ on a standard Linux PC.
PAPER: dict[str, Any] = {
    "source": "Liu, Tan, Padois, Generalized hierarchical control, section 7 and Fig. 12",
    "implementation": "C++ on a standard Linux PC",
    "statistic": "mean per iteration",
    "kuka": {"n_tasks": 5, "mean_ms": 2.7},
    "icub": {"n_tasks": 5, "mean_ms": 88.0},
}


# ---------------------------------------------------------------------------------------- targets
def target_schedule(
    robot: ModelRobot, n_cart: int, n_segments: int, seed: int
) -> list[tuple[list[np.ndarray], np.ndarray]]:
    """Per segment: the Cartesian targets (one per frame) and the posture target.

    The Cartesian targets are the frame positions at a posture within ``cartesian_range`` rad per
    joint of the start posture (a few cm away, jointly reachable); the posture target is drawn
    uniformly within the joint ranges less a 5 % margin (up to a few rad away), so that the joints
    the Cartesian tasks leave free reach their velocity bounds and come near their position limits.

    Args:
        robot: the robot.
        n_cart: number of Cartesian tasks (the first ``n_cart`` frames of ``robot.frames``).
        n_segments: number of target sets.
        seed: seed of the random generator.

    Returns:
        ``n_segments`` pairs ``(cartesian, posture)``: ``n_cart`` ``(3,)`` positions [m] and a ``(n,)``
        posture [rad].
    """
    rng = np.random.default_rng(seed)
    model = robot.pin_model
    data = model.createData()
    lo, hi = robot.limits.q_min, robot.limits.q_max
    margin = 0.05 * (hi - lo)
    ids = [model.getFrameId(name) for name in robot.frames[:n_cart]]
    schedule = []
    for _ in range(n_segments):
        offset = rng.uniform(-robot.cartesian_range, robot.cartesian_range, robot.q0.size)
        pin.framesForwardKinematics(model, data, np.clip(robot.q0 + offset, lo, hi))
        cartesian = [data.oMf[i].translation.copy() for i in ids]
        schedule.append((cartesian, rng.uniform(lo + margin, hi - margin)))
    return schedule


# ---------------------------------------------------------------------------------------- closed loop
class PlainPositionTask(Task):
    """A user's own position task: :class:`FramePositionTask`'s law as a plain ``Task`` subclass.

    The compiled engine has no law for it: it runs in Python on the engine's kinematics.
    """

    def __init__(self, name: str, frame: str, target: np.ndarray, kp: float = 30.0, kd: float = 20.0) -> None:
        super().__init__(name, 3)
        self.frame, self.kp, self.kd = frame, kp, kd
        self.set_target(target)

    def set_target(self, target: np.ndarray) -> None:
        """Set the target position [m]."""
        self.target = np.asarray(target, dtype=float)

    def terms(self, state: RobotState, dt: float) -> TaskTerms:
        """Jacobian, drift, desired acceleration and error of the frame's position."""
        f = state.frame(self.frame)
        err = self.target - f.position
        return TaskTerms(f.jacobian[:3], f.jdot_v[:3], self.kp * err - self.kd * f.velocity[:3], err)


def run_config(
    robot: ModelRobot,
    controller: str,
    solver: str,
    limit_case: str,
    n_cart: int,
    ticks: int,
    warmup: int,
    hold: int,
    seed: int,
    progress: Callable[[int], None] | None = None,
    engine: str = "auto",
    custom_tasks: int = 0,
) -> dict[str, Any]:
    """Closed loop of ``warmup + ticks`` ticks; returns the statistics of the timed ticks.

    A tick whose ``compute`` raises ``QPSolveError`` or ``ValueError`` (e.g. a non-finite torque) is
    a failure: it applies gravity and Coriolis compensation with a joint-space damping
    (:data:`FALLBACK_DAMPING`) and is not timed. A state that turns non-finite or faster than
    :data:`MAX_SPEED` is reset to the start posture (a divergence reset).

    Args:
        robot: the robot (:func:`ghc_gym.robots.kuka`, :func:`ghc_gym.robots.icub`).
        controller: controller name (``"ghc"``, ``"hqp"``, ``"weighted"``).
        solver: QP solver name (``"piqp"``, ``"daqp"``, ...).
        limit_case: ``"all"`` (torque, velocity and braking-distance rows) or ``"eom"`` (equation of
            motion only).
        n_cart: number of Cartesian position tasks, before the posture task.
        ticks: number of timed ticks.
        warmup: number of untimed ticks at the start.
        hold: ticks between target changes.
        seed: seed of the target schedule.
        progress: called with the number of ticks done since its last call, every
            :data:`PROGRESS_EVERY` ticks and with the remainder at the end (e.g. ``tqdm.update``).
        engine: the controller's engine (``"auto"``, ``"compiled"``, ``"reference"``).
        custom_tasks: how many of the Cartesian tasks (the last ones) are :class:`PlainPositionTask`,
            a user's copy of the position law written as a plain ``Task`` (no compiled law).

    Returns:
        JSON-serialisable statistics: the settings, failures, divergence resets, wall time, target
        distances, and, when some tick was timed, ``median_ms``, ``p10_ms``, ``p90_ms``, ``p99_ms``,
        ``mean_ms``, ``std_ms``, ``min_ms``, ``max_ms``, ``solver_time_median_ms``, ``active_limit_share``,
        ``active_limit_ticks_by_kind`` and ``phase_median_ms`` (the :data:`PHASES` and ``"rest"``).

    Raises:
        ValueError: ``limit_case`` is not one of :data:`LIMIT_CASES`.
    """
    if limit_case not in LIMIT_CASES:
        raise ValueError(f"unknown limit case {limit_case!r}; choose from {LIMIT_CASES}")
    model = robot.robot_model(n_cart)
    sim_model = robot.pin_model
    sim_data = sim_model.createData()
    n = sim_model.nv
    total = warmup + ticks
    schedule = target_schedule(robot, n_cart, -(-total // hold), seed)
    kinds = [FramePositionTask] * (n_cart - custom_tasks) + [PlainPositionTask] * custom_tasks
    frames = robot.frames[:n_cart]
    tasks = [kind(f, f, schedule[0][0][i]) for i, (f, kind) in enumerate(zip(frames, kinds, strict=True))]
    tasks.append(PostureTask("posture", schedule[0][1]))
    limits = robot.limits if limit_case == "all" else None
    ctrl = make_controller(controller, model, tasks, limits, dt=DT, solver=solver, engine=engine)
    nt = len(tasks)
    alpha = parse_hierarchy(">".join(str(i + 1) for i in range(nt)), nt)
    q = robot.q0.copy()
    v = np.zeros(n)
    compute = np.full(ticks, np.nan)
    solver_time = np.full(ticks, np.nan)
    phases: dict[str, np.ndarray] = {}
    active = np.zeros(ticks, dtype=bool)
    kinds: dict[str, int] = {}  # active bounds by kind (tau_max, v_min, q_max, ...), in ticks
    failures: list[dict[str, Any]] = []
    resets: list[int] = []  # ticks at which the state diverged and was reset
    v_bound = robot.limits.v_max
    peak_speed = 0.0  # max over ticks of |v| / v_max (the robot's bounds, also in the eom case)
    wall = time.perf_counter()
    for t in range(total):
        if t % hold == 0 and t:
            cartesian, posture = schedule[t // hold]
            for task, target in zip(tasks[:-1], cartesian, strict=True):
                task.set_target(target)
            tasks[-1].set_target(posture)
        try:
            out = ctrl.compute(q, v, alpha)
        except (QPSolveError, ValueError) as exc:
            # QPSolveError: the solver failed; ValueError: the controller rejected its own result
            # (e.g. "non-finite torque computed"). Either way the tick is a failure, not timed.
            if t >= warmup:
                failures.append({"tick": t, "type": type(exc).__name__, "message": str(exc)[:200]})
            # Fallback: gravity and Coriolis compensation with a joint-space damping of the
            # accelerations, tau = M (-FALLBACK_DAMPING v) + h (stable at dt = 1 ms whatever the
            # inertia, unlike a plain torque damping on light distal joints).
            tau = pin.rnea(sim_model, sim_data, q, v, -FALLBACK_DAMPING * v)
            if limits is not None:
                tau = np.clip(tau, -limits.tau_max, limits.tau_max)
        else:
            tau = out.tau
            if t >= warmup:
                i = t - warmup
                d = out.diagnostics
                compute[i] = d.compute_time
                solver_time[i] = d.solve_time
                for key, value in d.phase_times.items():
                    phases.setdefault(key, np.full(ticks, np.nan))[i] = value
                active[i] = bool(d.active_limits)
                for kind in {name.split("[")[0] for name in d.active_limits}:
                    kinds[kind] = kinds.get(kind, 0) + 1
        qdd = pin.aba(sim_model, sim_data, q, v, tau)
        v = v + DT * qdd
        q = q + DT * v
        peak_speed = max(peak_speed, float(np.max(np.abs(v) / v_bound)))
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))) or np.max(np.abs(v)) > MAX_SPEED:
            # Diverged (e.g. a solver returning garbage): count it and restart from the start posture.
            resets.append(t)
            q = robot.q0.copy()
            v = np.zeros(n)
        if progress is not None and (t + 1) % PROGRESS_EVERY == 0:
            progress(PROGRESS_EVERY)
    if progress is not None and total % PROGRESS_EVERY:
        progress(total % PROGRESS_EVERY)
    wall = time.perf_counter() - wall
    # Distances of the Cartesian targets from the frames at the start posture, over the segments used.
    pin.framesForwardKinematics(sim_model, sim_data, robot.q0)
    start = [sim_data.oMf[sim_model.getFrameId(f)].translation for f in robot.frames[:n_cart]]
    distances = [np.linalg.norm(c - p) for cart, _ in schedule for c, p in zip(cart, start, strict=True)]
    ok = np.isfinite(compute)
    c = compute[ok]
    result: dict[str, Any] = {
        "robot": robot.name,
        "controller": controller,
        "custom_tasks": custom_tasks,
        "engine": ctrl.engine,
        "solver": ctrl.solver,
        "limits": limit_case,
        "n_cartesian": n_cart,
        "n_tasks": nt,
        "frames": list(robot.frames[:n_cart]),
        "hierarchy": ">".join(str(i + 1) for i in range(nt)),
        "ticks": ticks,
        "warmup_ticks": warmup,
        "timed_ticks": int(ok.sum()),
        "failures": len(failures),
        "failure_types": {k: sum(f["type"] == k for f in failures) for k in {f["type"] for f in failures}},
        "divergence_resets": resets,
        "failure_examples": failures[:3],
        "wall_time_s": wall,
        "target_changes": len(schedule) - 1,
        "cartesian_target_distance_m": (
            {"mean": float(np.mean(distances)), "min": float(min(distances)), "max": float(max(distances))}
            if distances
            else None
        ),
        "max_speed_over_bound": peak_speed,
    }
    if c.size:
        ms = c * 1e3
        result.update(
            median_ms=float(np.median(ms)),
            p10_ms=float(np.percentile(ms, 10)),
            p90_ms=float(np.percentile(ms, 90)),
            p99_ms=float(np.percentile(ms, 99)),
            mean_ms=float(ms.mean()),
            std_ms=float(ms.std(ddof=1)) if ms.size > 1 else 0.0,
            min_ms=float(ms.min()),
            max_ms=float(ms.max()),
            solver_time_median_ms=float(np.median(solver_time[ok]) * 1e3),
            active_limit_share=float(active[ok].mean()),
            active_limit_ticks_by_kind=kinds,
        )
        phase_sum = np.zeros(int(ok.sum()))
        medians = {}
        for key, values in phases.items():
            medians[key] = float(np.nanmedian(values[ok]) * 1e3)
            phase_sum += np.nan_to_num(values[ok])
        for key in PHASES:
            medians.setdefault(key, 0.0)
        medians["rest"] = float(np.median(c - phase_sum) * 1e3)
        result["phase_median_ms"] = medians
    return result
