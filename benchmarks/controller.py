"""Per-tick controller time on closed-loop states: GHC, HQP and the weighted QP, every installed solver.

Each configuration (robot, controller, solver, limits, number of tasks) runs its own closed loop:
the robot is integrated with its own Pinocchio forward dynamics (``pinocchio.aba``, semi-implicit
Euler at ``dt = 1 ms``) under the torques the controller returns, so the timed states are those a
controller meets in operation. It starts from a bent posture (KUKA: the robot's ``home``; iCub: the
middle of the joint ranges); every ``--hold`` seconds new targets are drawn (the same sequence for
every controller and solver of a robot and task count): the Cartesian targets are the frame
positions at a random posture within 0.1 rad per joint of the start (a few cm away, jointly
reachable); the posture target is drawn uniformly within the joint ranges less 5 % (up to a few rad
away), so the joints the Cartesian tasks leave free reach their velocity bounds at times (KUKA).

* Robots: the KUKA LWR 4+ (7 DoF, ``real`` preset: gravity, datasheet limits) with a posture task
  plus 0 to 4 Cartesian 3-D position tasks, and the fixed-base iCub (32 DoF, example-robot-data URDF,
  Pinocchio only) with a posture task plus 0 to 6 Cartesian position tasks.
* Hierarchy: a strict chain in task order, ``1>2>...>k``, the posture task last.
* Limits: ``all`` (torque, velocity and braking-distance rows) or ``eom`` (only the equation of
  motion, as in the paper's Fig. 12).

Reported per configuration: median, p90, p99, mean and standard deviation of
``diagnostics.compute_time``, the median of each phase (``rest`` = compute time minus the phases),
the share of ticks with an active limit, and the number of failed ticks (``QPSolveError``, or a
``ValueError`` from ``compute`` such as a non-finite torque: the tick then applies gravity and
Coriolis compensation with damping and is not timed). The paper's
section 7 numbers (C++, mean per iteration) are printed beside GHC with 5 tasks in the ``eom`` case.

    python benchmarks/controller.py [--ticks 2000] [--icub-ticks 300] [--quick]
        [--controllers ghc,hqp] [--solvers piqp,daqp] [--robots kuka,icub] [--out FILE]
"""

from __future__ import annotations

import os

# One BLAS thread unless the caller says otherwise: the controller's matrices are a few dozen rows,
# where OpenBLAS's threads only add synchronisation (on the 32-DoF iCub, two threads made a GHC
# tick ~4x slower on a 2-core machine). Set before numpy is imported.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import sysconfig
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from bench_common import machine_info

from ghc_gym.controller import (
    CONTROLLERS,
    FramePositionTask,
    JointLimits,
    PostureTask,
    QPSolveError,
    RobotModel,
    available_solvers,
    make_controller,
    parse_hierarchy,
)
from ghc_gym.robots import get_robot

DT = 0.001
SOLVERS = ("piqp", "daqp", "quadprog", "proxqp")
LIMIT_CASES = ("all", "eom")
FALLBACK_DAMPING = 10.0  # [1/s] joint-space damping applied on a failed tick
MAX_SPEED = 50.0  # [rad/s] a joint faster than this means the loop diverged
PHASES = ("dynamics", "tasks", "projectors", "assembly", "solve")
#: Cartesian frames, in task (priority) order.
KUKA_FRAMES = ("ee", "elbow", "link6", "link3")
ICUB_FRAMES = ("r_hand", "l_hand", "head", "r_foot", "l_foot", "chest")
#: Section 7 / Fig. 12 of the paper: GHC, constraint (13b) only, a posture task plus 3-D Cartesian
#: tasks with random goals, mean time per iteration, C++ on a standard Linux PC.
PAPER = {
    "source": "Liu, Tan, Padois, Generalized hierarchical control, section 7 and Fig. 12",
    "implementation": "C++ on a standard Linux PC",
    "statistic": "mean per iteration",
    "kuka": {"n_tasks": 5, "mean_ms": 2.7},
    "icub": {"n_tasks": 5, "mean_ms": 88.0},
}
PACKAGES = ("numpy", "pin", "qpsolvers", "piqp", "daqp", "quadprog", "proxsuite", "scipy")


@dataclass
class Robot:
    """A robot of the benchmark: its Pinocchio model, limits, start posture and task frames."""

    name: str
    label: str
    pin_model: pin.Model
    limits: JointLimits
    q0: np.ndarray
    frames: tuple[str, ...]
    cartesian_range: float  # [rad] per joint, around q0, of the postures defining the Cartesian targets

    def robot_model(self, n_cart: int) -> RobotModel:
        """A RobotModel tracking only the frames of the first ``n_cart`` Cartesian tasks."""
        return RobotModel(self.pin_model, frames=self.frames[:n_cart])


def kuka() -> Robot:
    spec = get_robot("kuka_lwr4")
    model = spec.robot_model("real", frames=KUKA_FRAMES)
    return Robot(
        name="kuka",
        label="KUKA LWR 4+ (7 DoF)",
        pin_model=model.model,
        limits=spec.limits("real"),
        q0=spec.home.copy(),
        frames=KUKA_FRAMES,
        cartesian_range=0.1,
    )


def icub_urdf() -> Path:
    """The iCub URDF of example-robot-data, next to the installed Pinocchio."""
    candidates = [Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix"]
    candidates += [p for p in Path(pin.__file__).resolve().parents if p.name == "cmeel.prefix"]
    for prefix in candidates:
        path = prefix / "share" / "example-robot-data" / "robots" / "icub_description" / "robots"
        path = path / "icub.urdf"
        if path.is_file():
            return path
    raise FileNotFoundError("icub.urdf of example-robot-data not found; pip install example-robot-data")


def icub() -> Robot:
    model = pin.buildModelFromUrdf(str(icub_urdf()))  # fixed base, nq = nv = 32, gravity -9.81 z
    lo = np.array(model.lowerPositionLimit, dtype=float)
    hi = np.array(model.upperPositionLimit, dtype=float)
    # Sanitise the URDF limits: a joint without a finite, non-empty position range gets +-pi, a
    # missing (non-finite or zero) velocity limit 5 rad/s, a missing torque limit 50 N m. With
    # example-robot-data 6.0 none of these replacements is triggered; note that its velocity
    # limits are a uniform 100 rad/s placeholder (kept), so only the torque and braking-distance
    # rows can bind, and that its wrist torque limits are small (0.45-0.65 N m).
    bad = ~(np.isfinite(lo) & np.isfinite(hi) & (hi > lo))
    lo[bad], hi[bad] = -np.pi, np.pi
    v_max = np.array(model.velocityLimit, dtype=float)
    v_max[~np.isfinite(v_max) | (v_max <= 0)] = 5.0
    tau_max = np.array(model.effortLimit, dtype=float)
    tau_max[~np.isfinite(tau_max) | (tau_max <= 0)] = 50.0
    limits = JointLimits(q_min=lo, q_max=hi, v_max=v_max, tau_max=tau_max, braking_acceleration=10.0)
    return Robot(
        name="icub",
        label="iCub fixed base (32 DoF)",
        pin_model=model,
        limits=limits,
        q0=0.5 * (lo + hi),
        frames=ICUB_FRAMES,
        cartesian_range=0.1,
    )


ROBOT_BUILDERS = {"kuka": kuka, "icub": icub}
MAX_CARTESIAN = {"kuka": len(KUKA_FRAMES), "icub": len(ICUB_FRAMES)}


# ---------------------------------------------------------------------------------------- targets
def target_schedule(robot: Robot, n_cart: int, n_segments: int, seed: int) -> list[tuple[list, np.ndarray]]:
    """Per segment: the Cartesian targets (one per frame) and the posture target.

    The Cartesian targets are the frame positions at a posture within ``cartesian_range`` rad per
    joint of the start posture (a few cm away, jointly reachable); the posture target is drawn
    uniformly within the joint ranges less a 5 % margin (up to a few rad away), so that the joints
    the Cartesian tasks leave free reach their velocity bounds and come near their position limits.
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
def run_config(
    robot: Robot,
    controller: str,
    solver: str,
    limit_case: str,
    n_cart: int,
    ticks: int,
    warmup: int,
    hold: int,
    seed: int,
) -> dict:
    """Closed loop of ``warmup + ticks`` ticks; returns the statistics of the timed ticks."""
    model = robot.robot_model(n_cart)
    sim_model = robot.pin_model
    sim_data = sim_model.createData()
    n = sim_model.nv
    total = warmup + ticks
    schedule = target_schedule(robot, n_cart, -(-total // hold), seed)
    tasks = [FramePositionTask(f, f, schedule[0][0][i]) for i, f in enumerate(robot.frames[:n_cart])]
    tasks.append(PostureTask("posture", schedule[0][1]))
    limits = robot.limits if limit_case == "all" else None
    ctrl = make_controller(controller, model, tasks, limits, dt=DT, solver=solver)
    nt = len(tasks)
    alpha = parse_hierarchy(">".join(str(i + 1) for i in range(nt)), nt)
    q = robot.q0.copy()
    v = np.zeros(n)
    compute = np.full(ticks, np.nan)
    solver_time = np.full(ticks, np.nan)
    phases: dict[str, np.ndarray] = {}
    active = np.zeros(ticks, dtype=bool)
    kinds: dict[str, int] = {}  # active bounds by kind (tau_max, v_min, q_max, ...), in ticks
    failures: list[dict] = []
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
    wall = time.perf_counter() - wall
    # Distances of the Cartesian targets from the frames at the start posture, over the segments used.
    pin.framesForwardKinematics(sim_model, sim_data, robot.q0)
    start = [sim_data.oMf[sim_model.getFrameId(f)].translation for f in robot.frames[:n_cart]]
    distances = [np.linalg.norm(c - p) for cart, _ in schedule for c, p in zip(cart, start, strict=True)]
    ok = np.isfinite(compute)
    c = compute[ok]
    result = {
        "robot": robot.name,
        "controller": controller,
        "solver": solver,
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


# ---------------------------------------------------------------------------------------- reporting


HEADER = (
    f"{'robot':5} {'ctrl':8} {'solver':8} {'lim':3} {'nt':>2} {'ticks':>5} {'fail':>4} | "
    f"{'median':>7} {'p90':>7} {'p99':>7} {'mean+-std':>15} | "
    f"{'dyn':>6} {'tasks':>6} {'proj':>6} {'asm':>6} {'solve':>6} {'rest':>6} | {'active':>6}"
)


def row_text(r: dict) -> str:
    head = (
        f"{r['robot']:5} {r['controller']:8} {r['solver']:8} {r['limits']:3} {r['n_tasks']:2d} "
        f"{r['timed_ticks']:5d} {r['failures']:4d} | "
    )
    if "median_ms" not in r:
        return head + "all ticks failed"
    p = r["phase_median_ms"]
    mean_std = f"{r['mean_ms']:.3f}+-{r['std_ms']:.3f}"
    return head + (
        f"{r['median_ms']:7.3f} {r['p90_ms']:7.3f} {r['p99_ms']:7.3f} {mean_std:>15} | "
        f"{p['dynamics']:6.3f} {p['tasks']:6.3f} {p['projectors']:6.3f} {p['assembly']:6.3f} "
        f"{p['solve']:6.3f} {p['rest']:6.3f} | {r['active_limit_share']:6.1%}"
    )


def find(rows: list[dict], **keys) -> dict | None:
    for r in rows:
        if all(r[k] == v for k, v in keys.items()) and "median_ms" in r:
            return r
    return None


def paper_comparison(rows: list[dict], solvers: list[str]) -> list[dict]:
    out = []
    for name in ("kuka", "icub"):
        ref = PAPER[name]
        for solver in solvers:
            r = find(rows, robot=name, controller="ghc", solver=solver, limits="eom", n_tasks=ref["n_tasks"])
            if r is None:
                continue
            out.append(
                {
                    "robot": name,
                    "solver": solver,
                    "n_tasks": ref["n_tasks"],
                    "ours_mean_ms": r["mean_ms"],
                    "ours_std_ms": r["std_ms"],
                    "ours_median_ms": r["median_ms"],
                    "paper_mean_ms": ref["mean_ms"],
                    "ours_over_paper": r["mean_ms"] / ref["mean_ms"],
                }
            )
    return out


def ghc_hqp_ratios(rows: list[dict], solvers: list[str]) -> list[dict]:
    out = []
    for solver in solvers:
        keys = {"robot": "kuka", "solver": solver, "limits": "all", "n_tasks": 3}
        g = find(rows, controller="ghc", **keys)
        h = find(rows, controller="hqp", **keys)
        if g is None or h is None:
            continue
        out.append(
            {
                "solver": solver,
                "ghc_median_ms": g["median_ms"],
                "hqp_median_ms": h["median_ms"],
                "ratio_median": g["median_ms"] / h["median_ms"],
                "ghc_mean_ms": g["mean_ms"],
                "hqp_mean_ms": h["mean_ms"],
                "ratio_mean": g["mean_ms"] / h["mean_ms"],
            }
        )
    return out


def csv(text: str) -> list[str]:
    return [s.strip() for s in text.split(",") if s.strip()]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ticks", type=int, default=2000, help="timed ticks per KUKA configuration")
    parser.add_argument("--icub-ticks", type=int, default=300, help="timed ticks per iCub configuration")
    parser.add_argument("--warmup", type=int, default=20, help="untimed ticks at the start of each run")
    parser.add_argument("--hold", type=float, default=0.5, help="seconds between target changes")
    parser.add_argument("--quick", action="store_true", help="a small subset, for a smoke run (< 30 s)")
    parser.add_argument("--controllers", type=csv, default=list(CONTROLLERS), help="comma-separated")
    parser.add_argument("--solvers", type=csv, default=None, help="comma-separated; default: installed")
    parser.add_argument("--robots", type=csv, default=["kuka", "icub"], help="comma-separated: kuka,icub")
    parser.add_argument("--limits", type=csv, default=list(LIMIT_CASES), help="comma-separated: all,eom")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None, help="JSON file (default: results/controller.json)")
    args = parser.parse_args()
    installed = available_solvers()
    solvers = args.solvers or [s for s in SOLVERS if s in installed]
    missing = [s for s in solvers if s not in installed]
    if missing:
        parser.error(f"solvers not installed: {missing}; installed: {installed}")
    for name in args.controllers:
        if name not in CONTROLLERS:
            parser.error(f"unknown controller {name!r}; choose from {sorted(CONTROLLERS)}")
    for name in args.robots:
        if name not in ROBOT_BUILDERS:
            parser.error(f"unknown robot {name!r}; choose from {sorted(ROBOT_BUILDERS)}")
    cart_counts = {name: list(range(MAX_CARTESIAN[name] + 1)) for name in ROBOT_BUILDERS}
    ticks = {"kuka": args.ticks, "icub": args.icub_ticks}
    if args.quick:
        cart_counts = {"kuka": [0, 2, 4], "icub": [4]}
        ticks = {"kuka": min(args.ticks, 200), "icub": min(args.icub_ticks, 30)}
    default_name = "controller_quick.json" if args.quick else "controller.json"
    out = args.out or Path(__file__).parent / "results" / default_name
    hold = max(1, int(round(args.hold / DT)))
    print(f"controller time per tick [ms], closed loop at {1 / DT:g} Hz, new targets every {args.hold:g} s")
    print(
        "nt = tasks (posture + Cartesian), lim: all = torque + velocity + braking rows, eom = equation of "
        "motion only; phases are medians; active = ticks with an active limit"
    )
    print(HEADER)
    rows = []
    start = time.perf_counter()
    for robot_name in args.robots:
        robot = ROBOT_BUILDERS[robot_name]()
        for limit_case in args.limits:
            for n_cart in cart_counts[robot_name]:
                for controller in args.controllers:
                    for solver in solvers:
                        r = run_config(
                            robot,
                            controller,
                            solver,
                            limit_case,
                            n_cart,
                            ticks[robot_name],
                            args.warmup,
                            hold,
                            args.seed + 1000 * n_cart,
                        )
                        rows.append(r)
                        print(row_text(r), flush=True)
    paper = paper_comparison(rows, solvers)
    ratios = ghc_hqp_ratios(rows, solvers)
    if paper:
        print("\nGHC, 5 tasks (posture + 4 Cartesian), equation of motion only, vs the paper (C++, mean):")
        print(
            f"{'robot':5} {'solver':8} | {'ours mean+-std [ms]':>20} {'median':>7} | "
            f"{'paper [ms]':>10} {'ratio':>6}"
        )
        for p in paper:
            mean_std = f"{p['ours_mean_ms']:.3f}+-{p['ours_std_ms']:.3f}"
            print(
                f"{p['robot']:5} {p['solver']:8} | {mean_std:>20} {p['ours_median_ms']:7.3f} | "
                f"{p['paper_mean_ms']:10.1f} {p['ours_over_paper']:6.2f}"
            )
    if ratios:
        print("\nGHC / HQP, KUKA, 3 tasks (posture + 2 Cartesian), all limits:")
        print(
            f"{'solver':8} | {'GHC med':>8} {'HQP med':>8} {'ratio':>6} | "
            f"{'GHC mean':>8} {'HQP mean':>8} {'ratio':>6}"
        )
        for x in ratios:
            print(
                f"{x['solver']:8} | {x['ghc_median_ms']:8.3f} {x['hqp_median_ms']:8.3f} "
                f"{x['ratio_median']:6.2f} | "
                f"{x['ghc_mean_ms']:8.3f} {x['hqp_mean_ms']:8.3f} {x['ratio_mean']:6.2f}"
            )
    failed = [r for r in rows if r["failures"] or r["divergence_resets"]]
    if failed:
        print(
            "\nfailed ticks (QPSolveError or ValueError from compute; those ticks apply gravity compensation "
            "with damping and are not timed) and divergence resets:"
        )
        for r in failed:
            example = r["failure_examples"][0]["message"] if r["failure_examples"] else ""
            types = ", ".join(f"{k} {v}" for k, v in sorted(r["failure_types"].items()))
            resets = f"; {len(r['divergence_resets'])} resets" if r["divergence_resets"] else ""
            print(
                f"  {r['robot']}/{r['controller']}/{r['solver']}/{r['limits']}/nt={r['n_tasks']}: "
                f"{r['failures']} of {r['ticks']} ({types}){resets}; e.g. {example}"
            )
    wall = time.perf_counter() - start
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps(
            {
                "benchmark": "controller",
                "units": "milliseconds unless named otherwise",
                "settings": {
                    "dt": DT,
                    "ticks": ticks,
                    "warmup_ticks": args.warmup,
                    "hold_s": args.hold,
                    "seed": args.seed,
                    "quick": args.quick,
                    "controllers": args.controllers,
                    "solvers": solvers,
                    "robots": args.robots,
                    "limits": args.limits,
                    "cartesian_counts": {k: cart_counts[k] for k in args.robots},
                    "frames": {"kuka": list(KUKA_FRAMES), "icub": list(ICUB_FRAMES)},
                    "kuka_preset": "real",
                    "icub_urdf": "/".join(icub_urdf().parts[-5:]) if "icub" in args.robots else None,
                },
                "rows": rows,
                "paper_reference": PAPER,
                "paper_comparison": paper,
                "ghc_over_hqp_kuka_3_tasks_all_limits": ratios,
                "machine": machine_info(PACKAGES),
                "wall_time_s": wall,
            },
            indent=2,
        )
    )
    print(f"\nwrote {out} ({wall:.0f} s)")


if __name__ == "__main__":
    main()
