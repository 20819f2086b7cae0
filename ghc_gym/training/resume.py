"""Training on from a finished run: ``ghc-gym train --trained-agent RUN``.

A resumed run trains the run's final model for more env steps through the zoo's own resume
(``python -m rl_zoo3.train --trained-agent <RUN>/<EnvName>.zip``): the model, its optimizer
state and the run's normalization statistics are loaded (and an off-policy run's replay buffer,
which it must have saved), and the new run is written as a new zoo run whose ``args.yml`` names
the model it started from. The set-up cannot drift on the way: the env id, env keyword arguments
and episode length are the run's own, and the hyperparameter file's entry (with
``--hyperparams``) must be the one the run was trained with, apart from the budget
(``n_timesteps``), which a resumed run sets anew: ``--total-timesteps`` env steps more, or the
file's budget again. As in the zoo, the step count, the learning-rate and exploration schedules
start again from zero, and by default the run's seed seeds the new run.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ghc_gym.training.zoo import RunInfo, read_run, zoo_env_name

__all__ = ["BUDGET_KEYS", "OFF_POLICY", "hyperparameter_differences", "resumable_run"]

#: Hyperparameters a resumed run may set anew.
BUDGET_KEYS = ("n_timesteps",)

#: Algorithms whose resume needs the run's replay buffer (``replay_buffer.pkl``, saved by the
#: zoo's ``--save-replay-buffer``): without it they would start again from random steps.
OFF_POLICY = ("sac", "td3", "dqn")


def resumable_run(path: str | Path, algo: str) -> RunInfo:
    """The zoo run at ``path`` (a run folder or its final ``<EnvName>.zip``), checked resumable by ``algo``.

    Raises:
        FileNotFoundError: no run with a model there.
        ValueError: not a zoo run (the zoo resumes only its own layout), another algorithm's, a
            model other than the final one of a normalized run, a normalized run without its
            statistics, or an off-policy run without its replay buffer.
    """
    info = read_run(path)
    if info.layout != "zoo":
        raise ValueError(
            f"--trained-agent {path}: a run in the layout ghc-gym train wrote before it used the zoo "
            "cannot be resumed (its normalization statistics are not where the zoo looks); train anew"
        )
    if info.algo != algo:
        raise ValueError(f"--trained-agent {path} is a {info.algo} run, not {algo} (--algo {info.algo})")
    final = info.run_dir / f"{zoo_env_name(info.env_id)}.zip"
    normalized = bool(info.hyperparams.get("normalize"))
    if normalized and info.vecnormalize_path is None:
        raise ValueError(
            f"--trained-agent {path}: the run normalizes observations but its statistics "
            "(vecnormalize.pkl) are missing; the policy would see differently scaled observations"
        )
    if normalized and info.model_path is not None and info.model_path.resolve() != final.resolve():
        raise ValueError(
            f"--trained-agent {path}: the run's normalization statistics are its final model's; "
            f"resume the final model ({info.run_dir} or {final})"
        )
    if algo in OFF_POLICY and not (info.run_dir / "replay_buffer.pkl").is_file():
        raise ValueError(
            f"--trained-agent {path}: {algo} trains on from its replay buffer, which the run did not "
            "save (the zoo's --save-replay-buffer); without it the resumed run would start from "
            "random steps with an empty buffer"
        )
    return info


def _as_trained(key: str, value: Any, entry: dict[str, Any], saved: Any) -> Any:
    """The file's ``value`` of ``key`` (in ``entry``) as training saves it, beside the run's ``saved``.

    The zoo sets ``normalize["gamma"]`` to ``gamma``; stable-baselines3 sets
    ``policy_kwargs["use_sde"]`` to ``use_sde`` for the algorithms that support it, which is
    where the run's saved ``policy_kwargs`` holds it.
    """
    if key == "normalize" and isinstance(value, dict) and "gamma" in entry:
        return {**value, "gamma": entry["gamma"]}
    if key == "policy_kwargs" and isinstance(value, dict) and isinstance(saved, dict) and "use_sde" in saved:
        return {**value, "use_sde": bool(entry.get("use_sde", False))}
    return value


def hyperparameter_differences(saved: dict[str, Any], current: dict[str, Any]) -> list[str]:
    """The hyperparameters where a run's saved entry and the file's differ, as ``key: run's a, now b``.

    ``env_kwargs`` (a resumed run keeps the run's) and :data:`BUDGET_KEYS` are not compared. The
    file's entry is compared as training saves it (:func:`_as_trained`), so that what the zoo and
    stable-baselines3 add to ``normalize`` and ``policy_kwargs`` is not a difference.
    """
    skip = {"env_kwargs", *BUDGET_KEYS}
    return [
        f"{key}: run's {_shown(key, saved)}, now {_shown(key, current)}"
        for key in sorted((set(saved) | set(current)) - skip)
        if saved.get(key) != _as_trained(key, current.get(key), current, saved.get(key))
    ]


def _shown(key: str, entry: dict[str, Any]) -> str:
    return repr(entry[key]) if key in entry else "not set"
