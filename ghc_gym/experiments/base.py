"""The interface every paper experiment implements, and the record of a checked claim."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ghc_gym.experiments.common import Job, Settings
from ghc_gym.experiments.recording import Progress

__all__ = ["Check", "Experiment"]


@dataclass(frozen=True)
class Check:
    """A claim of the paper checked on our data.

    Attributes:
        claim: what is checked, in words.
        passed: whether our data satisfy it.
        reached: the figure we reached.
        paper: the paper's figure or statement, if it gives one.
    """

    claim: str
    passed: bool
    reached: str
    paper: str = ""

    def as_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {
            "claim": self.claim,
            "passed": bool(self.passed),
            "reached": self.reached,
            "paper": self.paper,
        }


class Experiment(ABC):
    """One experiment of the paper: its runs, their analysis, figures and report section.

    Attributes:
        name: command-line name (``"switching"``).
        title: one-line title.
        section: the paper's section and figures it reproduces.
    """

    name: str = ""
    title: str = ""
    section: str = ""

    @abstractmethod
    def jobs(self, settings: Settings) -> list[Job]:
        """The runs of this experiment, for every preset of ``settings``."""

    @abstractmethod
    def run(self, job: Job, settings: Settings, progress: Progress | None = None) -> Any:
        """Perform one run (a :class:`~ghc_gym.experiments.recording.Recording` or JSON-able rows)."""

    @abstractmethod
    def analyse(self, preset: str, runs: dict[str, Any], settings: Settings) -> dict[str, Any]:
        """Summary (JSON-serialisable) of the runs of one preset, keyed by variant."""

    @abstractmethod
    def checks(self, preset: str, summary: dict[str, Any]) -> list[Check]:
        """The paper's claims checked on a summary."""

    @abstractmethod
    def figures(
        self, preset: str, runs: dict[str, Any], summary: dict[str, Any], settings: Settings, out: Path
    ) -> list[Path]:
        """Write the figures of one preset into ``out``; return their paths."""

    @abstractmethod
    def report(self, summaries: dict[str, dict[str, Any]], settings: Settings) -> str:
        """Markdown section of the report (tables and discussion), over every preset."""
