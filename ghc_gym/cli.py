"""The ``ghc-gym`` command."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

import numpy as np

__all__ = ["main"]


def _demo(args: argparse.Namespace) -> int:
    from ghc_gym.controller import FramePositionTask, PostureTask, make_controller
    from ghc_gym.envs import Simulation
    from ghc_gym.robots import get_robot
    from ghc_gym.scenarios import PAPER_TARGETS
    from ghc_gym.schedules import Schedule

    spec = get_robot(args.robot)
    sim = Simulation(spec, args.preset)
    sim.reset(spec.home)
    tasks = [
        FramePositionTask("ee", spec.ee_site, PAPER_TARGETS["ee"]),
        FramePositionTask("elbow", spec.elbow_site, PAPER_TARGETS["elbow"]),
        PostureTask("posture", PAPER_TARGETS["posture"]),
    ]
    ctrl = make_controller(
        args.controller, spec.robot_model(args.preset), tasks, sim.limits, dt=sim.dt, solver=args.solver
    )
    schedule = Schedule.parse(args.schedule, args.phase, 3, args.transition)
    n_steps = int(round((schedule.duration + args.phase) / sim.dt))
    print(
        f"ghc_gym demo: {spec.name}, preset {args.preset!r}, controller {args.controller!r} "
        f"({args.solver}), {n_steps} ticks at {1 / sim.dt:.0f} Hz"
    )
    print(
        f"{'phase':>5} {'hierarchy':>10} {'t [s]':>6} {'ee [m]':>10} {'elbow [m]':>10} {'posture [rad]':>13}"
    )
    history = []
    ticks = []
    phase = 0
    last = None
    for k in range(n_steps):
        t = k * sim.dt
        alpha = schedule.alpha_at(t)
        out = ctrl.compute(sim.q, sim.v, alpha)
        sim.step(out.tau)
        ticks.append(out.diagnostics.compute_time)
        history.append((t, *out.diagnostics.task_errors))
        last = out.diagnostics.task_errors
        next_phase = schedule.phase_index(t + sim.dt) if k + 1 < n_steps else phase + 1
        if next_phase != phase:
            print(
                f"{phase + 1:>5} {schedule.labels[phase]:>10} {t + sim.dt:6.1f} "
                f"{last[0]:10.2e} {last[1]:10.2e} {last[2]:13.2e}"
            )
            phase = next_phase
    print(f"median controller time per tick: {np.median(ticks) * 1e6:.0f} us")
    if args.plot:
        _plot(np.array(history), schedule, args.plot)
        print(f"wrote {args.plot}")
    return 0


def _plot(history: np.ndarray, schedule, path: str) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise SystemExit("--plot needs matplotlib: pip install 'ghc-gym[plots]'") from exc
    fig, ax = plt.subplots(figsize=(9, 4))
    for col, label in zip(range(1, 4), ["end effector [m]", "elbow [m]", "posture [rad]"], strict=True):
        ax.semilogy(history[:, 0], np.maximum(history[:, col], 1e-12), label=label)
    for t, lab in zip(schedule.times, schedule.labels, strict=True):
        ax.axvline(t, color="grey", lw=0.8, ls="--")
        ax.text(t + 0.05, 1.5, lab, fontsize=8, va="bottom")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("task error norm")
    ax.set_title("ghc_gym demo: task errors under a changing hierarchy")
    ax.legend(loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ghc-gym``."""
    parser = argparse.ArgumentParser(
        prog="ghc-gym",
        description="Generalized hierarchical control of a simulated KUKA arm; task priorities as actions.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser(
        "demo",
        help="closed-loop demo: the paper's priority schedule on the KUKA LWR 4+",
        description="Run the paper's priority schedule (short phases) in closed loop and print task errors.",
    )
    demo.add_argument("--controller", choices=["ghc", "hqp", "weighted"], default="ghc")
    demo.add_argument("--robot", choices=["kuka_lwr4", "kuka_iiwa14"], default="kuka_lwr4")
    demo.add_argument("--preset", choices=["paper", "real"], default="paper", help="gravity and limits")
    demo.add_argument("--solver", default="piqp", help="qpsolvers backend (default: piqp)")
    demo.add_argument("--schedule", default="3>2>1 => 1>2>3 => 2>1>3 => 1>3 => 1>2>3")
    demo.add_argument("--phase", type=float, default=3.0, help="phase duration [s] (paper: 10)")
    demo.add_argument("--transition", type=float, default=0.5, help="eq. 15 transition time [s]")
    demo.add_argument("--plot", metavar="PNG", help="write a figure of the task errors")
    demo.set_defaults(func=_demo)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ghc-gym``."""
    args = build_parser().parse_args(argv)
    start = time.perf_counter()
    code = args.func(args)
    print(f"done in {time.perf_counter() - start:.1f} s", file=sys.stderr)
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
