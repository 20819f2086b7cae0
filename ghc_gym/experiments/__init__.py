"""The paper's experiments (sections 6.1, 6.2, 6.3 and 7) as runs, analyses, figures and a report.

``ghc-gym reproduce`` drives :func:`~ghc_gym.experiments.runner.reproduce`; each experiment is an
:class:`~ghc_gym.experiments.base.Experiment` in :data:`~ghc_gym.experiments.runner.EXPERIMENTS`.
"""

from ghc_gym.experiments.base import Check, Experiment
from ghc_gym.experiments.common import Job, Settings, jerk_integral
from ghc_gym.experiments.recording import Recording, record
from ghc_gym.experiments.runner import EXPERIMENTS, reproduce

__all__ = [
    "EXPERIMENTS",
    "Check",
    "Experiment",
    "Job",
    "Recording",
    "Settings",
    "jerk_integral",
    "record",
    "reproduce",
]
