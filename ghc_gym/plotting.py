"""Figure helpers: matplotlib import, hierarchy phase marks, priority curves, saving."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ghc_gym.experiments.recording import Recording
from ghc_gym.schedules import Schedule

__all__ = ["PRESET_LABEL", "mark_phases", "plot_alphas", "plot_errors", "pyplot", "save"]

#: How each preset is named in titles.
PRESET_LABEL = {
    "paper": "paper preset: no gravity, |v| <= 1.2 rad/s, |tau| <= 1.5 N m",
    "real": "real preset: gravity, datasheet limits",
}
#: Units of the task errors, by task name.
ERROR_UNITS = {"ee": "m", "elbow": "m", "posture": "rad"}
TASK_LABEL = {"ee": "1: end effector", "elbow": "2: elbow", "posture": "3: posture"}


def pyplot() -> Any:
    """``matplotlib.pyplot`` with the Agg backend.

    Raises:
        ImportError: matplotlib is not installed (the message gives the install command).
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError("the figures need matplotlib: pip install 'ghc-gym[plots]'") from exc
    return plt


def mark_phases(ax: Any, schedule: Schedule, label: bool = True, end: float | None = None) -> None:
    """Shade alternate hierarchy phases, draw their starts and (optionally) name them on top."""
    times = list(schedule.times) + [
        end if end is not None else schedule.duration + np.diff(schedule.times)[-1]
    ]
    for k, name in enumerate(schedule.labels):
        t0, t1 = times[k], times[k + 1]
        if k % 2:
            ax.axvspan(t0, t1, color="0.93", zorder=0)
        if k:
            ax.axvline(t0, color="0.5", lw=0.8, ls="--", zorder=1)
        if label:
            ax.text(
                0.5 * (t0 + t1),
                1.01,
                name,
                transform=ax.get_xaxis_transform(),
                ha="center",
                va="bottom",
                fontsize=9,
            )


def plot_errors(ax: Any, rec: Recording, floor: float = 1e-9) -> None:
    """Task error norms on a log axis, one line per task."""
    for i, name in enumerate(rec.meta["task_names"]):
        unit = ERROR_UNITS.get(name, "")
        ax.semilogy(
            rec.t,
            np.maximum(rec.series["error"][:, i], floor),
            lw=1.2,
            label=f"{TASK_LABEL.get(name, name)} [{unit}]",
        )
    ax.set_ylabel("task error norm [m or rad]")
    ax.grid(True, which="major", alpha=0.3)


def plot_alphas(ax: Any, rec: Recording) -> None:
    """Every priority entry ``alpha_ij`` that changes during the run (1-based task numbers)."""
    names = rec.meta["task_names"]
    nt = len(names)
    alpha = rec.series["alpha"]
    for i in range(nt):
        for j in range(nt):
            col = alpha[:, i * nt + j]
            if np.ptp(col) < 1e-9:
                continue
            if i == j:  # deletion entries: drawn on top, thick and dotted
                ax.plot(rec.t, col, ":", lw=2.8, zorder=4, label=rf"$\alpha_{{{i + 1}{i + 1}}}$ (deletion)")
            else:
                ax.plot(rec.t, col, "-", lw=1.3, label=rf"$\alpha_{{{i + 1}{j + 1}}}$")
    ax.set_ylabel(r"priority $\alpha_{ij}$ [-]" "\n" r"(of task $j$ over task $i$)")
    ax.set_ylim(-0.05, 1.05)
    ax.grid(True, alpha=0.3)


def save(fig: Any, path: Path) -> Path:
    """Lay ``fig`` out, write it as PNG and close it."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    pyplot().close(fig)
    return path
