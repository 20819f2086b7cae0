"""Steady-state task errors against the regularization weight, GHC and HQP side by side.

Closed loop in MuJoCo at 1 kHz on the KUKA LWR 4+ with the conflicting targets of
``ghc_gym.scenarios.PAPER_TARGETS`` and the hierarchy ``1>2>3`` (end effector, elbow, posture).
For each ``w_r`` it runs GHC and HQP for ``--seconds`` and reports the final error of each task,
the top task's error floor, and the relative gap of the lower tasks between GHC and HQP.

    python benchmarks/steady_state.py [--seconds 10] [--preset real] [--out benchmarks/results]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from ghc_gym.controller import FramePositionTask, PostureTask, make_controller, parse_hierarchy
from ghc_gym.envs import Simulation
from ghc_gym.machine import machine_info
from ghc_gym.robots import get_robot
from ghc_gym.scenarios import PAPER_TARGETS

WEIGHTS = [1e-6, 1e-4, 1e-2, 1e-1, 1.0]


def run(controller: str, w_r: float, preset: str, seconds: float, hierarchy: str) -> list[float]:
    spec = get_robot("kuka_lwr4")
    sim = Simulation(spec, preset)
    sim.reset(spec.home)
    tasks = [
        FramePositionTask("ee", "ee", PAPER_TARGETS["ee"]),
        FramePositionTask("elbow", "elbow", PAPER_TARGETS["elbow"]),
        PostureTask("posture", PAPER_TARGETS["posture"]),
    ]
    ctrl = make_controller(
        controller, spec.robot_model(preset), tasks, sim.limits, dt=sim.dt, regularization=w_r
    )
    alpha = parse_hierarchy(hierarchy, 3)
    errors = None
    for _ in range(int(round(seconds / sim.dt))):
        out = ctrl.compute(sim.q, sim.v, alpha)
        sim.step(out.tau)
        errors = out.diagnostics.task_errors
    return [float(e) for e in errors]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--preset", choices=["paper", "real"], default="real")
    parser.add_argument("--hierarchy", default="1>2>3")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    args = parser.parse_args()
    rows = []
    start = time.perf_counter()
    print(f"steady-state errors after {args.seconds:g} s, {args.hierarchy}, preset {args.preset!r}")
    print(
        f"{'w_r':>8} | {'GHC ee [m]':>11} {'elbow [m]':>10} {'posture':>9} | "
        f"{'HQP ee [m]':>11} {'elbow [m]':>10} {'posture':>9} | {'gap elbow':>9} {'gap posture':>11}"
    )
    for w_r in WEIGHTS:
        g = run("ghc", w_r, args.preset, args.seconds, args.hierarchy)
        h = run("hqp", w_r, args.preset, args.seconds, args.hierarchy)
        gaps = [(g[i] - h[i]) / h[i] for i in (1, 2)]
        rows.append({"w_r": w_r, "ghc": g, "hqp": h, "relative_gap_lower_tasks": gaps})
        print(
            f"{w_r:8.0e} | {g[0]:11.2e} {g[1]:10.4f} {g[2]:9.4f} | {h[0]:11.2e} {h[1]:10.4f} "
            f"{h[2]:9.4f} | {gaps[0]:+9.1%} {gaps[1]:+11.1%}"
        )
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"steady_state_{args.preset}.json"
    path.write_text(
        json.dumps(
            {
                "benchmark": "steady_state",
                "preset": args.preset,
                "hierarchy": args.hierarchy,
                "seconds": args.seconds,
                "tasks": ["ee", "elbow", "posture"],
                "rows": rows,
                "machine": machine_info(("numpy", "pin", "mujoco", "qpsolvers", "piqp")),
                "wall_time_s": time.perf_counter() - start,
            },
            indent=2,
        )
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
