"""Section 6.3 (Fig. 11): constant non-strict priorities between the end effector and the elbow.

``KukaPrioritySwitch-v1`` with the paper-like static targets (the end-effector and elbow targets
conflict) and a constant priority matrix: ``alpha_12`` (the priority of the elbow with respect to
the end effector) in {0.2, 0.5, 0.8}, ``alpha_21 = 1 - alpha_12``, the posture strictly below
both. The higher ``alpha_12``, the more the elbow restricts the end effector: the elbow error
should fall and the end-effector error rise.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ghc_gym.envs import KukaPrioritySwitchEnv
from ghc_gym.experiments.base import Check, Experiment
from ghc_gym.experiments.common import Job, Settings, steady_state
from ghc_gym.experiments.recording import Progress, Recording, record
from ghc_gym.plotting import PRESET_LABEL, pyplot, save

__all__ = ["ALPHA12_VALUES", "NonStrictExperiment", "nonstrict_alpha"]

ALPHA12_VALUES = (0.2, 0.5, 0.8)


def nonstrict_alpha(alpha12: float) -> np.ndarray:
    """Priority matrix: ee and elbow non-strict (``alpha_12``), the posture below both."""
    if not 0.0 <= alpha12 <= 1.0:
        raise ValueError(f"alpha12 must lie in [0, 1], got {alpha12!r}")
    return np.array([[0.0, alpha12, 0.0], [1.0 - alpha12, 0.0, 0.0], [1.0, 1.0, 0.0]])


class NonStrictExperiment(Experiment):
    """Constant non-strict priorities: Fig. 11."""

    name = "nonstrict"
    title = "Constant non-strict priorities"
    section = "6.3, Fig. 11"

    def duration(self, settings: Settings) -> float:
        """Length of each run [s]: one phase of the switching experiment."""
        return settings.phase_duration

    def jobs(self, settings: Settings) -> list[Job]:
        """One run per value of ``alpha_12`` and preset."""
        ticks = int(round(self.duration(settings) / settings.timestep))
        return [Job(self.name, p, f"a{a:g}", ticks) for p in settings.presets for a in ALPHA12_VALUES]

    def run(self, job: Job, settings: Settings, progress: Progress | None = None) -> Recording:
        """Hold the non-strict priorities from the first tick."""
        alpha12 = float(job.variant[1:])
        env = KukaPrioritySwitchEnv(
            targets="paper", initial_hierarchy="1>2>3", **settings.env_kwargs(job.preset)
        )
        action = env.encode_action(nonstrict_alpha(alpha12))
        try:
            return record(
                env,
                lambda t: action,
                self.duration(settings),
                job.key,
                meta={"controller": "ghc", "alpha12": alpha12, "preset": job.preset},
                progress=progress,
            )
        finally:
            env.close()

    def analyse(self, preset: str, runs: dict[str, Recording], settings: Settings) -> dict[str, Any]:
        """Steady-state errors of the end effector and the elbow per ``alpha_12``."""
        rows = []
        for rec in sorted(runs.values(), key=lambda r: r.meta["alpha12"]):
            e = steady_state(rec, "error", self.duration(settings), settings.steady_window)
            rows.append(
                {
                    "alpha12": rec.meta["alpha12"],
                    "ee_m": float(e[0]),
                    "elbow_m": float(e[1]),
                    "posture_rad": float(e[2]),
                }
            )
        ee = [r["ee_m"] for r in rows]
        elbow = [r["elbow_m"] for r in rows]
        return {
            "preset": preset,
            "duration_s": self.duration(settings),
            "rows": rows,
            "elbow_decreasing": bool(np.all(np.diff(elbow) < 0)),
            "ee_increasing": bool(np.all(np.diff(ee) > 0)),
        }

    def checks(self, preset: str, summary: dict[str, Any]) -> list[Check]:
        """Monotone trade-off."""
        rows = summary["rows"]
        text = "; ".join(
            f"a12={r['alpha12']:g}: ee {r['ee_m']:.3g} m, elbow {r['elbow_m']:.3g} m" for r in rows
        )
        return [
            Check(
                f"[{preset}] Fig. 11: as alpha_12 rises the elbow error falls and the end-effector error "
                "rises",
                summary["elbow_decreasing"] and summary["ee_increasing"],
                text,
                "monotone trade-off; alpha_12 = 0.5 a compromise",
            )
        ]

    def figures(
        self, preset: str, runs: dict[str, Recording], summary: dict[str, Any], settings: Settings, out: Path
    ) -> list[Path]:
        """Fig. 11: both errors over time for each ``alpha_12``."""
        plt = pyplot()
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
        for k, rec in enumerate(sorted(runs.values(), key=lambda r: r.meta["alpha12"])):
            for ax, col in zip(axes, (0, 1), strict=True):
                ax.plot(
                    rec.t,
                    rec.series["error"][:, col],
                    color=f"C{k}",
                    lw=1.4,
                    label=rf"$\alpha_{{12}}$ = {rec.meta['alpha12']:g}",
                )
        for ax, what in zip(axes, ("end-effector task (1)", "elbow task (2)"), strict=True):
            ax.set_title(what, fontsize=10)
            ax.set_xlabel("time [s]")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8)
        axes[0].set_ylabel("position error norm [m]")
        fig.suptitle(
            f"Constant non-strict priorities between end effector and elbow (Fig. 11), posture below both\n"
            f"{PRESET_LABEL[preset]}",
            fontsize=10,
        )
        return [save(fig, out / f"nonstrict_{preset}_errors.png")]

    def report(self, summaries: dict[str, dict[str, Any]], settings: Settings) -> str:
        """Steady-state errors per ``alpha_12`` and preset."""
        lines = [
            "Priority matrix rows (ee, elbow, posture): `[[0, a12, 0], [1 - a12, 0, 0], [1, 1, 0]]`, held "
            f"from t = 0 for {settings.phase_duration:g} s; steady state = mean over the last "
            f"{settings.steady_window:g} s.",
            "",
            "| preset | alpha_12 | ee error [m] | elbow error [m] | posture error [rad] |",
            "|---|---|---|---|---|",
        ]
        for preset, s in summaries.items():
            for r in s["rows"]:
                lines.append(
                    f"| {preset} | {r['alpha12']:g} | {r['ee_m']:.4f} | {r['elbow_m']:.4f} | "
                    f"{r['posture_rad']:.3f} |"
                )
        return "\n".join(lines)
