"""Section 6.1 with a moving end-effector target (Figs. 6 to 8): a lemniscate under priority switching.

The schedule of the static experiment is played in ``KukaLemniscate-v1`` (end effector on a
lemniscate of period 2 pi s, kp = 100, kd = 20; static elbow and posture targets) with GHC and 2 s
eq. 15 transitions. Reported: the desired and actual paths (Fig. 6), the task errors (Fig. 7), the
joint velocities and torques against their limits (Fig. 8) with the largest ratios, and the
end-effector tracking error while it is the top task.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ghc_gym.envs import KukaLemniscateEnv
from ghc_gym.envs.lemniscate import lemniscate
from ghc_gym.experiments.base import Check, Experiment
from ghc_gym.experiments.common import Job, Settings, schedule_command
from ghc_gym.experiments.recording import Progress, Recording, record
from ghc_gym.experiments.switching import top_tasks
from ghc_gym.plotting import PRESET_LABEL, mark_phases, plot_errors, pyplot, save
from ghc_gym.robots import get_robot
from ghc_gym.schedules import PAPER_SCHEDULE, Schedule

__all__ = ["LemniscateExperiment"]

#: Eq. 15 transition time of the run [s] (the paper does not state it for this experiment).
TRANSITION = 2.0
#: Tolerance on the limit ratios: the bounds are QP constraints met to the solver's accuracy.
LIMIT_TOLERANCE = 1e-6


class LemniscateExperiment(Experiment):
    """Lemniscate tracking under the section 6.1 schedule: Figs. 6 to 8."""

    name = "lemniscate"
    title = "Lemniscate tracking under priority switching"
    section = "6.1, Figs. 6-8"

    def schedule(self, settings: Settings) -> Schedule:
        """The paper's schedule with the settings' phase duration and 2 s transitions."""
        return Schedule.paper(settings.phase_duration, TRANSITION)

    def jobs(self, settings: Settings) -> list[Job]:
        """One GHC run per preset."""
        ticks = int(round(5 * settings.phase_duration / settings.timestep))
        return [Job(self.name, p, "ghc", ticks) for p in settings.presets]

    def run(self, job: Job, settings: Settings, progress: Progress | None = None) -> Recording:
        """Play the schedule while the end effector tracks the lemniscate."""
        env = KukaLemniscateEnv(
            targets="paper",
            phase_duration=settings.phase_duration,
            initial_hierarchy="3>2>1",
            transition_time=TRANSITION,
            **settings.env_kwargs(job.preset),
        )
        ee_site = env.robot.ee_site

        def extras(e: KukaLemniscateEnv) -> dict[str, np.ndarray]:
            # The point of the path at the time of the recorded state.
            return {
                "ee": e.sim.site_position(ee_site),
                "ee_target": lemniscate(e.time, e.center, e.size, e.period)[0],
            }

        try:
            rec = record(
                env,
                schedule_command(env, self.schedule(settings)),
                5 * settings.phase_duration,
                job.key,
                meta={
                    "controller": "ghc",
                    "transition_time_s": TRANSITION,
                    "preset": job.preset,
                    "center_m": env.center.tolist(),
                    "size_m": env.size,
                    "period_s": env.period,
                },
                extras=extras,
                progress=progress,
            )
        finally:
            env.close()
        rec.columns.update({"ee": ["x", "y", "z"], "ee_target": ["x", "y", "z"]})
        # The end-effector error against the path at the time of the position (as the env's own).
        rec.series["error"][:, 0] = np.linalg.norm(rec.series["ee"] - rec.series["ee_target"], axis=1)
        return rec

    def analyse(self, preset: str, runs: dict[str, Recording], settings: Settings) -> dict[str, Any]:
        """Limit ratios (overall and per joint) and tracking errors per phase."""
        rec = runs["ghc"]
        limits = get_robot("kuka_lwr4").limits(preset)
        v_ratio = np.abs(rec.series["v"]) / limits.v_max
        tau_ratio = np.abs(rec.series["tau"]) / limits.tau_max
        schedule = self.schedule(settings)
        phases = []
        for k, label in enumerate(schedule.labels):
            # The second half of each phase: after the transition and the convergence to the path.
            start = (k + 0.5) * settings.phase_duration
            mask = rec.window(start, (k + 1) * settings.phase_duration)
            err = rec.series["error"][mask]
            phases.append(
                {
                    "phase": k + 1,
                    "hierarchy": label,
                    "ee_on_top": 0 in top_tasks(label),
                    "window_s": [start, (k + 1) * settings.phase_duration],
                    "ee_rms_m": float(np.sqrt(np.mean(err[:, 0] ** 2))),
                    "ee_max_m": float(err[:, 0].max()),
                    "elbow_rms_m": float(np.sqrt(np.mean(err[:, 1] ** 2))),
                    "posture_rms_rad": float(np.sqrt(np.mean(err[:, 2] ** 2))),
                    "velocity_bound_share": float(np.mean(v_ratio[mask].max(axis=1) > 0.999)),
                    "torque_bound_share": float(np.mean(tau_ratio[mask].max(axis=1) > 0.999)),
                }
            )
        return {
            "preset": preset,
            "transition_time_s": TRANSITION,
            "velocity_limit_rad_s": limits.v_max.tolist(),
            "torque_limit_nm": limits.tau_max.tolist(),
            "max_velocity_ratio": float(v_ratio.max()),
            "max_torque_ratio": float(tau_ratio.max()),
            "max_velocity_ratio_per_joint": v_ratio.max(axis=0).tolist(),
            "max_torque_ratio_per_joint": tau_ratio.max(axis=0).tolist(),
            "max_slack": float(rec.series["slack"].max()),
            "fallback_ticks": rec.meta["fallback_ticks"],
            "retried_ticks": rec.meta["retried_ticks"],
            "phases": phases,
            "ee_max_error_on_top_m": max(p["ee_max_m"] for p in phases if p["ee_on_top"]),
        }

    def checks(self, preset: str, summary: dict[str, Any]) -> list[Check]:
        """Velocities and torques within their limits."""
        v, tau = summary["max_velocity_ratio"], summary["max_torque_ratio"]
        return [
            Check(
                f"[{preset}] Fig. 8: joint velocities and torques never exceed their limits",
                v <= 1 + LIMIT_TOLERANCE and tau <= 1 + LIMIT_TOLERANCE,
                f"largest |v|/v_max {v:.6f}, |tau|/tau_max {tau:.6f}",
                "limits respected (1.2 rad/s, 1.5 N m)",
            )
        ]

    def figures(
        self, preset: str, runs: dict[str, Recording], summary: dict[str, Any], settings: Settings, out: Path
    ) -> list[Path]:
        """Figs. 6 (paths), 7 (errors) and 8 (velocities and torques with limits)."""
        plt = pyplot()
        rec = runs["ghc"]
        schedule = self.schedule(settings)
        end = 5 * settings.phase_duration
        paths = []
        # Fig. 6: y-z plane (the lemniscate's plane).
        fig, ax = plt.subplots(figsize=(7, 5))
        ee, target = rec.series["ee"], rec.series["ee_target"]
        on_top = np.zeros(rec.t.size, dtype=bool)
        for p in summary["phases"]:
            if p["ee_on_top"]:
                on_top |= rec.window(*p["window_s"])
        ax.plot(ee[~on_top, 1], ee[~on_top, 2], ".", ms=1, color="C1", alpha=0.3, label="actual, other times")
        ax.plot(
            ee[on_top, 1],
            ee[on_top, 2],
            ".",
            ms=1.5,
            color="C0",
            label="actual, ee on top (2nd half of phase)",
        )
        ax.plot(target[:, 1], target[:, 2], "k--", lw=1.0, zorder=5, label="desired")
        ax.set_xlabel("y [m]")
        ax.set_ylabel("z [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(
            f"End-effector path in the plane x = {rec.meta['center_m'][0]:g} m (Fig. "
            f"6)\n{PRESET_LABEL[preset]}",
            fontsize=10,
        )
        ax.legend(loc="upper right", fontsize=8, markerscale=6)
        ax.grid(True, alpha=0.3)
        paths.append(save(fig, out / f"lemniscate_{preset}_path.png"))
        # Fig. 7: errors.
        fig, ax = plt.subplots(figsize=(10, 4.2))
        plot_errors(ax, rec)
        mark_phases(ax, schedule, end=end)
        ax.set_xlabel("time [s]")
        ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8)
        ax.set_title(
            "Task errors, end effector on a lemniscate, GHC 2 s transitions (Fig. "
            f"7)\n{PRESET_LABEL[preset]}",
            fontsize=10,
            pad=18,
        )
        paths.append(save(fig, out / f"lemniscate_{preset}_errors.png"))
        # Fig. 8: velocities and torques; raw with the uniform paper limits, else ratios to the limits.
        uniform = preset == "paper"
        v_lim = np.array(summary["velocity_limit_rad_s"])
        t_lim = np.array(summary["torque_limit_nm"])
        fig, axes = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
        for ax, key, lim, what, unit in (
            (axes[0], "v", v_lim, "joint velocity", "rad/s"),
            (axes[1], "tau", t_lim, "joint torque", "N m"),
        ):
            values = rec.series[key] if uniform else rec.series[key] / lim
            for j in range(values.shape[1]):
                ax.plot(rec.t, values[:, j], lw=0.9, label=f"j{j + 1}")
            bound = lim[0] if uniform else 1.0
            ax.axhline(bound, color="k", ls="--", lw=1.0, label="limits")
            ax.axhline(-bound, color="k", ls="--", lw=1.0)
            ax.set_ylabel(f"{what} [{unit}]" if uniform else f"{what} / its limit [-]")
            ax.grid(True, alpha=0.3)
            mark_phases(ax, schedule, label=ax is axes[0], end=end)
        axes[0].legend(loc="center left", bbox_to_anchor=(1.0, 0.0), fontsize=8)
        axes[1].set_xlabel("time [s]")
        fig.suptitle(
            f"Joint velocities and torques against their limits (Fig. 8)\n{PRESET_LABEL[preset]}", fontsize=11
        )
        paths.append(save(fig, out / f"lemniscate_{preset}_limits.png"))
        return paths

    def report(self, summaries: dict[str, dict[str, Any]], settings: Settings) -> str:
        """Limit ratios and tracking errors per preset."""
        lines = [
            f"Schedule `{PAPER_SCHEDULE}`, {settings.phase_duration:g} s phases, GHC with {TRANSITION:g} s "
            "transitions (the paper does not give this experiment's transition time), end effector on a "
            "lemniscate of period 2 pi s in the vertical plane x = 0.45 m (half-width 0.2 m, kp = 100, "
            "kd = 20). Errors over the second half of each phase (after the transition and the convergence).",
            "",
            "| preset | max v/v_max | max tau/tau_max | max slack | ee RMS, ee on top [m] | "
            "ee max, ee on top [m] |",
            "|---|---|---|---|---|---|",
        ]
        for preset, s in summaries.items():
            on_top = [p for p in s["phases"] if p["ee_on_top"]]
            rms = max(p["ee_rms_m"] for p in on_top)
            lines.append(
                f"| {preset} | {s['max_velocity_ratio']:.6f} | {s['max_torque_ratio']:.6f} | "
                f"{s['max_slack']:.1e} | {rms:.2e} | {s['ee_max_error_on_top_m']:.2e} |"
            )
        lines += [
            "",
            "Per phase (errors RMS; share of ticks with a joint at its velocity or torque bound):",
            "",
        ]
        lines += [
            "| preset | phase | hierarchy | ee [m] | elbow [m] | posture [rad] | at v bound | at tau bound |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for preset, s in summaries.items():
            for p in s["phases"]:
                lines.append(
                    f"| {preset} | {p['phase']} | {p['hierarchy']} | {p['ee_rms_m']:.2e} | "
                    f"{p['elbow_rms_m']:.2e} | "
                    f"{p['posture_rms_rad']:.2e} | {p['velocity_bound_share']:.0%} | "
                    f"{p['torque_bound_share']:.0%} |"
                )
        return "\n".join(lines)
