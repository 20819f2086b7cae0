"""Checks of the environments' arguments and reset options.

Every check names the argument, shows the value it got and says what is allowed. A value of the
wrong kind (a string or None for a number, a list for a name) raises :class:`TypeError`; a value
of the right kind outside what is allowed (NaN, a negative width, an unknown name, a wrong shape)
raises :class:`ValueError`. Nothing wrong reaches numpy or MuJoCo, whose errors would not say
which argument is at fault.
"""

from __future__ import annotations

import numbers
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from ghc_gym.controller.base import NUMERIC_SETTINGS

__all__ = [
    "check_controller_options",
    "check_bool",
    "check_choice",
    "check_int",
    "check_mapping",
    "check_real",
    "check_string",
    "check_vector",
]


def _show(value: Any) -> str:
    """``repr`` of a value, shortened to keep messages readable."""
    text = repr(value)
    return text if len(text) <= 120 else text[:117] + "..."


def _is_real(value: Any) -> bool:
    """Whether ``value`` is a real number (a bool is not one here)."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _range_text(low: float | None, high: float | None, low_open: bool, high_open: bool) -> str:
    if low is not None and high is not None:
        return f"in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    if low is not None:
        return f"{'>' if low_open else '>='} {low:g}"
    if high is not None:
        return f"{'<' if high_open else '<='} {high:g}"
    return "finite"


def check_real(
    name: str,
    value: Any,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    unit: str = "",
) -> float:
    """A finite real number within optional bounds.

    Args:
        name: argument name for the messages.
        value: the value to check.
        low: lower bound, or None.
        high: upper bound, or None.
        low_open: whether ``low`` itself is excluded.
        high_open: whether ``high`` itself is excluded.
        unit: unit shown in the messages (e.g. ``"s"``).

    Returns:
        ``value`` as a float.

    Raises:
        TypeError: not a real number (a string, None, a bool, a sequence).
        ValueError: NaN, infinite or out of bounds.
    """
    allowed = f"a finite number {_range_text(low, high, low_open, high_open)}"
    allowed += f" [{unit}]" if unit else ""
    if not _is_real(value):
        raise TypeError(f"{name} must be {allowed}, got {_show(value)} ({type(value).__name__})")
    x = float(value)
    if (
        not np.isfinite(x)
        or (low is not None and (x < low or (low_open and x == low)))
        or (high is not None and (x > high or (high_open and x == high)))
    ):
        raise ValueError(f"{name} must be {allowed}, got {_show(value)}")
    return x


def check_int(name: str, value: Any, *, low: int | None = None, high: int | None = None) -> int:
    """An integer (not a bool, not a float) within optional bounds.

    Raises:
        TypeError: not an integer.
        ValueError: out of bounds.
    """
    allowed = f"an integer {_range_text(low, high, False, False)}".replace(" finite", "")
    if not isinstance(value, (int, np.integer)) or isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be {allowed}, got {_show(value)} ({type(value).__name__})")
    x = int(value)
    if (low is not None and x < low) or (high is not None and x > high):
        raise ValueError(f"{name} must be {allowed}, got {_show(value)}")
    return x


def check_bool(name: str, value: Any) -> bool:
    """A bool (``True`` or ``False``; numpy bools too).

    Raises:
        TypeError: anything else (``0``, ``"yes"``, None).
    """
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be True or False, got {_show(value)} ({type(value).__name__})")
    return bool(value)


def check_string(name: str, value: Any, allowed: str = "a string") -> str:
    """A string.

    Raises:
        TypeError: not a string.
    """
    if not isinstance(value, str):
        raise TypeError(f"{name} must be {allowed}, got {_show(value)} ({type(value).__name__})")
    return value


def check_choice(name: str, value: Any, choices: Iterable[Any], *, allow_none: bool = False) -> Any:
    """One of a set of names (or None if allowed).

    Raises:
        TypeError: not a string (nor None when allowed).
        ValueError: a string that is not one of ``choices``.
    """
    known = list(choices)
    allowed = ("None or " if allow_none else "") + "one of " + ", ".join(repr(c) for c in known)
    if value is None and allow_none:
        return None
    check_string(name, value, allowed)
    if value not in known:
        raise ValueError(f"{name} must be {allowed}, got {_show(value)}")
    return value


def check_vector(
    name: str,
    value: Any,
    size: int,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    unit: str = "",
) -> np.ndarray:
    """A sequence of ``size`` finite real numbers, each within optional bounds.

    Returns:
        A float64 array ``(size,)`` (a copy).

    Raises:
        TypeError: not a sequence of real numbers (a string, None, a mapping, nested objects).
        ValueError: wrong length, NaN, infinite or out-of-bounds entries.
    """
    what = f"{size} finite numbers" + (
        f" {_range_text(low, high, low_open, False)}" if low is not None or high is not None else ""
    )
    allowed = what + (f" [{unit}]" if unit else "")
    if isinstance(value, (str, bytes, Mapping)) or value is None or _is_real(value):
        raise TypeError(f"{name} must be {allowed}, got {_show(value)} ({type(value).__name__})")
    try:
        arr = np.array(value)
    except (TypeError, ValueError):  # ragged nesting
        raise TypeError(f"{name} must be {allowed}, got {_show(value)}") from None
    if arr.dtype.kind not in "iuf":
        raise TypeError(f"{name} must be {allowed}, got {_show(value)} (entries of type {arr.dtype})")
    arr = arr.astype(float)
    if arr.shape != (size,):
        raise ValueError(f"{name} must be {allowed}, got shape {arr.shape}: {_show(value)}")
    bad = ~np.isfinite(arr)
    if low is not None:
        bad |= (arr <= low) if low_open else (arr < low)
    if high is not None:
        bad |= arr > high
    if np.any(bad):
        raise ValueError(f"{name} must be {allowed}, got {_show(value)}")
    return arr


def check_weights(name: str, value: Any, size: int) -> np.ndarray:
    """``size`` non-negative finite weights, not all 0 (a reward's term weights).

    Returns:
        A float64 array ``(size,)`` (a copy).

    Raises:
        TypeError: not a sequence of real numbers.
        ValueError: wrong length, NaN, infinite or negative entries, or all 0.
    """
    weights = check_vector(name, value, size, low=0.0)
    if not weights.sum() > 0:
        raise ValueError(f"{name} must not all be 0, got {_show(value)}")
    return weights


def check_mapping(
    name: str, value: Any, known: Iterable[str] | None = None, *, allow_none: bool = True
) -> dict[str, Any]:
    """A mapping with string keys, optionally among known names.

    Returns:
        A shallow copy as a dict (an empty dict for None).

    Raises:
        TypeError: not a mapping (nor None when allowed), or a key that is not a string.
        ValueError: a key that is not one of ``known``.
    """
    names = None if known is None else list(known)
    allowed = (
        ("None or " if allow_none else "")
        + "a dict"
        + (f" with keys among {', '.join(names)}" if names is not None else " with string keys")
    )
    if value is None and allow_none:
        return {}
    if not isinstance(value, Mapping):
        raise TypeError(f"{name} must be {allowed}, got {_show(value)} ({type(value).__name__})")
    for key in value:
        if not isinstance(key, str):
            raise TypeError(f"{name} must be {allowed}; key {_show(key)} is not a string")
    if names is not None:
        unknown = sorted(k for k in value if k not in names)
        if unknown:
            raise ValueError(f"{name} must be {allowed}; unknown keys {unknown}; known: {', '.join(names)}")
    return dict(value)


#: Controller options of the env's controllers that are numbers (their ranges are checked there).
_NUMERIC_CONTROLLER_OPTIONS = (*NUMERIC_SETTINGS, "weight_ratio")


def check_controller_options(controller: str, options: Any) -> dict[str, Any]:
    """``controller_options``: a dict of the controller's own keyword arguments.

    Names are checked against the controller's signature (``dt`` and ``solver`` are set by
    the env) and numbers for their type; the controller checks their ranges.
    """
    import inspect

    from ghc_gym.controller import CONTROLLERS

    cls = CONTROLLERS[controller]
    names = [
        name
        for klass in cls.__mro__
        if "__init__" in vars(klass)
        for name, p in inspect.signature(klass.__init__).parameters.items()
        if p.kind is p.KEYWORD_ONLY or (p.kind is p.POSITIONAL_OR_KEYWORD and name not in ("self",))
    ]
    env_set = ("self", "model", "tasks", "limits", "dt", "solver")
    known = [n for n in dict.fromkeys(names) if n not in env_set]
    out = check_mapping("controller_options", options, known or None)
    for name in _NUMERIC_CONTROLLER_OPTIONS:
        if name in out and not (name == "torque_regularization" and out[name] is None):
            check_real(f"controller_options[{name!r}]", out[name])
    if "solver_options" in out:
        label = "controller_options['solver_options']"
        out["solver_options"] = check_mapping(label, out["solver_options"])
    return out
