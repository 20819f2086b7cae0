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
        [--controllers ghc,hqp] [--engines compiled,reference] [--solvers piqp,daqp]
        [--robots kuka,icub] [--out FILE]

GHC runs on both engines (the compiled one with its own solver, the reference one with each
solver); HQP and the weighted QP on the reference engine. The speed-up table compares GHC's two
engines configuration by configuration, the GHC / HQP table the two controllers on the reference
engine.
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
import time
from pathlib import Path

from ghc_gym.controller import COMPILED_SOLVER, CONTROLLERS, available_solvers
from ghc_gym.experiments.random_problems import DT, LIMIT_CASES, PAPER, run_config
from ghc_gym.machine import machine_info
from ghc_gym.robots import ICUB_FRAMES, KUKA_FRAMES, MODEL_ROBOTS, icub_urdf

SOLVERS = ("piqp", "daqp", "quadprog", "proxqp")
PACKAGES = ("numpy", "pin", "qpsolvers", "piqp", "daqp", "quadprog", "proxsuite", "scipy")
KUKA_PRESET = "real"
ROBOT_BUILDERS = MODEL_ROBOTS  # the KUKA under KUKA_PRESET
MAX_CARTESIAN = {"kuka": len(KUKA_FRAMES), "icub": len(ICUB_FRAMES)}


# ---------------------------------------------------------------------------------------- reporting


HEADER = (
    f"{'robot':5} {'ctrl':8} {'engine':9} {'solver':15} {'lim':3} {'nt':>2} {'ticks':>5} {'fail':>4} | "
    f"{'median':>7} {'p90':>7} {'p99':>7} {'mean+-std':>15} | "
    f"{'dyn':>6} {'tasks':>6} {'proj':>6} {'asm':>6} {'solve':>6} {'rest':>6} | {'active':>6}"
)


def row_text(r: dict) -> str:
    head = (
        f"{r['robot']:5} {r['controller']:8} {r['engine']:9} {r['solver']:15} {r['limits']:3} "
        f"{r['n_tasks']:2d} "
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
                    "engine": r["engine"],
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
        # Both on the reference engine: HQP has no compiled engine.
        keys = {"robot": "kuka", "engine": "reference", "solver": solver, "limits": "all", "n_tasks": 3}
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


def engine_speedups(rows: list[dict], solver: str) -> list[dict]:
    """GHC on the compiled engine against GHC on the reference engine (``solver``), per configuration.

    The two runs of a configuration start from the same state with the same targets; the engines
    agree to ~1e-10 N m per tick, so their closed loops visit the same states.
    """
    out = []
    for c in rows:
        if c["controller"] != "ghc" or c["engine"] != "compiled" or "median_ms" not in c:
            continue
        keys = {k: c[k] for k in ("robot", "limits", "n_tasks")}
        r = find(rows, controller="ghc", engine="reference", solver=solver, **keys)
        if r is None:
            continue
        out.append(
            {
                **keys,
                "reference_solver": solver,
                "compiled_median_ms": c["median_ms"],
                "reference_median_ms": r["median_ms"],
                "speedup_median": r["median_ms"] / c["median_ms"],
                "compiled_p99_ms": c["p99_ms"],
                "reference_p99_ms": r["p99_ms"],
                "speedup_p99": r["p99_ms"] / c["p99_ms"],
            }
        )
    return out


#: The custom-task row's target: KUKA, posture + 1 built-in frame task + 1 task of one's own.
CUSTOM_TARGET_MS = 0.060


def custom_task_rows(args, hold: int, solvers: list[str]) -> list[dict]:
    """KUKA, all limits, posture + one built-in position task + a user's copy of it (a plain Task).

    On the compiled engine the user's task runs in Python on the engine's kinematics; beside it the
    same set-up with two built-in tasks (compiled) and on the reference engine.
    """
    if "kuka" not in args.robots or "ghc" not in args.controllers or "all" not in args.limits:
        return []
    robot = ROBOT_BUILDERS["kuka"]()
    ticks = min(args.ticks, 200) if args.quick else args.ticks
    out = []
    print(
        "\nGHC, KUKA, posture + 2 Cartesian tasks, all limits: a task of one's own (plain Task) vs built-in"
    )
    print(HEADER)
    configs = [("compiled", None, 0), ("compiled", None, 1)]
    configs += [("reference", solvers[0], 1)] if solvers and "reference" in args.engines else []
    for engine, solver, n_custom in configs:
        r = run_config(
            robot,
            "ghc",
            solver,
            "all",
            2,
            ticks,
            args.warmup,
            hold,
            args.seed + 2000,
            engine=engine,
            custom_tasks=n_custom,
        )
        out.append(r)
        print(row_text(r) + f"   custom tasks: {n_custom}", flush=True)
    mine = next(r for r in out if r["engine"] == "compiled" and r["custom_tasks"] == 1)
    if "median_ms" in mine:
        verdict = "reached" if mine["median_ms"] <= CUSTOM_TARGET_MS else "NOT reached"
        print(
            f"custom task on the compiled core: median {1e3 * mine['median_ms']:.1f} us "
            f"(target <= {1e3 * CUSTOM_TARGET_MS:.0f} us: {verdict})"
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
    parser.add_argument(
        "--engines", type=csv, default=["compiled", "reference"], help="comma-separated: compiled,reference"
    )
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
    for name in args.limits:
        if name not in LIMIT_CASES:
            parser.error(f"unknown limit case {name!r}; choose from {list(LIMIT_CASES)}")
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
                    for engine in args.engines:
                        if engine == "compiled" and controller != "ghc":
                            continue  # the compiled engine runs GHC only
                        for solver in [None] if engine == "compiled" else solvers:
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
                                engine=engine,
                            )
                            rows.append(r)
                            print(row_text(r), flush=True)
    custom = custom_task_rows(args, hold, solvers)
    paper = paper_comparison(rows, [COMPILED_SOLVER, *solvers])
    speedups = engine_speedups(rows, solvers[0]) if solvers else []
    if speedups:
        print(f"\nGHC, compiled engine vs reference engine ({solvers[0]}), same states, same run:")
        print(
            f"{'robot':5} {'lim':3} {'nt':>2} | {'compiled':>8} {'reference':>9} {'speed-up':>8} | "
            f"{'p99 comp':>8} {'p99 ref':>8} {'speed-up':>8}   [ms]"
        )
        for x in speedups:
            print(
                f"{x['robot']:5} {x['limits']:3} {x['n_tasks']:2d} | {x['compiled_median_ms']:8.4f} "
                f"{x['reference_median_ms']:9.4f} {x['speedup_median']:8.1f} | {x['compiled_p99_ms']:8.4f} "
                f"{x['reference_p99_ms']:8.4f} {x['speedup_p99']:8.1f}"
            )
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
        print("\nGHC / HQP, KUKA, 3 tasks (posture + 2 Cartesian), all limits, both on the reference engine:")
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
                f"  {r['robot']}/{r['controller']}/{r['engine']}/{r['solver']}/{r['limits']}/"
                f"nt={r['n_tasks']}: "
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
                    "engines": args.engines,
                    "solvers": solvers,
                    "robots": args.robots,
                    "limits": args.limits,
                    "cartesian_counts": {k: cart_counts[k] for k in args.robots},
                    "frames": {"kuka": list(KUKA_FRAMES), "icub": list(ICUB_FRAMES)},
                    "kuka_preset": KUKA_PRESET,
                    "icub_urdf": "/".join(icub_urdf().parts[-5:]) if "icub" in args.robots else None,
                },
                "rows": rows,
                "paper_reference": PAPER,
                "paper_comparison": paper,
                "engine_speedups": speedups,
                "custom_task": custom,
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
