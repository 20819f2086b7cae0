"""What the paper experiments share: run settings, jobs, schedules as env commands, metrics."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ghc_gym.envs.base import GHCEnv
from ghc_gym.experiments.recording import Recording
from ghc_gym.schedules import Schedule

__all__ = [
    "PRESETS",
    "Job",
    "Settings",
    "jerk_integral",
    "schedule_command",
    "steady_state",
]

#: Limit presets every experiment runs under (see :mod:`ghc_gym.robots`).
PRESETS = ("paper", "real")
#: Longest eq. 15 transition of the experiments [s].
MAX_TRANSITION = 2.0


@dataclass(frozen=True)
class Settings:
    """Settings of a reproduction run.

    Attributes:
        quick: the short variant (used by the tests): 250 Hz control, 7 s phases.
        solver: QP solver; None (default) for each controller's engine default: GHC on the
            compiled engine (its dual active-set solver), HQP and the weighted QP on the reference
            engine with piqp. A qpsolvers name runs every controller on the reference engine.
        timestep: control and simulation period [s].
        phase_duration: duration of each hierarchy phase of the section 6.1 schedule [s].
        steady_window: the steady-state value of a phase is the mean over its last this many
            seconds [s].
        csv_rate: at most this many rows per second of simulated time in the CSV files [Hz] (the
            analyses use every tick).
        timing_ticks: timed ticks per configuration of the section 7 timing, KUKA and iCub.
        presets: limit presets to run.
    """

    quick: bool = False
    solver: str | None = None
    timestep: float = 0.001
    phase_duration: float = 10.0
    steady_window: float = 0.5
    csv_rate: float = 100.0
    timing_ticks: tuple[int, int] = (1000, 300)
    presets: tuple[str, ...] = PRESETS

    def __post_init__(self) -> None:
        from ghc_gym.robots import PRESETS as KNOWN_PRESETS

        for name in ("timestep", "steady_window", "csv_rate"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        # A phase must hold the 2 s transitions and then a steady-state window.
        minimum = MAX_TRANSITION + self.steady_window
        if not (np.isfinite(self.phase_duration) and self.phase_duration > minimum):
            raise ValueError(
                f"phase_duration must exceed {minimum:g} s (the {MAX_TRANSITION:g} s transitions plus the "
                f"steady-state window), got {self.phase_duration!r}"
            )
        if len(self.timing_ticks) != 2 or any(int(n) < 2 for n in self.timing_ticks):
            raise ValueError(f"timing_ticks must be two counts >= 2 (KUKA, iCub), got {self.timing_ticks!r}")
        if not self.presets or any(p not in KNOWN_PRESETS for p in self.presets):
            raise ValueError(
                f"presets must be a non-empty subset of {sorted(KNOWN_PRESETS)}, got {self.presets!r}"
            )
        if self.solver is not None and (not isinstance(self.solver, str) or not self.solver):
            raise ValueError(f"solver must be None or a qpsolvers name, got {self.solver!r}")

    @classmethod
    def make(cls, quick: bool = False, **overrides: Any) -> Settings:
        """The default settings, or the quick ones, with ``overrides``."""
        base = cls(quick=True, timestep=0.004, phase_duration=7.0, timing_ticks=(100, 15)) if quick else cls()
        return cls(**{**asdict(base), **overrides})

    @property
    def csv_every(self) -> int:
        """Keep every this many ticks in the CSV files (at most ``csv_rate`` rows per second)."""
        return max(int(np.ceil(1.0 / (self.csv_rate * self.timestep) - 1e-9)), 1)

    def env_kwargs(self, preset: str) -> dict[str, Any]:
        """Keyword arguments shared by every env of the experiments."""
        return {"preset": preset, "solver": self.solver, "timestep": self.timestep, "control_substeps": 1}


@dataclass(frozen=True)
class Job:
    """One closed-loop run of an experiment.

    Attributes:
        experiment: experiment name.
        preset: limit preset.
        variant: run name within the experiment (e.g. ``"ghc_2s"``).
        ticks: control ticks it will take (for the progress bar).
    """

    experiment: str
    preset: str
    variant: str
    ticks: int

    @property
    def key(self) -> str:
        """``experiment_preset_variant``: the file stem of its data."""
        return f"{self.experiment}_{self.preset}_{self.variant}"


def schedule_command(env: GHCEnv, schedule: Schedule) -> Callable[[float], np.ndarray]:
    """Command (time -> action) that plays ``schedule`` in ``env`` (``"alpha"`` mode).

    The env performs the eq. 15 transitions with its own ``transition_time``, which must equal
    the schedule's.

    Raises:
        ValueError: the transition times differ.
    """
    if not np.isclose(env.transition_time, schedule.transition_time):
        raise ValueError(
            f"env transition_time {env.transition_time} s differs from the schedule's "
            f"{schedule.transition_time} s"
        )
    actions = [env.encode_action(a) for a in schedule.targets]

    def command(t: float) -> np.ndarray:
        return actions[schedule.phase_index(t + 1e-9)]

    return command


def steady_state(rec: Recording, key: str, stop: float, window: float) -> np.ndarray:
    """Mean of series ``key`` over ``[stop - window, stop)``: the steady state of a phase ending at ``stop``.

    Raises:
        ValueError: no tick falls in the window.
    """
    mask = rec.window(stop - window, stop)
    if not mask.any():
        raise ValueError(f"no tick of {rec.name!r} in [{stop - window}, {stop}) s")
    return rec.series[key][mask].mean(axis=0)


def jerk_integral(qacc: np.ndarray) -> np.ndarray:
    """Running integral of the absolute joint jerk, summed over joints [rad/s^2].

    ``sum_j integral_0^t |d^3 q_j / dt^3| dt`` taken from differences of the joint accelerations:
    ``sum_j sum_k |qdd_j[k] - qdd_j[k-1]|`` (third differences of ``q`` would mostly measure the
    integration's round-off). The first tick contributes 0.

    Args:
        qacc: ``(T, n)`` joint accelerations [rad/s^2], one row per control tick.

    Returns:
        ``(T,)`` cumulative values.
    """
    a = np.asarray(qacc, dtype=float)
    if a.ndim != 2:
        raise ValueError(f"qacc must be (T, n), got shape {a.shape}")
    steps = np.abs(np.diff(a, axis=0)).sum(axis=1)
    return np.concatenate([[0.0], np.cumsum(steps)])
