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

import numpy as np

__all__ = ["OBS_BOUND", "OBS_TIME_BOUND", "ObsEntry", "ObservationLayout"]

#: Bound of unbounded observation entries (errors [m, rad], targets [m], forces [N]).
OBS_BOUND = 1e3
#: Upper bound of the observation's last entry, the time since the reset [s].
OBS_TIME_BOUND = 1e6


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

    def table(self) -> str:
        """The layout as a reStructuredText table: index range, name, description and unit."""
        rows = []
        for e in self.entries:
            s = self._slices[e.name]
            index = str(s.start) if e.size == 1 else f"{s.start}-{s.stop - 1}"
            rows.append((index, f"``{e.name}``", e.description, e.unit))
        header = ("index", "name", "entry", "unit")
        widths = [max(len(r[c]) for r in [header, *rows]) for c in range(4)]
        rule = "  ".join("=" * w for w in widths)
        line = lambda r: "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()  # noqa: E731
        return "\n".join([rule, line(header), rule, *(line(r) for r in rows), rule])
