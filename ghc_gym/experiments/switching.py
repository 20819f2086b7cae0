"""Section 6.1 with static targets (Figs. 2 to 5, Table 1): priority switching, GHC vs HQP.

The schedule ``3>2>1 => 1>2>3 => 2>1>3 => 1>3 => 1>2>3`` (phases of ``Settings.phase_duration``,
10 s as in the paper) is played in ``KukaPrioritySwitch-v1`` with the paper-like static targets,
three times: GHC with eq. 15 transitions of 0.005 s (Fig. 3) and 2 s (Fig. 4), and HQP, which
switches instantly (Fig. 2). Joint velocity and torque limits are on. Reported: the steady-state
error of every task in every phase (Table 1, GHC and HQP side by side with their relative gap),
the running joint-jerk integral of the three runs (Fig. 5), and the largest velocity and torque
ratios to the limits.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ghc_gym.controller import RobotModel, parse_hierarchy
from ghc_gym.controller.projector import generalized_projectors
from ghc_gym.envs import KukaPrioritySwitchEnv
from ghc_gym.experiments.base import Check, Experiment
from ghc_gym.experiments.common import Job, Settings, jerk_integral, schedule_command, steady_state
from ghc_gym.experiments.recording import Progress, Recording, record
from ghc_gym.plotting import PRESET_LABEL, mark_phases, plot_alphas, plot_errors, pyplot, save
from ghc_gym.robots import get_robot
from ghc_gym.schedules import PAPER_SCHEDULE, Schedule

__all__ = ["PAPER_TABLE1", "SwitchingExperiment", "top_tasks"]

#: Runs: controller and eq. 15 transition time [s].
VARIANTS = {"ghc_0.005s": ("ghc", 0.005), "ghc_2s": ("ghc", 2.0), "hqp": ("hqp", 0.0)}
VARIANT_LABEL = {
    "ghc_0.005s": "GHC, 0.005 s transitions",
    "ghc_2s": "GHC, 2 s transitions",
    "hqp": "HQP (instant)",
}
#: Table 1 of the paper: steady-state errors (end effector [m], elbow [m], posture [rad]).
PAPER_TABLE1 = {
    "3>2>1": {"ghc": (0.46, 0.40, 2.2e-30), "hqp": (0.46, 0.40, 2.8e-10)},
    "1>2>3": {"ghc": (1.0e-6, 0.46, 1.8), "hqp": (4.5e-7, 0.46, 1.8)},
    "2>1>3": {"ghc": (0.42, 2.6e-6, 3.0), "hqp": (0.42, 2.7e-6, 3.1)},
    "1>3": {"ghc": (3.9e-6, 0.55, 0.79), "hqp": (4.5e-6, 0.55, 0.79)},
}
#: A lower-task gap between GHC and HQP above this is explained in the report.
GAP_THRESHOLD = 0.05
#: A single tick whose summed |delta qdd| exceeds this [rad/s^2] is a spike (the median is ~2e-4).
SPIKE = 1.0
#: Largest steady-state error of a phase's top task [m or rad] accepted (the paper reaches ~1e-6).
TOP_TASK_TOLERANCE = 1e-4


def top_tasks(hierarchy: str, n_tasks: int = 3) -> list[int]:
    """Indices of the active tasks that no active task is strictly above."""
    alpha = parse_hierarchy(hierarchy, n_tasks)
    active = np.diag(alpha) < 0.5
    return [i for i in range(n_tasks) if active[i] and not np.any((alpha[i] > 0.5) & active)]


def deleted_tasks(hierarchy: str, n_tasks: int = 3) -> list[int]:
    """Indices of the deleted tasks of a hierarchy."""
    return [int(i) for i in np.flatnonzero(np.diag(parse_hierarchy(hierarchy, n_tasks)) > 0.5)]


def levels_above(hierarchy: str, task: int, n_tasks: int = 3) -> list[int]:
    """Active tasks strictly above ``task`` in ``hierarchy``."""
    alpha = parse_hierarchy(hierarchy, n_tasks)
    active = np.diag(alpha) < 0.5
    return [j for j in range(n_tasks) if j != task and active[j] and alpha[task, j] > 0.5]


def free_gradient(
    model: RobotModel, q: np.ndarray, targets: dict[str, list[float]], task: str, above: list[str]
) -> float:
    """How far a lower task is from its best error under the higher tasks, at configuration ``q``.

    ``|N J^T e| / |J^T e|`` with ``J``, ``e`` the task's Jacobian and error and ``N`` the null-space
    projector of the tasks ``above``: the share of the error's gradient that moves the higher
    tasks leave free could still follow. HQP comes to rest where it is 0 (a strict hierarchy's
    lower task is at a minimum of its error along those motions); a positive value at rest means
    the task stopped while its error could still shrink without disturbing the higher tasks.
    """
    state = model.compute(np.asarray(q, dtype=float), np.zeros(len(q)))

    def terms(name: str) -> tuple[np.ndarray, np.ndarray]:
        if name == "posture":
            return np.eye(len(q)), np.asarray(targets[name]) - q
        f = state.frame(name)
        return f.jacobian[:3], np.asarray(targets[name]) - f.position

    jac, err = terms(task)
    n = np.eye(len(q))
    if above:
        stacked = np.vstack([terms(a)[0] for a in above])
        n = n - np.linalg.pinv(stacked) @ stacked
    grad = jac.T @ err
    return float(np.linalg.norm(n @ grad) / max(np.linalg.norm(grad), 1e-300))


def _projector_jump(model: RobotModel, rec: Recording, k: int) -> float:
    """Largest change of the projectors (Algorithm 2) between the two states before tick ``k``.

    The torque of tick ``k`` was computed at the state recorded after tick ``k - 1``; its
    projectors are compared with those of the tick before, at the priorities of each.
    """
    if k < 2:
        return 0.0
    names = rec.meta["task_names"]
    nt = len(names)
    out = []
    for j in (k - 2, k - 1):
        q = rec.series["q"][j]
        state = model.compute(q, np.zeros(q.size))
        rows = [np.eye(q.size) if n == "posture" else state.frame(n).jacobian[:3] for n in names]
        dims = tuple(x.shape[0] for x in rows)
        alpha = rec.series["alpha"][j + 1].reshape(nt, nt)
        out.append(generalized_projectors(np.vstack(rows), alpha, dims))
    return float(np.abs(out[1] - out[0]).max())


class SwitchingExperiment(Experiment):
    """Priority switching with static targets: Table 1 and Figs. 2 to 5."""

    name = "switching"
    title = "Priority switching with static targets"
    section = "6.1, Figs. 2-5, Table 1"

    def schedule(self, settings: Settings, transition: float) -> Schedule:
        """The paper's schedule with the settings' phase duration."""
        return Schedule.paper(settings.phase_duration, transition)

    def jobs(self, settings: Settings) -> list[Job]:
        """Three runs per preset."""
        ticks = int(round(5 * settings.phase_duration / settings.timestep))
        return [Job(self.name, p, v, ticks) for p in settings.presets for v in VARIANTS]

    def run(self, job: Job, settings: Settings, progress: Progress | None = None) -> Recording:
        """Play the schedule with the variant's controller and transition time."""
        controller, transition = VARIANTS[job.variant]
        schedule = self.schedule(settings, transition)
        env = KukaPrioritySwitchEnv(
            targets="paper",
            phase_duration=settings.phase_duration,
            initial_hierarchy="3>2>1",
            controller=controller,
            transition_time=transition,
            **settings.env_kwargs(job.preset),
        )
        try:
            rec = record(
                env,
                schedule_command(env, schedule),
                5 * settings.phase_duration,
                job.key,
                meta={"controller": controller, "transition_time_s": transition, "preset": job.preset},
                progress=progress,
            )
        finally:
            env.close()
        rec.meta["targets"] = {t.name: t.target.tolist() for t in env.tasks}
        return rec

    # ------------------------------------------------------------------ analysis
    def analyse(self, preset: str, runs: dict[str, Recording], settings: Settings) -> dict[str, Any]:
        """Table 1 rows, jerk integrals, limit ratios."""
        schedule = self.schedule(settings, 0.0)
        env_limits = get_robot("kuka_lwr4").limits(preset)
        names = runs["hqp"].meta["task_names"]
        phases = []
        seen: set[str] = set()
        for k, label in enumerate(schedule.labels):
            stop = (k + 1) * settings.phase_duration
            values = {v: steady_state(r, "error", stop, settings.steady_window) for v, r in runs.items()}
            # Still decaying: the mean over the window's first tenth exceeds its last tenth by 10 %.
            tenth = settings.steady_window / 10
            decay = {
                v: steady_state(r, "error", stop - settings.steady_window + tenth, tenth)
                / np.maximum(steady_state(r, "error", stop, tenth), 1e-300)
                for v, r in runs.items()
            }
            paper = PAPER_TABLE1.get(label, {}) if label not in seen else {}  # first occurrence only
            seen.add(label)
            tops = top_tasks(label)
            deleted = deleted_tasks(label)
            tasks = []
            for i, name in enumerate(names):
                ghc, hqp = float(values["ghc_0.005s"][i]), float(values["hqp"][i])
                tasks.append(
                    {
                        "task": name,
                        "ghc": ghc,
                        "ghc_2s": float(values["ghc_2s"][i]),
                        "hqp": hqp,
                        "decaying": {v: bool(decay[v][i] > 1.1) for v in runs},
                        "relative_gap": (ghc - hqp) / hqp if hqp > 0 else float("nan"),
                        "role": "top" if i in tops else ("deleted" if i in deleted else "lower"),
                        "above": [names[j] for j in levels_above(label, i)],
                        "below": [
                            names[j]
                            for j in range(len(names))
                            if j not in deleted and i in levels_above(label, j)
                        ],
                        "paper_ghc": paper.get("ghc", (None,) * 3)[i],
                        "paper_hqp": paper.get("hqp", (None,) * 3)[i],
                    }
                )
            phases.append({"phase": k + 1, "hierarchy": label, "end_s": stop, "tasks": tasks})
        model = get_robot("kuka_lwr4").robot_model(preset)
        jerk = {v: float(jerk_integral(r.series["qacc"])[-1]) for v, r in runs.items()}
        # Jerk gathered around the hierarchy changes (0.5 s before to 3 s after each), and elsewhere.
        near = {}
        spikes = {}
        for v, r in runs.items():
            cum = jerk_integral(r.series["qacc"])
            total = 0.0
            around = r.window(0.0, 3.0)  # the start from rest, like a change
            for t0 in schedule.times[1:]:
                m = r.window(t0 - 0.5, t0 + 3.0)
                total += float(cum[m][-1] - cum[m][0])
                around |= m
            near[v] = total
            # Away from the changes: single-tick jumps of the accelerations above SPIKE [rad/s^2].
            steps = np.diff(cum, prepend=0.0)
            off = ~around & (steps > SPIKE)
            spikes[v] = {
                "ticks": int(off.sum()),
                "jerk": float(steps[off].sum()),
                "times_s": [round(float(x), 4) for x in r.t[off][:20]],
                "rank_flips": sum(_projector_jump(model, r, int(k)) > 0.1 for k in np.flatnonzero(off)[:20]),
            }
        limits = {
            v: {
                "max_velocity_ratio": float(np.max(np.abs(r.series["v"]) / env_limits.v_max)),
                "max_torque_ratio": float(np.max(np.abs(r.series["tau"]) / env_limits.tau_max)),
                "max_slack": float(r.series["slack"].max()),
                "fallback_ticks": r.meta["fallback_ticks"],
                "retried_ticks": r.meta["retried_ticks"],
            }
            for v, r in runs.items()
        }
        top = {
            v: max(t[v] for p in phases for t in p["tasks"] if t["role"] == "top")
            for v in ("ghc", "ghc_2s", "hqp")
        }
        gaps = [
            {"phase": p["phase"], "hierarchy": p["hierarchy"], "end_s": p["end_s"], **t}
            for p in phases
            for t in p["tasks"]
            if t["role"] != "top" and abs(t["relative_gap"]) > GAP_THRESHOLD
        ]
        for g in gaps:
            if g["role"] != "lower":
                continue
            for v in ("ghc_0.005s", "hqp"):
                r = runs[v]
                last = np.flatnonzero(r.window(g["end_s"] - settings.steady_window, g["end_s"]))[-1]
                g[f"free_gradient_{v}"] = free_gradient(
                    model, r.series["q"][last], r.meta["targets"], g["task"], g["above"]
                )
        # Phases whose top task stays on top across the change (the elbow's re-insertion under the
        # end effector): how much the change disturbs the top task, and whether a bound binds.
        kept = []
        for k in range(1, len(schedule.labels)):
            top_k = top_tasks(schedule.labels[k])
            if top_k != top_tasks(schedule.labels[k - 1]):
                continue
            t0, t1 = schedule.times[k], schedule.times[k] + settings.phase_duration
            entry = {"phase": k + 1, "hierarchy": schedule.labels[k], "task": names[top_k[0]]}
            for v, r in runs.items():
                m = np.flatnonzero(r.window(t0, t1))
                k_peak = m[np.argmax(r.series["error"][m, top_k[0]])]
                t_peak = r.t[k_peak]
                # Bounds in the half second that led to the peak (and the tick after it).
                lead = r.window(t_peak - 0.5, t_peak + 2 * settings.timestep)
                entry[v] = {
                    "peak_error": float(r.series["error"][k_peak, top_k[0]]),
                    "peak_time_s": float(t_peak),
                    "error_before": float(r.series["error"][r.window(t0 - 0.1, t0), top_k[0]].mean()),
                    "max_velocity_ratio": float(np.max(np.abs(r.series["v"][lead]) / env_limits.v_max)),
                    "max_torque_ratio": float(np.max(np.abs(r.series["tau"][lead]) / env_limits.tau_max)),
                    "joints_at_velocity_bound": [
                        int(j + 1)
                        for j in np.flatnonzero(
                            np.max(np.abs(r.series["v"][lead]) / env_limits.v_max, axis=0) > 0.999
                        )
                    ],
                }
            kept.append(entry)
        return {
            "preset": preset,
            "top_task_kept": kept,
            "phase_duration_s": settings.phase_duration,
            "steady_window_s": settings.steady_window,
            "phases": phases,
            "top_task_max_error": top,
            "gaps_above_threshold": gaps,
            "jerk_integral": jerk,
            "jerk_near_switches": near,
            "jerk_spikes_away_from_switches": spikes,
            "limits": limits,
        }

    def checks(self, preset: str, summary: dict[str, Any]) -> list[Check]:
        """Top-task errors below 1e-4; the jerk orderings of Fig. 5."""
        top = summary["top_task_max_error"]
        jerk = summary["jerk_integral"]
        near = summary["jerk_near_switches"]
        return [
            Check(
                f"[{preset}] Table 1: every phase's top task has a steady-state error < "
                f"{TOP_TASK_TOLERANCE:g} "
                "(GHC and HQP)",
                max(top["ghc"], top["hqp"]) < TOP_TASK_TOLERANCE,
                f"largest: GHC {top['ghc']:.2g}, HQP {top['hqp']:.2g}",
                "~1e-6 (4.5e-7 to 3.9e-6)",
            ),
            Check(
                f"[{preset}] Fig. 5: joint-jerk integral of GHC with 2 s transitions below GHC 0.005 s and "
                "HQP",
                jerk["ghc_2s"] < jerk["ghc_0.005s"] and jerk["ghc_2s"] < jerk["hqp"],
                f"GHC 2 s {jerk['ghc_2s']:.4g}, GHC 0.005 s {jerk['ghc_0.005s']:.4g}, HQP {jerk['hqp']:.4g} "
                "rad/s^2",
                "GHC slow < GHC fast < HQP",
            ),
            Check(
                f"[{preset}] Fig. 5, around the hierarchy changes (0.5 s before to 3 s after): GHC with "
                "0.005 s transitions below HQP",
                near["ghc_0.005s"] < near["hqp"],
                f"GHC 0.005 s {near['ghc_0.005s']:.4g}, HQP {near['hqp']:.4g} rad/s^2 (whole run: "
                f"{jerk['ghc_0.005s']:.4g} and {jerk['hqp']:.4g})",
                "GHC fast < HQP",
            ),
        ]

    # ------------------------------------------------------------------ figures
    def figures(
        self, preset: str, runs: dict[str, Recording], summary: dict[str, Any], settings: Settings, out: Path
    ) -> list[Path]:
        """Figs. 2, 3, 4 (alphas and errors) and 5 (jerk)."""
        plt = pyplot()
        paths = []
        end = 5 * settings.phase_duration
        for variant, rec in runs.items():
            schedule = self.schedule(settings, VARIANTS[variant][1])
            if variant == "hqp":
                fig, ax = plt.subplots(figsize=(10, 4.2))
                axes = [ax]
            else:
                fig, axes = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True, height_ratios=[1, 2])
                plot_alphas(axes[0], rec)
                axes[0].legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8)
            plot_errors(axes[-1], rec)
            axes[-1].legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8)
            for ax in axes:
                mark_phases(ax, schedule, label=ax is axes[0], end=end)
            axes[-1].set_xlabel("time [s]")
            fig.suptitle(
                f"Task errors with static targets, {VARIANT_LABEL[variant]}\n{PRESET_LABEL[preset]}",
                fontsize=11,
            )
            paths.append(save(fig, out / f"switching_{preset}_{variant}.png"))
        fig, ax = plt.subplots(figsize=(10, 4.2))
        for variant, rec in runs.items():
            ax.plot(rec.t, jerk_integral(rec.series["qacc"]), lw=1.5, label=VARIANT_LABEL[variant])
        mark_phases(ax, self.schedule(settings, 0.0), end=end)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(r"$\sum_j \int_0^t |\dddot q_j|\,dt$ [rad/s$^2$]")
        ax.set_title(f"Integral of absolute joint jerk (Fig. 5)\n{PRESET_LABEL[preset]}", fontsize=11, pad=18)
        ax.legend(loc="upper left")
        ax.grid(True, alpha=0.3)
        paths.append(save(fig, out / f"switching_{preset}_jerk.png"))
        return paths

    # ------------------------------------------------------------------ report
    def report(self, summaries: dict[str, dict[str, Any]], settings: Settings) -> str:
        """Table 1 analogue per preset, the gaps and their explanation, jerk and limits."""
        lines = [
            f"Schedule `{PAPER_SCHEDULE}`, {settings.phase_duration:g} s phases, static paper-like targets, "
            f"joint velocity and torque limits on. Steady state = mean error over the last "
            f"{settings.steady_window:g} s of a phase. GHC = the run with 0.005 s transitions (the 2 s run "
            "in its own column); gap = (GHC - HQP) / HQP, not given for the top task (both are at "
            "their targets to within what the phase length allows). A value marked ' (dec.)' is still "
            "decaying over the window (its first tenth exceeds its last by more than 10 %): for the "
            "top tasks with kp = 30 s^-2, kd = 20 s^-1 the slow pole is at -1.6 s^-1, so their values "
            "are set by the phase length (a longer phase gives smaller ones, down to the ~1e-7 floor of "
            "the regularisation, `benchmarks/steady_state.py`). Task 1: end effector [m], 2: elbow [m], "
            "3: posture [rad]. Roles: **top** = no active task above it, *del.* = deleted. The paper's "
            "values are given at the first occurrence of a hierarchy.",
            "",
        ]
        for preset, s in summaries.items():
            lines += [f"#### Table 1 analogue, {PRESET_LABEL[preset]}", ""]
            lines += [
                "| phase | hierarchy | task | role | GHC | GHC 2 s | HQP | gap | paper GHC | paper HQP |",
                "|---|---|---|---|---|---|---|---|---|---|",
            ]
            for p in s["phases"]:
                for i, t in enumerate(p["tasks"]):
                    role = {"top": "**top**", "deleted": "*del.*", "lower": "lower"}[t["role"]]
                    paper_g = "" if t["paper_ghc"] is None else f"{t['paper_ghc']:.2g}"
                    paper_h = "" if t["paper_hqp"] is None else f"{t['paper_hqp']:.2g}"
                    dec = {v: " (dec.)" if flag else "" for v, flag in t["decaying"].items()}
                    gap = "" if t["role"] == "top" else f"{t['relative_gap']:+.1%}"
                    lines.append(
                        f"| {p['phase']} | {p['hierarchy']} | {i + 1} | {role} | "
                        f"{t['ghc']:.2e}{dec['ghc_0.005s']} | {t['ghc_2s']:.2e}{dec['ghc_2s']} | "
                        f"{t['hqp']:.2e}{dec['hqp']} | {gap} | {paper_g} | {paper_h} |"
                    )
            jerk = s["jerk_integral"]
            near = s["jerk_near_switches"]
            spk = s["jerk_spikes_away_from_switches"]
            lines += [
                "",
                "Joint-jerk integral at the end of the run (Fig. 5) [rad/s^2], and the part gathered from "
                "0.5 s before to 3 s after each hierarchy change:",
                "",
                "| run | total | near changes | spikes away from the changes | max v / v_max | "
                "max tau / tau_max | QP retries | fallbacks |",
                "|---|---|---|---|---|---|---|---|",
            ]
            for v in VARIANTS:
                lim = s["limits"][v]
                lines.append(
                    f"| {VARIANT_LABEL[v]} | {jerk[v]:.4g} | {near[v]:.4g} | "
                    f"{spk[v]['ticks']} ticks, {spk[v]['jerk']:.4g} "
                    f"(rank flips: {spk[v]['rank_flips']} of the first {min(spk[v]['ticks'], 20)}) | "
                    f"{lim['max_velocity_ratio']:.4f} | "
                    f"{lim['max_torque_ratio']:.4f} | {lim['retried_ticks']} | {lim['fallback_ticks']} |"
                )
            lines += [
                "",
                f"Spikes: single ticks whose summed |delta q''| exceeds {SPIKE:g} rad/s^2 (the median tick: "
                "~2e-4) away from the changes and the start; *rank flips* = those at which the projectors "
                "of Algorithm 2, recomputed from the recorded states, jump by more than 0.1 between the "
                "two states before the spike. They come from the rank decisions of Algorithm 1. A middle "
                "task that cannot reach its target comes to rest where its error is orthogonal to every "
                "motion the higher tasks leave it; for the elbow, which moves in the two tangential "
                "directions of a sphere around joint 2, that means the stacked end-effector + elbow "
                "Jacobian loses a rank there. Its smallest singular value falls towards 0 as the elbow "
                "converges and crosses the threshold eps = 1e-6: a basis direction then enters or leaves "
                "the projectors at once and the torques jump for a tick. HQP builds its null spaces "
                "from the same basis.",
                "",
                *self._gap_notes(s),
                "",
                *self._kept_notes(s),
                "",
            ]
        return "\n".join(lines)

    def _kept_notes(self, s: dict[str, Any]) -> list[str]:
        out = []
        for e in s["top_task_kept"]:
            out += [
                f"Phase {e['phase']} `{e['hierarchy']}` keeps {e['task']} on top: how much the change (the "
                "insertion of the elbow below it) disturbs it. A joint at its velocity or torque bound "
                "explains a large peak: the bound is shared by every level, so once a lower task has "
                "driven a joint there, the top task cannot use that joint either; without an active "
                "bound the peak comes from the regularisation w_r of the fast-moving arm (and, for "
                "GHC, the non-strict priorities during the transition).",
                "",
                "| run | error before [m] | peak in phase [m] | max v/v_max | max tau/tau_max |",
                "|---|---|---|---|---|",
            ]
            for v in VARIANTS:
                x = e[v]
                out.append(
                    f"| {VARIANT_LABEL[v]} | {x['error_before']:.2e} | {x['peak_error']:.2e} | "
                    f"{x['max_velocity_ratio']:.3f} | {x['max_torque_ratio']:.3f} |"
                )
        return out

    def _gap_notes(self, s: dict[str, Any]) -> list[str]:
        gaps = s["gaps_above_threshold"]
        if not gaps:
            return ["No lower or deleted task differs by more than 5 % between GHC and HQP."]
        out = [
            f"Gaps above {GAP_THRESHOLD:.0%} (lower and deleted tasks), and why. Eq. 13 evaluates each "
            "task's cost on its own variable q''_i, while the arm performs the projected P_i q''_i: "
            "nothing makes the performed task acceleration the desired one, i.e. GHC does not "
            "compensate what the higher tasks' projectors do to a lower task. HQP does (each level "
            "is solved given the higher ones), so its lower task comes to rest at a minimum of its error "
            "along the motions the higher tasks leave free, and GHC's may stop before it. The column "
            "*free gradient* measures it at the end of the phase: |N J^T e| / |J^T e| (N: null space "
            "of the higher tasks; 0 = nothing left to gain without disturbing them). The lowest task "
            "(posture, J = I) is at its minimum under both controllers; its gap follows from where the "
            "task above it settled. Where a controller settles also depends on the path (the earlier "
            "phases): the arm is redundant and a lower task has several local minima.",
            "",
            "| phase | hierarchy | task | GHC | HQP | gap | free gradient, GHC | free gradient, HQP | why |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for g in gaps:
            if g["role"] == "deleted":
                why = "deleted: nothing controls it"
                fg = ("", "")
            else:
                fg = (f"{g['free_gradient_ghc_0.005s']:.3f}", f"{g['free_gradient_hqp']:.3f}")
                if not g["below"]:
                    why = f"lowest task: follows from where {', '.join(g['above'])} settled"
                elif g["free_gradient_ghc_0.005s"] > 2 * g["free_gradient_hqp"]:
                    why = "GHC stops short of the minimum under the higher tasks (eq. 13)"
                else:
                    why = "another local minimum (path-dependent)"
            out.append(
                f"| {g['phase']} | `{g['hierarchy']}` | {g['task']} | {g['ghc']:.3g} | {g['hqp']:.3g} | "
                f"{g['relative_gap']:+.1%} | {fg[0]} | {fg[1]} | {why} |"
            )
        return out
