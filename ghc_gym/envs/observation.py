"""Observation layouts: the flat observation of an env as named slices.

Every env's observation is the concatenation of named entries: the joint state, one error per
task, the action layer's entries (the priority matrix), the env's own entries, and the time since
the reset. :class:`ObservationLayout` knows where each entry lies (``layout["time"]`` is a slice),
its bounds and units, and writes the index table each env's docstring shows (a test compares
them).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ghc_gym.controller import RobotModel, Task

__all__ = [
    "OBS_BOUND",
    "OBS_TIME_BOUND",
    "ObsEntry",
    "ObservationLayout",
    "TaskErrors",
    "rst_table",
    "state_entries",
]

#: Bound of unbounded observation entries (errors [m, rad], targets [m], forces [N]).
OBS_BOUND = 1e3
#: Upper bound of the observation's last entry, the time since the reset [s].
OBS_TIME_BOUND = 1e6


def rst_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A simple reStructuredText table (columns as wide as their widest cell; empty ones left out)."""
    cols = [c for c in range(len(header)) if any(r[c] for r in [header, *rows])]
    widths = [max(len(r[c]) for r in [header, *rows]) for c in cols]
    rule = "  ".join("=" * w for w in widths)

    def line(r: Sequence[str]) -> str:
        return "  ".join(r[c].ljust(w) for c, w in zip(cols, widths, strict=True)).rstrip()

    return "\n".join([rule, line(header), rule, *(line(r) for r in rows), rule])


@dataclass(frozen=True)
class ObsEntry:
    """One named entry of an observation.

    Attributes:
        name: the entry's name (``layout[name]`` is its slice).
        size: its number of values.
        low: lower bound of each value.
        high: upper bound of each value.
        description: what it is.
        unit: its unit ("" for none).
    """

    name: str
    size: int
    low: float
    high: float
    description: str
    unit: str = ""


class ObservationLayout:
    """The entries of a flat observation, in order.

    Args:
        entries: the entries; their names must be unique.

    Raises:
        ValueError: two entries share a name.
    """

    def __init__(self, entries: Sequence[ObsEntry]) -> None:
        self.entries = tuple(entries)
        names = [e.name for e in self.entries]
        if len(set(names)) != len(names):
            raise ValueError(f"observation entries must have unique names, got {names}")
        self._slices: dict[str, slice] = {}
        start = 0
        for e in self.entries:
            self._slices[e.name] = slice(start, start + e.size)
            start += e.size
        self.size = start

    def __getitem__(self, name: str) -> slice:
        """The slice of entry ``name``.

        Raises:
            KeyError: no such entry (the message lists them).
        """
        try:
            return self._slices[name]
        except KeyError:
            raise KeyError(f"no observation entry {name!r}; entries: {list(self._slices)}") from None

    def __contains__(self, name: str) -> bool:
        return name in self._slices

    @property
    def names(self) -> tuple[str, ...]:
        """The entries' names, in order."""
        return tuple(self._slices)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(low, high)`` of the whole observation."""
        low = np.concatenate([np.full(e.size, e.low) for e in self.entries])
        high = np.concatenate([np.full(e.size, e.high) for e in self.entries])
        return low, high

    def read(self, observation: np.ndarray, name: str) -> np.ndarray:
        """Entry ``name`` of one observation (or of a batch, along the last axis)."""
        return np.asarray(observation)[..., self[name]]

    def rows(self) -> list[tuple[str, str, str, str]]:
        """One ``(index range, name, description, unit)`` per entry (``"14"``, ``"15-17"``)."""
        out = []
        for e in self.entries:
            s = self._slices[e.name]
            index = str(s.start) if e.size == 1 else f"{s.start}-{s.stop - 1}"
            out.append((index, e.name, e.description, e.unit))
        return out

    def table(self) -> str:
        """The layout as a reStructuredText table: index range, name, description and unit."""
        rows = [(index, f"``{name}``", entry, unit) for index, name, entry, unit in self.rows()]
        return rst_table(("index", "name", "entry", "unit"), rows)


def state_entries(n_joints: int, tasks: Sequence[Task]) -> list[ObsEntry]:
    """The entries every observation starts with: ``q``, ``v`` and one ``error_<task>`` per task.

    Joints +-2 pi rad, velocities +-100 rad/s, errors +-OBS_BOUND.
    """
    return [
        ObsEntry("q", n_joints, -2 * np.pi, 2 * np.pi, "joint positions", "rad"),
        ObsEntry("v", n_joints, -100.0, 100.0, "joint velocities", "rad/s"),
        *(
            ObsEntry(f"error_{t.name}", t.dim, -OBS_BOUND, OBS_BOUND, f"error of ``{t.name}``", t.error_unit)
            for t in tasks
        ),
    ]


class TaskErrors:
    """The tasks' error vectors at a state, computed once per state.

    The observation, the reward and ``info`` all need them after a step: the dynamics are
    evaluated once, and again only after the simulation has moved (or been reset).

    Args:
        model: the controller's robot model.
        tasks: the tasks.
    """

    def __init__(self, model: RobotModel, tasks: Sequence[Task]) -> None:
        self._model, self._tasks = model, list(tasks)
        self._key: Any = None
        self._errors: list[np.ndarray] = []

    def at(self, key: Any, q: np.ndarray, v: np.ndarray) -> list[np.ndarray]:
        """The errors at ``(q, v)``; ``key`` names the state (the same key: the cached errors)."""
        if key != self._key:
            state = self._model.compute(q, v)
            # dt = 0: integrating tasks (force) do not advance their integrators here.
            self._errors = [t.terms(state, 0.0).error for t in self._tasks]
            self._key = key
        return self._errors
