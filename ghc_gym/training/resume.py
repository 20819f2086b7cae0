"""Training on from a finished run: ``ghc-gym train --trained-agent RUN``.

A resumed run trains the run's final model for more env steps through the zoo's own resume
(``python -m rl_zoo3.train --trained-agent <RUN>/<EnvName>.zip``): the model, its optimizer
state and the run's normalization statistics are loaded, and the new run is written as a new
zoo run whose ``args.yml`` names the model it started from. The set-up cannot drift on the way:
the env id, env keyword arguments and episode length are the run's own, and the hyperparameter
file's entry (with ``--hyperparams``) must be the one the run was trained with, apart from the
budget (``n_timesteps``), which a resumed run sets anew: ``--total-timesteps`` env steps more,
or the file's budget again.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ghc_gym.training.zoo import RunInfo, read_run

__all__ = ["ADDED_IN_TRAINING", "BUDGET_KEYS", "hyperparameter_differences", "resumable_run"]

#: Hyperparameters a resumed run may set anew.
BUDGET_KEYS = ("n_timesteps",)


def resumable_run(path: str | Path, algo: str) -> RunInfo:
    """The zoo run at ``path`` (a run folder or its ``.zip``), checked to be resumable by ``algo``.

    Raises:
        FileNotFoundError: no run with a model there.
        ValueError: not a zoo run (the zoo resumes only its own layout), or another algorithm's.
    """
    info = read_run(path)
    if info.layout != "zoo":
        raise ValueError(
            f"--trained-agent {path}: a run in the layout ghc-gym train wrote before it used the zoo "
            "cannot be resumed (its normalization statistics are not where the zoo looks); train anew"
        )
    if info.algo != algo:
        raise ValueError(f"--trained-agent {path} is a {info.algo} run, not {algo} (--algo {info.algo})")
    return info


#: Entries that training adds inside a saved hyperparameter (derived from compared top-level
#: ones): the zoo sets ``normalize["gamma"]`` to ``gamma``; stable-baselines3 sets
#: ``policy_kwargs["use_sde"]`` to ``use_sde``.
ADDED_IN_TRAINING = {"normalize": ("gamma",), "policy_kwargs": ("use_sde",)}


def _without_added(key: str, saved: Any, current: Any) -> Any:
    """``saved`` without the entries training added that ``current`` does not set."""
    added = ADDED_IN_TRAINING.get(key, ())
    if not isinstance(saved, dict) or not added:
        return saved
    given = current if isinstance(current, dict) else {}
    return {k: v for k, v in saved.items() if k not in added or k in given}


def hyperparameter_differences(saved: dict[str, Any], current: dict[str, Any]) -> list[str]:
    """The hyperparameters where a run's saved entry and the file's differ, as ``key: saved -> file``.

    ``env_kwargs`` (a resumed run keeps the run's) and :data:`BUDGET_KEYS` are not compared, nor
    the entries of :data:`ADDED_IN_TRAINING` that the file does not set.
    """
    skip = {"env_kwargs", *BUDGET_KEYS}
    keys = sorted((set(saved) | set(current)) - skip)
    differences = []
    for key in keys:
        b = current.get(key)
        a = _without_added(key, saved.get(key), b)
        if a != b and not (_is_number(a) and _is_number(b) and float(a) == float(b)):
            differences.append(f"{key}: {a!r} -> {b!r}")
    return differences


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)
