"""The reset options every env takes: the start state and the priorities at reset, checked."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ghc_gym.controller import JointLimits, parse_hierarchy
from ghc_gym.envs.validation import check_string, check_vector

__all__ = ["check_hierarchy", "reset_hierarchy", "start_state"]


def _fmt(values: np.ndarray) -> str:
    """A short printout of a joint vector."""
    return np.array2string(np.asarray(values), precision=3, separator=", ")


def reset_hierarchy(
    options: dict[str, Any],
    default: str,
    task_names: Sequence[str],
    deletable: Sequence[bool],
    known: tuple[str, ...] = (),
) -> np.ndarray:
    """The priorities at reset: ``options["hierarchy"]`` (popped) or ``default``.

    Every other key of ``options`` must have been consumed (popped) by the caller already;
    ``known`` names them for the error message.

    Raises:
        ValueError: unknown reset options remain, or the hierarchy is invalid.
    """
    unknown = sorted(k for k in options if k != "hierarchy")
    if unknown:
        names = ", ".join((*known, "hierarchy", "qpos", "qvel"))
        raise ValueError(f"unknown reset options {unknown}; known: {names}")
    if "hierarchy" in options:
        return check_hierarchy("options['hierarchy']", options.pop("hierarchy"), task_names, deletable)
    return check_hierarchy("initial_hierarchy", default, task_names, deletable)


def check_hierarchy(
    name: str, value: Any, task_names: Sequence[str], deletable: Sequence[bool]
) -> np.ndarray:
    """The priority matrix of a hierarchy string, which must keep every non-deletable task.

    Raises:
        TypeError: ``value`` is not a string.
        ValueError: bad syntax, or it deletes a task that the action cannot delete (posture
            never; with ``allow_deletion=False`` none).
    """
    check_string(name, value, "a hierarchy string such as '1>2>3'")
    nt = len(task_names)
    try:
        alpha = parse_hierarchy(value, nt)
    except ValueError as exc:
        raise ValueError(f"{name} must be a hierarchy of tasks 1..{nt}, got {value!r}: {exc}") from None
    deleted = [task_names[k] for k in range(nt) if alpha[k, k] > 0.0 and not deletable[k]]
    if deleted:
        allowed = [task_names[k] for k in range(nt) if deletable[k]]
        raise ValueError(
            f"{name} must name every task that cannot be deleted (posture never is; deletable "
            f"here: {allowed}), got {value!r}, which deletes {deleted}"
        )
    return alpha


def start_state(options: dict[str, Any], limits: JointLimits) -> tuple[np.ndarray | None, np.ndarray | None]:
    """``options["qpos"]`` and ``options["qvel"]`` (popped), checked; None where not given.

    Raises:
        TypeError: not arrays of numbers.
        ValueError: a wrong shape, a non-finite value, or a position outside the joint limits.
    """
    n = limits.n
    q_start = v_start = None
    if options.get("qpos") is not None:
        q_start = check_vector("options['qpos']", options["qpos"], n, unit="rad")
        outside = np.flatnonzero((q_start < limits.q_min) | (q_start > limits.q_max))
        if outside.size:
            raise ValueError(
                "options['qpos'] must lie within the joint limits "
                f"[{_fmt(limits.q_min)}, {_fmt(limits.q_max)}] rad; "
                f"joints {[int(j) + 1 for j in outside]} are outside: {_fmt(q_start)}"
            )
    if options.get("qvel") is not None:
        v_start = check_vector("options['qvel']", options["qvel"], n, unit="rad/s")
    options.pop("qpos", None), options.pop("qvel", None)
    return q_start, v_start
