"""Scripted priority schedules: hierarchies (or priority matrices) over time, with eq. 15 transitions.

A :class:`Schedule` holds entries ``(t_k, hierarchy_k)``; from ``t_k`` the priority matrix moves from
wherever it was at ``t_k`` to ``hierarchy_k`` along eq. 15 within ``transition_time`` seconds. It is
evaluated at any time, so transitions shorter than a policy step (the paper uses 0.005 s) are
resolved per control tick.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ghc_gym.batch_policy import BatchPolicy
from ghc_gym.controller.priorities import parse_hierarchy, transition_alpha, validate_alpha

__all__ = ["PAPER_SCHEDULE", "Schedule", "SchedulePolicy"]

#: The schedule of the paper's section 6.1.
PAPER_SCHEDULE = "3>2>1 => 1>2>3 => 2>1>3 => 1>3 => 1>2>3"


class Schedule:
    """Priority matrices over time.

    Args:
        entries: ``(time [s], hierarchy string or (nt, nt) matrix)`` pairs; the first at time 0,
            times strictly increasing.
        n_tasks: number of tasks.
        transition_time: duration of each eq. 15 transition [s]; 0 switches instantly.

    Raises:
        ValueError: empty or unordered entries, a first entry not at 0, invalid hierarchies.
    """

    def __init__(
        self,
        entries: Sequence[tuple[float, str | np.ndarray]],
        n_tasks: int,
        transition_time: float = 0.0,
    ) -> None:
        if not entries:
            raise ValueError("a schedule needs at least one entry")
        if not np.isfinite(transition_time) or transition_time < 0:
            raise ValueError(f"transition_time must be >= 0, got {transition_time!r}")
        times = [float(t) for t, _ in entries]
        if times[0] != 0.0:
            raise ValueError(f"the first entry must be at time 0, got {times[0]}")
        if any(b <= a for a, b in zip(times, times[1:], strict=False)):
            raise ValueError(f"entry times must increase strictly, got {times}")
        self.n_tasks = int(n_tasks)
        self.times = np.array(times)
        self.labels = [h if isinstance(h, str) else "custom" for _, h in entries]
        self.targets = [
            parse_hierarchy(h, self.n_tasks) if isinstance(h, str) else validate_alpha(h, self.n_tasks)
            for _, h in entries
        ]
        self.transition_time = float(transition_time)
        # Priority matrix at the start of each entry (a transition may still be under way).
        self._starts = [self.targets[0]]
        for k in range(1, len(self.targets)):
            self._starts.append(self._phase_value(k - 1, self.times[k]))

    @classmethod
    def parse(cls, text: str, phase_duration: float, n_tasks: int, transition_time: float = 0.0) -> Schedule:
        """Build a schedule of equal phases from ``"3>2>1 => 1>2>3 => ..."``.

        Args:
            text: hierarchies separated by ``=>``.
            phase_duration: length of each phase [s].
            n_tasks: number of tasks.
            transition_time: eq. 15 transition duration [s].
        """
        parts = [p.strip() for p in text.split("=>")]
        if not phase_duration > 0:
            raise ValueError(f"phase_duration must be positive, got {phase_duration!r}")
        return cls([(k * phase_duration, p) for k, p in enumerate(parts)], n_tasks, transition_time)

    @classmethod
    def paper(cls, phase_duration: float = 10.0, transition_time: float = 0.005) -> Schedule:
        """The paper's section 6.1 schedule ``3>2>1 => 1>2>3 => 2>1>3 => 1>3 => 1>2>3``."""
        return cls.parse(PAPER_SCHEDULE, phase_duration, 3, transition_time)

    @property
    def duration(self) -> float:
        """Start time of the last entry [s] (the schedule holds it afterwards)."""
        return float(self.times[-1])

    def phase_index(self, t: float) -> int:
        """Index of the entry in force at time ``t``."""
        return max(int(np.searchsorted(self.times, t, side="right")) - 1, 0)

    def _phase_value(self, k: int, t: float) -> np.ndarray:
        t1 = self.times[k]
        return transition_alpha(self._starts[k], self.targets[k], t, t1, t1 + self.transition_time)

    def alpha_at(self, t: float) -> np.ndarray:
        """Priority matrix at time ``t`` [s]."""
        return self._phase_value(self.phase_index(t), t)

    def __repr__(self) -> str:
        body = ", ".join(f"{t:g}s: {lab}" for t, lab in zip(self.times, self.labels, strict=True))
        return f"Schedule([{body}], transition_time={self.transition_time:g})"


class SchedulePolicy(BatchPolicy):
    """Play a :class:`Schedule` in an env, with the ``predict`` interface of stable-baselines3.

    The policy reads the time from the observation's last entry (the time since the reset, in
    every ghc_gym env), so it takes batched observations and works in a vectorized env; under
    ``VecNormalize`` give it the unnormalized observation (``venv.get_original_obs()``).

    If the env's ``transition_time`` equals the schedule's, each call returns the action commanding
    the hierarchy of the phase in force (phase changes take effect at the first policy step at or
    after their time) and the env performs the eq. 15 transition per control tick, so transitions
    shorter than a policy step, like the paper's 0.005 s, are resolved at the control rate.
    Otherwise (e.g. the registered envs' instant switches, ``transition_time=0``) each call
    commands the schedule's priority matrix at the end of the coming policy step: the transitions
    are then sampled at the policy rate.

    Args:
        schedule: the schedule to play.
        env: an env of the configuration the policy acts in (wrappers are looked through); it is
            only read at construction (task count, action encoding, policy period).

    Raises:
        ValueError: the env is not in ``"alpha"`` mode or has another number of tasks.
    """

    def __init__(self, schedule: Schedule, env: Any) -> None:
        base = env.unwrapped
        if getattr(base, "action_mode", None) != "alpha":
            raise ValueError("SchedulePolicy needs an env with action_mode='alpha'")
        if len(base.task_names) != schedule.n_tasks:
            raise ValueError(f"schedule is for {schedule.n_tasks} tasks, the env has {len(base.task_names)}")
        self.schedule = schedule
        self.dt = float(base.dt)
        #: Whether the env performs the schedule's transitions itself (equal transition times).
        self.exact_transitions = bool(np.isclose(base.transition_time, schedule.transition_time))
        self._encode = base.encode_action
        self._actions = [base.encode_action(a) for a in schedule.targets]

    def action_at(self, t: float) -> np.ndarray:
        """The action at time ``t`` [s] since the reset."""
        if self.exact_transitions:
            return self._actions[self.schedule.phase_index(t + 1e-9)].copy()
        try:
            return self._encode(self.schedule.alpha_at(t + self.dt))
        except ValueError:  # a blend the parametrization cannot represent: the phase's target
            return self._actions[self.schedule.phase_index(t + self.dt)].copy()

    def act(self, observations: np.ndarray) -> np.ndarray:
        """The schedule's action at each observation's time (its last entry, [s])."""
        return np.stack([self.action_at(float(t)) for t in observations[:, -1]])
