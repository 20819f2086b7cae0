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
        f"({ctrl.engine} engine, solver {ctrl.solver}), {n_steps} ticks at {1 / sim.dt:.0f} Hz"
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
    from pathlib import Path

    from ghc_gym.plotting import mark_phases, pyplot, save

    try:
        plt = pyplot()
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise SystemExit(str(exc)) from exc
    fig, ax = plt.subplots(figsize=(9, 4))
    for col, label in zip(range(1, 4), ["end effector [m]", "elbow [m]", "posture [rad]"], strict=True):
        ax.semilogy(history[:, 0], np.maximum(history[:, col], 1e-12), label=label)
    mark_phases(ax, schedule, end=float(history[-1, 0]))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("task error norm")
    ax.set_title("ghc_gym demo: task errors under a changing hierarchy", pad=18)
    ax.legend(loc="lower left")
    save(fig, Path(path))


def _reproduce(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ghc_gym.controller import available_solvers
    from ghc_gym.experiments import Settings, reproduce

    if args.solver is not None and args.solver not in available_solvers():
        raise SystemExit(f"--solver {args.solver!r} is not installed; installed: {available_solvers()}")
    if args.jobs < 1:
        raise SystemExit(f"--jobs must be >= 1, got {args.jobs}")
    overrides = {"solver": args.solver, "presets": tuple(dict.fromkeys(args.preset))}
    if args.phase is not None:
        overrides["phase_duration"] = args.phase
    try:
        settings = Settings.make(quick=args.quick, **overrides)
    except ValueError as exc:
        raise SystemExit(f"ghc-gym reproduce: {exc}") from exc
    try:
        from ghc_gym.plotting import pyplot

        pyplot()
    except ImportError as exc:
        raise SystemExit(str(exc)) from exc
    summary = reproduce(
        args.experiments, Path(args.out), settings, workers=args.jobs, show_progress=not args.no_progress
    )
    print(f"{'':4} claim")
    failed = 0
    for exp in summary["experiments"].values():
        for c in exp["checks"]:
            failed += not c["passed"]
            print(f"{'pass' if c['passed'] else 'FAIL':4} {c['claim']}\n{'':7}ours: {c['reached']}")
    out = Path(args.out)
    print(f"wrote {out / 'report.md'}, {out / 'results.json'}, figures/ and data/ in {out}")
    return 1 if failed and args.strict else 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ghc-gym``."""
    parser = argparse.ArgumentParser(
        prog="ghc-gym",
        description="Generalized hierarchical control of a simulated KUKA arm; task priorities as actions.",
    )
    parser.add_argument(
        "--debug", action="store_true", help="on an error, show the whole traceback instead of one line"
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
    demo.add_argument(
        "--solver",
        default=None,
        help=(
            '"daqp" (the compiled engine with DAQP) or another qpsolvers backend (the reference '
            "engine); default: the engine's own"
        ),
    )
    demo.add_argument("--schedule", default="3>2>1 => 1>2>3 => 2>1>3 => 1>3 => 1>2>3")
    demo.add_argument("--phase", type=float, default=3.0, help="phase duration [s] (paper: 10)")
    demo.add_argument("--transition", type=float, default=0.5, help="eq. 15 transition time [s]")
    demo.add_argument("--plot", metavar="PNG", help="write a figure of the task errors")
    demo.set_defaults(func=_demo)

    from ghc_gym.experiments.runner import EXPERIMENTS

    names = ", ".join(f"{n} ({e.section})" for n, e in EXPERIMENTS.items())
    rep = sub.add_parser(
        "reproduce",
        help="run the paper's experiments: figures, CSV/JSON data and a Markdown report",
        description=(
            "Run the paper's experiments under the 'paper' and 'real' presets, GHC beside HQP, and write "
            f"PNG figures, CSV/JSON data and report.md into --out. Experiments: {names}."
        ),
    )
    rep.add_argument(
        "experiments", nargs="*", choices=[[], *EXPERIMENTS], metavar="EXPERIMENT", help="default: all"
    )
    rep.add_argument("--out", default="ghc_gym_reproduction", help="output directory (default: %(default)s)")
    rep.add_argument("--quick", action="store_true", help="short runs at 250 Hz, 7 s phases (for tests)")
    rep.add_argument(
        "--preset", nargs="+", choices=["paper", "real"], default=["paper", "real"], help="default: both"
    )
    rep.add_argument(
        "--solver",
        default=None,
        help="a qpsolvers backend: every controller on the reference engine (default: GHC on the compiled "
        "engine, HQP and the weighted QP on the reference engine with piqp; the timing always compares "
        "them on the reference engine)",
    )
    rep.add_argument("--phase", type=float, default=None, help="phase duration [s] (default 10, quick 7)")
    rep.add_argument("--jobs", type=int, default=2, help="worker processes for the closed-loop runs")
    rep.add_argument("--no-progress", action="store_true", help="no progress bar")
    rep.add_argument("--strict", action="store_true", help="exit with status 1 when a check fails")
    rep.set_defaults(func=_reproduce)

    from ghc_gym.training.evaluate import add_evaluate_arguments
    from ghc_gym.training.sweep import add_sweep_arguments
    from ghc_gym.training.train import add_train_arguments

    train = sub.add_parser(
        "train",
        help="train a priority policy: PPO, SAC, TD3, DQN (discrete hierarchies) or CMA-ES",
        description="Train an agent whose actions are the task priorities; see the README's RL section.",
    )
    add_train_arguments(train).set_defaults(func=_train)
    evaluate = sub.add_parser(
        "evaluate",
        help="evaluate policies (trained, scripted, fixed, schedules) on the same seeded episodes",
        description="Evaluate policies on one env over the same seeded episodes: table, files, figures.",
    )
    add_evaluate_arguments(evaluate).set_defaults(func=_evaluate)
    curves = sub.add_parser("curves", help="learning curves (mean +- std over seeds) from training logs")
    curves.add_argument("--log-folder", default="logs", help="the runs' folder (default: %(default)s)")
    curves.add_argument("--out", default=None, help="output folder (default: the log folder)")
    curves.set_defaults(func=_curves)
    sweep = sub.add_parser(
        "sweep",
        help="run the training runs of a results table (envs x algorithms x seeds) as Ray Tune trials",
        description="Run the training runs listed in a sweep file as Ray Tune trials, on this machine or a "
        "Ray cluster; finished trials are not rerun. The file's format: ghc_gym.training.sweep.",
    )
    add_sweep_arguments(sweep).set_defaults(func=_sweep)
    return parser


def _train(args: argparse.Namespace) -> int:
    from ghc_gym.training.train import run

    return run(args)


def _evaluate(args: argparse.Namespace) -> int:
    from ghc_gym.training.evaluate import run

    return run(args)


def _curves(args: argparse.Namespace) -> int:
    from ghc_gym.training.curves import plot_learning_curves

    for path in plot_learning_curves(args.log_folder, args.out):
        print(f"wrote {path}")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from ghc_gym.training.sweep import run

    return run(args)


#: MuJoCo's words when no OpenGL backend could be loaded, and what to do about it.
_NO_OPENGL = ("OpenGL platform library", "gladLoadGL", "EGL", "OSMesa")
_OPENGL_HINT = (
    "rendering needs an OpenGL backend: set MUJOCO_GL=egl (GPU or Mesa EGL) or MUJOCO_GL=osmesa "
    "(after apt-get install libosmesa6)"
)


def error_line(exc: BaseException) -> str:
    """The one line ``ghc-gym`` prints for an error: what went wrong and, where known, what to do."""
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    if any(word in str(exc) for word in _NO_OPENGL):
        return f"{_OPENGL_HINT} ({text})"
    if isinstance(exc, FileNotFoundError | ValueError | TypeError | KeyError | RuntimeError):
        return text
    return f"{type(exc).__name__}: {text}"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ghc-gym``: an error is one line on stderr (``--debug`` for the traceback)."""
    args = build_parser().parse_args(argv)
    start = time.perf_counter()
    try:
        code = args.func(args)
    except KeyboardInterrupt:
        print("ghc-gym: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - every error becomes one line unless --debug
        if args.debug:
            raise
        print(
            f"ghc-gym {args.command}: error: {error_line(exc)} (--debug shows the traceback)", file=sys.stderr
        )
        return 1
    print(f"done in {time.perf_counter() - start:.1f} s", file=sys.stderr)
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
