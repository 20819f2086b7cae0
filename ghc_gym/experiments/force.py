"""Section 6.2 (Figs. 9 and 10): reach a table and push on it, the end-effector task rising to the top.

``KukaForce-v1``: the run starts with the elbow on top (``2>1>3``), the tool above its target and
pointing up; at :data:`SWITCH_TIME` the hierarchy moves to ``1>2>3`` (eq. 15, :data:`TRANSITION`).
The end effector then turns down, reaches the table and, once the measured force exceeds the
contact threshold, regulates the vertical force while holding the horizontal position. Reported:
impact time and peak, the force error after the impact, the settling time (last time the error
exceeds 5 % of the desired force), horizontal and elbow errors.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ghc_gym.envs import KukaForceEnv
from ghc_gym.envs.force import DESIRED_FORCE
from ghc_gym.experiments.base import Check, Experiment
from ghc_gym.experiments.common import Job, Settings
from ghc_gym.experiments.recording import Progress, Recording, record
from ghc_gym.plotting import PRESET_LABEL, plot_alphas, pyplot, save
from ghc_gym.robots import get_robot
from ghc_gym.schedules import Schedule

__all__ = ["DESIRED_FORCE", "ForceExperiment"]

SCHEDULE = "2>1>3 => 1>2>3"
#: Time of the hierarchy change [s] and its eq. 15 duration [s].
SWITCH_TIME = 1.0
TRANSITION = 2.0
#: The force error must stay below this share of the desired force from 1 s after the impact.
FORCE_TOLERANCE = 0.05
SETTLE_AFTER = 1.0
#: Largest control period of this experiment [s]: at 250 Hz the tool bounces on the stiff table.
FORCE_TIMESTEP = 0.001
#: The impact peak is the largest force within this time after the impact [s].
PEAK_WINDOW = 0.2


def _percent(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.2%}"


class ForceExperiment(Experiment):
    """Force regulation on a table: Fig. 10."""

    name = "force"
    title = "Reaching a table and pushing on it"
    section = "6.2, Figs. 9-10"

    def duration(self, settings: Settings) -> float:
        """Length of the run [s]."""
        return 7.0 if settings.quick else 10.0

    def timestep(self, settings: Settings) -> float:
        """Control period [s]: at most 1 ms even in quick runs (the impact needs it)."""
        return min(settings.timestep, FORCE_TIMESTEP)

    def schedule(self) -> Schedule:
        """``2>1>3`` until :data:`SWITCH_TIME`, then ``1>2>3``."""
        return Schedule([(0.0, "2>1>3"), (SWITCH_TIME, "1>2>3")], 3, TRANSITION)

    def jobs(self, settings: Settings) -> list[Job]:
        """One run per preset."""
        ticks = int(round(self.duration(settings) / self.timestep(settings)))
        return [Job(self.name, p, "ghc", ticks) for p in settings.presets]

    def run(self, job: Job, settings: Settings, progress: Progress | None = None) -> Recording:
        """Switch the hierarchy and push on the table."""
        force = DESIRED_FORCE[job.preset]
        env = KukaForceEnv(
            desired_force=force,
            initial_hierarchy="2>1>3",
            transition_time=TRANSITION,
            **{**settings.env_kwargs(job.preset), "timestep": self.timestep(settings)},
        )
        schedule = self.schedule()
        actions = [env.encode_action(a) for a in schedule.targets]
        ee_site = env.robot.ee_site

        def extras(e: KukaForceEnv) -> dict[str, Any]:
            p = e.sim.site_position(ee_site)
            return {
                "force": e.measured_force,  # at the recorded state
                "in_contact": float(e.tasks[0].in_contact),
                "horizontal_error": float(np.linalg.norm(p[:2] - e.target_xy)),
                "ee_z": p[2],
            }

        try:
            return record(
                env,
                lambda t: actions[schedule.phase_index(t + 1e-9)],
                self.duration(settings),
                job.key,
                meta={
                    "controller": "ghc",
                    "preset": job.preset,
                    "desired_force_n": force,
                    "contact_threshold_n": env.contact_threshold,
                    "switch_time_s": SWITCH_TIME,
                    "transition_time_s": TRANSITION,
                },
                extras=extras,
                progress=progress,
            )
        finally:
            env.close()

    def analyse(self, preset: str, runs: dict[str, Recording], settings: Settings) -> dict[str, Any]:
        """Impact, peak, force error after the impact, settling time, other task errors."""
        rec = runs["ghc"]
        f_star = rec.meta["desired_force_n"]
        force = rec.series["force"]
        t = rec.t
        limits = get_robot("kuka_lwr4").limits(preset)
        touching = np.flatnonzero(force > rec.meta["contact_threshold_n"])
        out: dict[str, Any] = {
            "preset": preset,
            "desired_force_n": f_star,
            "duration_s": self.duration(settings),
            "max_velocity_ratio": float(np.max(np.abs(rec.series["v"]) / limits.v_max)),
            "max_torque_ratio": float(np.max(np.abs(rec.series["tau"]) / limits.tau_max)),
            "torque_bound_share_after_impact": None,
            "final_horizontal_error_m": float(rec.series["horizontal_error"][-1]),
            "final_elbow_error_m": float(rec.series["error"][-1, 1]),
            "fallback_ticks": rec.meta["fallback_ticks"],
            "retried_ticks": rec.meta["retried_ticks"],
        }
        if touching.size == 0:
            return {**out, "impact_time_s": None}
        k0 = int(touching[0])
        t0 = float(t[k0])
        rel = np.abs(force - f_star) / f_star
        after = t >= t0 + SETTLE_AFTER - 1e-9
        late = np.flatnonzero((rel > FORCE_TOLERANCE) & (t >= t0))
        peak_mask = (t >= t0) & (t < t0 + PEAK_WINDOW)
        tau_ratio = np.abs(rec.series["tau"]) / limits.tau_max
        out.update(
            impact_time_s=t0,
            impact_peak_n=float(force[peak_mask].max()),
            impact_peak_ratio=float(force[peak_mask].max() / f_star),
            max_error_after_settle=float(rel[after].max()) if after.any() else None,
            settle_time_s=float(t[late[-1]] - t0) if late.size else 0.0,
            steady_force_n=float(force[t >= t[-1] - settings.steady_window].mean()),
            observed_after_settle_s=float(t[-1] - (t0 + SETTLE_AFTER)),
            torque_bound_share_after_impact=float(np.mean(tau_ratio[t >= t0].max(axis=1) > 0.999)),
        )
        return out

    def checks(self, preset: str, summary: dict[str, Any]) -> list[Check]:
        """Force error below 5 % from 1 s after the impact."""
        claim = (
            f"[{preset}] Fig. 10: from {SETTLE_AFTER:g} s after the impact the force error stays below "
            f"{FORCE_TOLERANCE:.0%} of the desired {summary['desired_force_n']:g} N"
        )
        if summary.get("impact_time_s") is None:
            return [Check(claim, False, "no contact was made")]
        err = summary["max_error_after_settle"]
        if err is None:
            return [Check(claim, False, "the run ended less than 1 s after the impact")]
        ok = err < FORCE_TOLERANCE and summary["observed_after_settle_s"] >= 1.0
        return [
            Check(
                claim,
                ok,
                f"largest error {err:.2%} over {summary['observed_after_settle_s']:.1f} s; settled "
                f"{summary['settle_time_s']:.2f} s after the impact; impact peak "
                f"{summary['impact_peak_n']:.3g} N "
                f"({summary['impact_peak_ratio']:.2f} x desired)",
                "force tracked after the contact, except an impact peak",
            )
        ]

    def figures(
        self, preset: str, runs: dict[str, Recording], summary: dict[str, Any], settings: Settings, out: Path
    ) -> list[Path]:
        """Fig. 10: priorities, horizontal and elbow errors, desired and measured force."""
        plt = pyplot()
        rec = runs["ghc"]
        fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True, height_ratios=[1, 1.2, 1.5])
        plot_alphas(axes[0], rec)
        axes[0].legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8)
        axes[1].semilogy(
            rec.t, np.maximum(rec.series["horizontal_error"], 1e-9), label="ee horizontal (1a) [m]"
        )
        axes[1].semilogy(rec.t, np.maximum(rec.series["error"][:, 1], 1e-9), label="elbow (2) [m]")
        axes[1].set_ylabel("position error norm [m]")
        axes[1].legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8)
        f_star = summary["desired_force_n"]
        axes[2].plot(rec.t, rec.series["force"], lw=1.0, label="measured")
        in_contact = rec.series["in_contact"] > 0.5
        desired = np.where(in_contact, f_star, np.nan)
        axes[2].plot(rec.t, desired, "k--", lw=1.2, label=f"desired ({f_star:g} N, once in contact)")
        axes[2].fill_between(
            rec.t,
            (1 - FORCE_TOLERANCE) * desired,
            (1 + FORCE_TOLERANCE) * desired,
            color="0.8",
            label="+-5 %",
        )
        top = 3.0 * f_star
        if summary.get("impact_time_s") is not None:
            t0 = summary["impact_time_s"]
            for ax in axes:
                ax.axvline(t0, color="C3", lw=0.8, ls=":")
                ax.axvline(t0 + SETTLE_AFTER, color="C2", lw=0.8, ls=":")
            axes[2].text(t0, 0.6 * top, "impact ", color="C3", fontsize=8, ha="right")
            axes[2].text(
                t0 + SETTLE_AFTER, 0.6 * top, f" impact + {SETTLE_AFTER:g} s", color="C2", fontsize=8
            )
            if summary["impact_peak_n"] > top:
                axes[2].annotate(
                    f"impact peak {summary['impact_peak_n']:.3g} N (off scale)",
                    xy=(t0, top),
                    xytext=(t0 + 0.4, 0.85 * top),
                    fontsize=8,
                    arrowprops={"arrowstyle": "->", "lw": 0.8},
                )
        axes[2].set_ylim(-0.05 * top, top)
        axes[2].set_ylabel("contact force [N]")
        axes[2].set_xlabel("time [s]")
        axes[2].legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8)
        for ax in axes:
            ax.axvspan(SWITCH_TIME, SWITCH_TIME + TRANSITION, color="0.93", zorder=0)
            ax.grid(True, alpha=0.3)
        axes[0].text(0.5 * SWITCH_TIME, 1.08, "2>1>3", ha="center", fontsize=9)
        axes[0].text(SWITCH_TIME + TRANSITION + 0.5, 1.08, "1>2>3", ha="left", fontsize=9)
        fig.suptitle(f"Reaching and pushing on a table, GHC (Fig. 10)\n{PRESET_LABEL[preset]}", fontsize=11)
        return [save(fig, out / f"force_{preset}.png")]

    def report(self, summaries: dict[str, dict[str, Any]], settings: Settings) -> str:
        """Impact and force-regulation figures per preset."""
        lines = [
            f"Schedule `{SCHEDULE}`: the switch starts at {SWITCH_TIME:g} s and lasts {TRANSITION:g} s. "
            "Desired "
            f"force {', '.join(f'{p} preset {f:g} N' for p, f in DESIRED_FORCE.items())} (what the torque "
            "bounds "
            "allow while the elbow and posture tasks act). Impact = first tick with a measured force above "
            "the "
            "contact threshold.",
            "",
            "| preset | f* [N] | impact [s] | peak [N] | peak / f* | settle [s] | max error from +1 s | "
            "steady force [N] | horizontal [m] | elbow [m] | max tau/tau_max |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for preset, s in summaries.items():
            if s.get("impact_time_s") is None:
                lines.append(f"| {preset} | {s['desired_force_n']:g} | no contact | | | | | | | | |")
                continue
            lines.append(
                f"| {preset} | {s['desired_force_n']:g} | {s['impact_time_s']:.3f} | "
                f"{s['impact_peak_n']:.3g} | "
                f"{s['impact_peak_ratio']:.2f} | {s['settle_time_s']:.3f} | "
                f"{_percent(s['max_error_after_settle'])} | "
                f"{s['steady_force_n']:.4g} | {s['final_horizontal_error_m']:.2e} | "
                f"{s['final_elbow_error_m']:.3f} | "
                f"{s['max_torque_ratio']:.3f} |"
            )
        return "\n".join(lines)
