"""The Markdown report of a reproduction run: checks, tables, figures and the differences from the paper."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["DIFFERENCES", "write_report"]

#: Why our figures differ from the paper's, whatever the run (the report adds the measured gaps).
DIFFERENCES = """\
- **Robot model.** The paper's LWR model (Arboris-Python) is not published; ours is the ghc_gym
  MJCF of the KUKA LWR 4+ (public kinematics, datasheet limits, estimated link inertias). Masses
  and inertias change the torques needed, hence which bound binds and how fast tasks converge
  under 1.5 N m.
- **Targets.** The paper does not give its static targets (only their outcome: in `3>2>1` the
  end effector stays 0.46 m and the elbow 0.40 m from theirs). Ours are chosen the same way
  (each reachable alone, mutually conflicting), so the lower tasks' steady-state errors differ
  from Table 1 in value, not in kind.
- **Simulator and solver.** MuJoCo (semi-implicit Euler, soft contacts) instead of Arboris-Python;
  piqp (or the solver chosen) instead of CasADi's QP solver. The top tasks' residual errors are set
  by the solver tolerance and the regularisation (w_r = 0.01 as in the paper), ~1e-7 here against
  ~1e-6 there.
- **HQP, and the lower tasks of Table 1.** Ours is a cascade of QPs in which each level keeps the
  optima of the higher ones through a null-space parametrisation, with the same limits and the
  same regularisation; the paper's HQP (Escande et al.) solves the same hierarchy with a dedicated
  solver. Both are strict, so the top tasks agree. The paper's Table 1 shows equal lower-task errors
  for GHC and HQP; ours differ by up to ~50 % on the middle task of a phase (GHC worse) and ~17 %
  on the posture (GHC better), for the measured reason given under the table: eq. 13 does not
  compensate the higher tasks' projection of a lower task, so GHC's middle task stops before the
  minimum HQP reaches. With the paper's (unpublished) targets the two minima may simply have
  been closer.
- **Contact.** The table is a MuJoCo box with soft contact; the impact peak depends on its contact
  parameters and on the approach speed. The force task is a PI law on the measured force, mapped
  through eq. 3; since the measured normal force enters the equation of motion, the PI only adds a
  correction, with a proportional gain of 0.15 (a stiff contact makes the force follow the command
  within a tick, amplified ~9 times at the first contact here: a larger gain chatters). The
  friction force is kept out of the equation of motion (the controller would cancel it until the
  tip slides). The paper gives neither its force gains nor its desired force.
- **Timing.** GHC and HQP are compared on the same engine, the reference one (Python + NumPy +
  Pinocchio's Python bindings + a compiled QP solver, on one core of this machine; HQP has no
  compiled engine), against the paper's C++ on "a standard Linux PC" of its time: the absolute
  numbers compare implementations and machines, not only formulations. The reference engine
  solves eq. 13 as it stands, a QP over the ``nt n`` per-task accelerations, as the paper's
  implementation did. ghc_gym's compiled engine (GHC only) is ~10x faster on the KUKA
  (``benchmarks/controller.py``).
"""


def _checks_table(summary: Mapping[str, Any]) -> list[str]:
    lines = ["| | claim | ours | paper |", "|---|---|---|---|"]
    for exp in summary["experiments"].values():
        for c in exp["checks"]:
            mark = "pass" if c["passed"] else "**FAIL**"
            lines.append(f"| {mark} | {c['claim']} | {c['reached']} | {c['paper']} |")
    return lines


def write_report(
    path: Path, summary: Mapping[str, Any], sections: Mapping[str, str], experiments: Mapping[str, Any]
) -> None:
    """Write ``report.md``.

    Args:
        path: file to write.
        summary: the content of ``results.json``.
        sections: Markdown of each experiment's tables, by name.
        experiments: the experiment objects, by name (for titles).
    """
    s = summary["settings"]
    m = summary["machine"]
    n_checks = sum(len(e["checks"]) for e in summary["experiments"].values())
    n_pass = sum(c["passed"] for e in summary["experiments"].values() for c in e["checks"])
    lines = [
        "# ghc_gym: the paper's experiments reproduced",
        "",
        "Liu, Tan and Padois, *Generalized hierarchical control*: sections 6.1, 6.2, 6.3 and 7, on the "
        "ghc_gym KUKA LWR 4+ in MuJoCo. Every experiment runs under the `paper` preset (gravity off, "
        "|v| <= 1.2 rad/s, |tau| <= 1.5 N m, as in the paper) and the `real` preset (gravity on, datasheet "
        "limits).",
        "",
        f"Settings: {'quick run (shortened), ' if s['quick'] else ''}control and simulation at "
        f"{1 / s['timestep']:g} Hz, {s['phase_duration']:g} s phases, "
        + (
            f"solver {s['solver']} (every controller on the reference engine)"
            if s["solver"]
            else "GHC on the compiled engine, HQP and the weighted QP on the reference engine (piqp)"
        )
        + ", steady state "
        "over "
        f"the last {s['steady_window']:g} s of a phase. Machine: {m['cpu']}, {m['cores']} cores, Python "
        f"{m['python']}. Wall time {summary['wall_time_s']:.0f} s.",
        "",
        f"## Checks: {n_pass} of {n_checks} pass",
        "",
        *_checks_table(summary),
        "",
    ]
    for name, text in sections.items():
        exp = summary["experiments"][name]
        lines += [f"## {experiments[name].title} (paper section {exp['section']})", "", text, ""]
        for fig in exp["figures"]:
            lines += [f"![{Path(fig).stem}]({fig})", ""]
    lines += ["## Where ours differs from the paper, and why", "", DIFFERENCES]
    Path(path).write_text("\n".join(lines))
