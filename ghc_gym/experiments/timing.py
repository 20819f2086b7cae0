"""Section 7 (Fig. 12): controller time per tick on random problems, GHC and HQP side by side.

A posture task plus 0 to 4 random 3-D Cartesian tasks for the KUKA LWR 4+ (under each preset),
0 to 6 for the 32-DoF fixed-base iCub (example-robot-data, Pinocchio only; it runs with the ``real``
preset's jobs since it has gravity and its URDF limits), in a strict chain, closed loop at 1 kHz
(:mod:`ghc_gym.experiments.random_problems`). Two constraint sets: only the equation of motion
(as in the paper's Fig. 12) and all limits. Reported: mean and standard deviation of
``diagnostics.compute_time``, beside the paper's C++ means (2.7 ms KUKA, 88 ms iCub, 5 tasks).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ghc_gym.controller import DEFAULT_SOLVER
from ghc_gym.experiments.base import Check, Experiment
from ghc_gym.experiments.common import Job, Settings
from ghc_gym.experiments.random_problems import PAPER, run_config
from ghc_gym.experiments.recording import Progress
from ghc_gym.plotting import PRESET_LABEL, pyplot, save
from ghc_gym.robots import ICUB_FRAMES, KUKA_FRAMES, icub, kuka

__all__ = ["TimingExperiment"]

CONTROLLERS = ("ghc", "hqp")
LIMIT_CASES = ("eom", "all")
WARMUP = 20
HOLD = 100  # ticks between target changes (0.1 s)
LIMIT_LABEL = {"eom": "equation of motion only", "all": "all limits"}


class TimingExperiment(Experiment):
    """Computation time on random problems: Fig. 12."""

    name = "timing"
    title = "Computation time on random problems"
    section = "7, Fig. 12"

    def _robots(self, preset: str) -> list[str]:
        return ["kuka", "icub"] if preset == "real" else ["kuka"]

    def _ticks(self, robot: str, settings: Settings) -> int:
        return settings.timing_ticks[0] if robot == "kuka" else settings.timing_ticks[1]

    def _counts(self, robot: str) -> range:
        return range(len(KUKA_FRAMES if robot == "kuka" else ICUB_FRAMES) + 1)

    def jobs(self, settings: Settings) -> list[Job]:
        """One job per robot and preset (the iCub with the ``real`` preset only)."""
        jobs = []
        for preset in settings.presets:
            for robot in self._robots(preset):
                n_configs = len(CONTROLLERS) * len(LIMIT_CASES) * len(self._counts(robot))
                jobs.append(
                    Job(self.name, preset, robot, n_configs * (self._ticks(robot, settings) + WARMUP))
                )
        return jobs

    def run(self, job: Job, settings: Settings, progress: Progress | None = None) -> list[dict[str, Any]]:
        """Every configuration of one robot: rows of :func:`run_config` statistics."""
        robot = kuka(job.preset) if job.variant == "kuka" else icub()
        rows = []
        for limit_case in LIMIT_CASES:
            for n_cart in self._counts(job.variant):
                for controller in CONTROLLERS:
                    # GHC and HQP compared on the same engine: the reference one (HQP has no
                    # compiled engine), with the same solver.
                    row = run_config(
                        robot,
                        controller,
                        settings.solver or DEFAULT_SOLVER,
                        limit_case,
                        n_cart,
                        self._ticks(job.variant, settings),
                        WARMUP,
                        HOLD,
                        seed=1000 * n_cart,
                        progress=progress,
                        engine="reference",
                    )
                    rows.append({k: v for k, v in row.items() if k != "failure_examples"})
        return rows

    def analyse(
        self, preset: str, runs: dict[str, list[dict[str, Any]]], settings: Settings
    ) -> dict[str, Any]:
        """Mean and standard deviation per configuration; comparison with the paper."""
        table = []
        for robot, rows in runs.items():
            for r in rows:
                table.append(
                    {
                        "robot": robot,
                        "controller": r["controller"],
                        "limits": r["limits"],
                        "n_tasks": r["n_tasks"],
                        "mean_ms": r.get("mean_ms", float("nan")),
                        "std_ms": r.get("std_ms", float("nan")),
                        "median_ms": r.get("median_ms", float("nan")),
                        "p10_ms": r.get("p10_ms", float("nan")),
                        "p90_ms": r.get("p90_ms", float("nan")),
                        "timed_ticks": r["timed_ticks"],
                        "failures": r["failures"],
                        "active_limit_share": r.get("active_limit_share", float("nan")),
                    }
                )
        paper = []
        for robot in runs:
            ref = PAPER[robot]
            ours = {
                c: next(
                    (
                        t
                        for t in table
                        if t["robot"] == robot
                        and t["controller"] == c
                        and t["limits"] == "eom"
                        and t["n_tasks"] == ref["n_tasks"]
                    ),
                    None,
                )
                for c in CONTROLLERS
            }
            paper.append(
                {
                    "robot": robot,
                    "n_tasks": ref["n_tasks"],
                    "paper_mean_ms": ref["mean_ms"],
                    "ghc_mean_ms": ours["ghc"]["mean_ms"],
                    "ghc_std_ms": ours["ghc"]["std_ms"],
                    "hqp_mean_ms": ours["hqp"]["mean_ms"],
                    "ghc_over_paper": ours["ghc"]["mean_ms"] / ref["mean_ms"],
                }
            )
        return {
            "preset": preset,
            "engine": "reference",
            "solver": settings.solver or DEFAULT_SOLVER,
            "ticks": {r: self._ticks(r, settings) for r in runs},
            "rows": table,
            "paper_comparison": paper,
            "paper_reference": PAPER,
        }

    def checks(self, preset: str, summary: dict[str, Any]) -> list[Check]:
        """Our GHC mean time beside the paper's, 5 tasks, equation of motion only."""
        return [
            Check(
                f"[{preset}] section 7: GHC mean time per tick, {p['robot']}, 5 tasks, equation of motion "
                "only, "
                "below the paper's C++ figure",
                p["ghc_mean_ms"] < p["paper_mean_ms"],
                f"{p['ghc_mean_ms']:.3f} +- {p['ghc_std_ms']:.3f} ms (HQP {p['hqp_mean_ms']:.3f} ms)",
                f"{p['paper_mean_ms']:g} ms (C++)",
            )
            for p in summary["paper_comparison"]
        ]

    def figures(
        self, preset: str, runs: dict[str, Any], summary: dict[str, Any], settings: Settings, out: Path
    ) -> list[Path]:
        """Fig. 12: mean +- std against the number of tasks, per robot."""
        plt = pyplot()
        robots = list(runs)
        fig, axes = plt.subplots(1, len(robots), figsize=(5.5 * len(robots), 4.8), squeeze=False)
        for ax, robot in zip(axes[0], robots, strict=True):
            for k, (controller, limits) in enumerate((c, lc) for lc in LIMIT_CASES for c in CONTROLLERS):
                rows = [
                    t
                    for t in summary["rows"]
                    if t["robot"] == robot and t["controller"] == controller and t["limits"] == limits
                ]
                rows.sort(key=lambda t: t["n_tasks"])
                x = np.array([t["n_tasks"] for t in rows]) + (k - 1.5) * 0.06
                med = np.array([t["median_ms"] for t in rows])
                spread = [med - [t["p10_ms"] for t in rows], np.array([t["p90_ms"] for t in rows]) - med]
                ax.errorbar(
                    x,
                    med,
                    yerr=spread,
                    fmt="o-" if limits == "eom" else "s--",
                    color="C0" if controller == "ghc" else "C3",
                    capsize=3,
                    ms=4,
                    label=f"{controller.upper()}, {LIMIT_LABEL[limits]}",
                )
            ref = PAPER[robot]
            ax.plot(ref["n_tasks"], ref["mean_ms"], "k*", ms=12, label="paper, GHC in C++ (mean, 5 tasks)")
            ax.set_yscale("log")
            ax.set_xlabel("number of tasks (posture + Cartesian)")
            ax.set_ylabel("controller time per tick [ms]")
            ax.set_title(
                "KUKA LWR 4+ (7 DoF)" if robot == "kuka" else "iCub, fixed base (32 DoF)", fontsize=10
            )
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=7, loc="upper left")
        icub_note = "\nthe iCub: its URDF limits, gravity" if "icub" in robots else ""
        fig.suptitle(
            f"Fig. 12: time per tick on random problems, median and 10-90 % range\n"
            f"GHC and HQP on the reference engine (solver {settings.solver or DEFAULT_SOLVER})\n"
            f"{PRESET_LABEL[preset]}{icub_note}",
            fontsize=9,
        )
        return [save(fig, out / f"timing_{preset}.png")]

    def report(self, summaries: dict[str, dict[str, Any]], settings: Settings) -> str:
        """Tables of mean +- std per preset, and the paper's numbers beside ours."""
        lines = [
            f"GHC and HQP on the same engine, the reference one (numpy + Pinocchio's Python bindings + "
            f"the QP solver {settings.solver or DEFAULT_SOLVER}; HQP has no compiled engine); mean +- "
            "standard deviation of the controller time per tick [ms] (one core, OPENBLAS_NUM_THREADS=1), "
            "closed loop at 1 kHz, new "
            "random targets every 0.1 s; tasks = posture + Cartesian; median in brackets (the figure "
            "shows medians and 10-90 % ranges; the paper's Fig. 12, means and standard deviations). "
            "Wall-clock times on a shared 2-core machine: single ticks of several ms (scheduling, page "
            "faults) "
            "inflate the standard deviations, and two runs differ by up to ~2x; the medians are the "
            "robust figure. `benchmarks/controller.py` times more ticks per configuration.",
            "",
            "| preset | robot | tasks | GHC, eom | HQP, eom | GHC, all limits | HQP, all limits |",
            "|---|---|---|---|---|---|---|",
        ]
        for preset, s in summaries.items():
            robots = sorted({t["robot"] for t in s["rows"]}, key=["kuka", "icub"].index)
            for robot in robots:
                for n in sorted({t["n_tasks"] for t in s["rows"] if t["robot"] == robot}):
                    cells = []
                    for limits in LIMIT_CASES:
                        for controller in CONTROLLERS:
                            t = next(
                                t
                                for t in s["rows"]
                                if (t["robot"], t["n_tasks"], t["limits"], t["controller"])
                                == (robot, n, limits, controller)
                            )
                            fail = f" ({t['failures']} failed)" if t["failures"] else ""
                            cells.append(
                                f"{t['mean_ms']:.3f} +- {t['std_ms']:.3f} ({t['median_ms']:.3f}){fail}"
                            )
                    lines.append(f"| {preset} | {robot} | {n} | " + " | ".join(cells) + " |")
        lines += ["", "Beside the paper (GHC, 5 tasks, equation of motion only; the paper's C++ means):", ""]
        lines += [
            "| preset | robot | ours GHC [ms] | ours HQP [ms] | paper GHC [ms] | ours / paper |",
            "|---|---|---|---|---|---|",
        ]
        for preset, s in summaries.items():
            for p in s["paper_comparison"]:
                lines.append(
                    f"| {preset} | {p['robot']} | {p['ghc_mean_ms']:.3f} +- {p['ghc_std_ms']:.3f} | "
                    f"{p['hqp_mean_ms']:.3f} | {p['paper_mean_ms']:g} | {p['ghc_over_paper']:.3f} |"
                )
        return "\n".join(lines)
