"""Closed-loop recordings: run an environment one control tick per step and keep every signal.

A :class:`Recording` holds per-tick time series (time, priorities, task errors, torques, joint
velocities and accelerations, plus whatever the experiment adds) and the settings of the run. It is
written as CSV (one row per kept tick) and is what the analyses and figures read.
"""

from __future__ import annotations

import csv
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ghc_gym.envs.base import GHCEnv

__all__ = ["Recording", "record"]

#: Progress callback: called with the number of ticks done since its last call.
Progress = Callable[[int], None]
#: Ticks between two progress reports.
PROGRESS_EVERY = 250


@dataclass
class Recording:
    """Time series of one closed-loop run.

    Attributes:
        name: identifier of the run (e.g. ``"ghc_2s"``).
        meta: settings of the run (JSON-serialisable).
        series: name -> array with one row per tick, ``(T,)`` or ``(T, k)``; ``"t"`` is the time [s].
        columns: name -> labels of the columns of a 2-D series (for CSV headers).
    """

    name: str
    meta: dict[str, Any]
    series: dict[str, np.ndarray]
    columns: dict[str, list[str]] = field(default_factory=dict)

    @property
    def t(self) -> np.ndarray:
        """Time of each tick [s]."""
        return self.series["t"]

    def window(self, start: float, stop: float) -> np.ndarray:
        """Boolean mask of the ticks with ``start <= t < stop``."""
        return (self.t >= start - 1e-9) & (self.t < stop - 1e-9)

    def header(self) -> list[str]:
        """CSV header: one name per column, ``series[label]`` for 2-D series."""
        names = []
        for key, values in self.series.items():
            if values.ndim == 1:
                names.append(key)
            else:
                labels = self.columns.get(key, [str(k) for k in range(values.shape[1])])
                names.extend(f"{key}[{label}]" for label in labels)
        return names

    def to_csv(self, path: Path, every: int = 1) -> None:
        """Write every ``every``-th tick (and the last) as CSV."""
        n = self.t.size
        rows = np.unique(np.r_[np.arange(0, n, max(int(every), 1)), n - 1]) if n else np.zeros(0, int)
        table = np.column_stack([v[rows].reshape(rows.size, -1) for v in self.series.values()])
        with open(path, "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(self.header())
            for row in table:
                writer.writerow([f"{x:.9g}" for x in row])


def record(
    env: GHCEnv,
    command: Callable[[float], np.ndarray],
    duration: float,
    name: str,
    meta: dict[str, Any] | None = None,
    extras: Callable[[GHCEnv], dict[str, np.ndarray | float]] | None = None,
    progress: Progress | None = None,
    reset_options: dict[str, Any] | None = None,
    seed: int = 0,
) -> Recording:
    """Reset ``env`` and run it for ``duration`` seconds, recording every control tick.

    The env must have ``control_substeps=1`` (one step per tick, so that transitions and
    accelerations are resolved at the control rate).

    Args:
        env: the environment (unwrapped).
        command: time [s] -> action, called before every tick.
        duration: simulated time [s].
        name: run identifier.
        meta: settings stored with the run.
        extras: env -> named extra signals of the tick just simulated.
        progress: called with tick counts as the run advances.
        reset_options: ``options`` of ``env.reset``.
        seed: seed of ``env.reset``.

    Returns:
        The recording. Its ``meta`` gains ``fallback_ticks``, ``retried_ticks`` and ``ticks``.

    Raises:
        ValueError: ``control_substeps != 1``, or the episode terminated early (the reason is given).
    """
    if env.control_substeps != 1:
        raise ValueError(f"record needs control_substeps=1, got {env.control_substeps}")
    env.reset(seed=seed, options=dict(reset_options or {}))
    n_ticks = int(round(duration / env.sim.dt))
    nt, n = len(env.tasks), env.robot.n_joints
    out: dict[str, np.ndarray] = {
        "t": np.empty(n_ticks),
        "alpha": np.empty((n_ticks, nt * nt)),
        "error": np.empty((n_ticks, nt)),
        "tau": np.empty((n_ticks, n)),
        "q": np.empty((n_ticks, n)),
        "v": np.empty((n_ticks, n)),
        "qacc": np.empty((n_ticks, n)),
        "slack": np.empty(n_ticks),
    }
    extra_rows: dict[str, list] = {}
    fallback = retried = 0
    pending = 0
    for k in range(n_ticks):
        _, _, terminated, truncated, info = env.step(command(env.time))
        if terminated or (truncated and "termination_reason" in info):
            raise ValueError(
                f"run {name!r} terminated at t = {env.time:.3f} s: {info.get('termination_reason')}"
            )
        out["t"][k] = env.time
        out["alpha"][k] = env.alpha.ravel()
        out["error"][k] = list(info["task_errors"].values())
        out["tau"][k] = info["tau"]
        out["q"][k] = env.sim.q
        out["v"][k] = env.sim.v
        out["qacc"][k] = env.sim.qacc
        out["slack"][k] = info["slack_max"]
        fallback += info["fallback_ticks"]
        retried += info["solver_status"] != "optimal" and not info["fallback"]
        if extras is not None:
            for key, value in extras(env).items():
                extra_rows.setdefault(key, []).append(value)
        pending += 1
        if progress is not None and pending >= PROGRESS_EVERY:
            progress(pending)
            pending = 0
    if progress is not None and pending:
        progress(pending)
    names = list(env.task_names)
    columns = {
        "alpha": [f"{a}:{b}" for a in names for b in names],  # alpha[i:j], row i, column j
        "error": names,
        "tau": [f"j{j + 1}" for j in range(n)],
        "q": [f"j{j + 1}" for j in range(n)],
        "v": [f"j{j + 1}" for j in range(n)],
        "qacc": [f"j{j + 1}" for j in range(n)],
    }
    for key, rows in extra_rows.items():
        out[key] = np.asarray(rows, dtype=float)
    info_meta = {
        **(meta or {}),
        "ticks": n_ticks,
        "timestep_s": env.sim.dt,
        "fallback_ticks": int(fallback),
        "retried_ticks": int(retried),
        "task_names": names,
    }
    return Recording(name, info_meta, out, columns)
