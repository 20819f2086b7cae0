r"""What a PPO tuning with the zoo's Optuna found: its trials, its best, and that best as a YAML entry.

Reads a study written by ``agents/scripts/tune_ppo.sh`` (an SQLite file) and writes, in ``--out``:

- ``trials.csv``: every trial's number, state, value (the mean return of the zoo's last
  evaluation of the trial on its evaluation env), evaluations reached (the zoo reports each
  evaluation by its index), duration and sampled parameters;
- ``summary.md``: the counts per state, the compute spent, the best trial's hyperparameters beside
  the shipped file's, the score of a run of the shipped hyperparameters in the same protocol
  (``--shipped-run``), and the ten best trials;
- ``best.yml``: the shipped file's entry for the env with the best trial's hyperparameters in
  place of its own (the zoo's conversion of the sampled parameters), a whole entry for a
  ``--conf-file``.

Usage::

    python agents/optuna_report.py --storage agents/logs/v2/optuna/ghc_gym-KukaObstacle-v2.db \
        --out agents/results/v2/tuning/KukaObstacle-v2 \
        --shipped-run agents/logs/v2/optuna/shipped/ppo/ghc_gym-KukaObstacle-v2_1
"""

from __future__ import annotations

import argparse
import csv
import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import optuna
import yaml
from optuna.trial import FrozenTrial, TrialState
from rl_zoo3.hyperparams_opt import convert_onpolicy_params

#: The repository (its absolute path is left out of the recorded command).
ROOT = Path(__file__).resolve().parents[1]
#: The hyperparameters the zoo's PPO sampler chooses, in the order of the tables.
TUNED = (
    "learning_rate",
    "n_steps",
    "batch_size",
    "n_epochs",
    "gamma",
    "gae_lambda",
    "clip_range",
    "ent_coef",
    "max_grad_norm",
    "policy_kwargs",
)


def load(storage: str | Path, study_name: str | None = None) -> optuna.Study:
    """The study in ``storage``.

    Args:
        storage: a path to an SQLite file, or a storage URL.
        study_name: the study (None: the storage's only one).

    Returns:
        The study.

    Raises:
        ValueError: no study there, or several and no ``study_name``.
    """
    url = str(storage)
    if "://" not in url:
        if not Path(url).is_file():
            raise ValueError(f"storage: no file {url}")
        url = f"sqlite:///{url}"
    names = [s.study_name for s in optuna.get_all_study_summaries(url)]
    if study_name is None:
        if len(names) != 1:
            raise ValueError(f"storage {storage} holds the studies {names}: name one with --study-name")
        study_name = names[0]
    if study_name not in names:
        raise ValueError(f"--study-name {study_name!r}: {storage} holds {names}")
    return optuna.load_study(study_name=study_name, storage=url)


def env_id_of(study: optuna.Study) -> str:
    """The env id of a study named as ``tune_ppo.sh`` names it (``ghc_gym-KukaObstacle-v2``)."""
    return study.study_name.replace("-", "/", 1)


def best_hyperparams(trial: FrozenTrial) -> dict[str, Any]:
    """The trial's sampled parameters as zoo hyperparameters (``policy_kwargs`` as the zoo's string)."""
    params = convert_onpolicy_params(dict(trial.params))
    kwargs = params["policy_kwargs"]
    params["policy_kwargs"] = (
        f"dict(net_arch={kwargs['net_arch']}, activation_fn=nn.{kwargs['activation_fn'].__name__})"
    )
    return params


def _evaluations(trial: FrozenTrial) -> int:
    """The evaluations a trial reached (the zoo reports evaluation k at step k)."""
    return max(trial.intermediate_values, default=0)


def _seconds(trial: FrozenTrial) -> float:
    if trial.datetime_start is None or trial.datetime_complete is None:
        return math.nan
    return (trial.datetime_complete - trial.datetime_start).total_seconds()


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def baseline_evaluations(run: str | Path) -> tuple[list[int], list[float]]:
    """A training run's evaluations (the zoo's ``evaluations.npz``): steps and mean returns.

    Raises:
        ValueError: the run has no evaluations.
    """
    path = Path(run) / "evaluations.npz"
    if not path.is_file():
        raise ValueError(f"--shipped-run: no evaluations.npz in {run}")
    data = np.load(path)
    return [int(t) for t in data["timesteps"]], [float(r) for r in data["results"].mean(axis=1)]


def report(
    study: optuna.Study,
    shipped: dict[str, Any] | None = None,
    baseline: tuple[list[int], list[float]] | None = None,
) -> tuple[list[dict[str, Any]], str, dict]:
    """The trial rows, the Markdown summary and the best trial's YAML entry.

    Args:
        study: a finished or partly run study (at least one complete trial).
        shipped: the shipped hyperparameters of the study's env, compared with the best.
        baseline: the evaluations (steps, mean returns) of a run of the shipped hyperparameters
            in the trials' protocol, compared with the trials' values.

    Returns:
        One row per trial, the summary, and ``{env_id: entry}``: the shipped entry with the best
        trial's hyperparameters in place of its own.

    Raises:
        ValueError: no trial of the study completed.
    """
    trials = study.get_trials(deepcopy=False)
    complete = [t for t in trials if t.state == TrialState.COMPLETE]
    if not complete:
        raise ValueError(f"study {study.study_name}: no trial has completed yet")
    rows = []
    for t in trials:
        rows.append(
            {
                "number": t.number,
                "state": t.state.name.lower(),
                "value": t.value if t.value is not None else "",
                "last_evaluation": t.intermediate_values[_evaluations(t)] if t.intermediate_values else "",
                "evaluations": _evaluations(t),
                "seconds": round(_seconds(t), 1),
                **t.params,
            }
        )
    best = study.best_trial
    hyper = best_hyperparams(best)
    counts = Counter(t.state.name.lower() for t in trials)
    minutes = sum(s for s in (_seconds(t) for t in trials) if not math.isnan(s)) / 60
    attrs = study.user_attrs
    command = str(attrs.get("command", "(not recorded)")).replace(f"{ROOT}/", "")
    lines = [
        f"# PPO tuning of `{study.study_name}` (the zoo's Optuna)",
        "",
        f"Command: `{command}`",
        "",
        f"Trials: {len(trials)} ({counts['complete']} complete, {counts['pruned']} pruned, "
        f"{counts['fail']} failed, {counts['running']} running); compute {minutes:.0f} min of one core. "
        "A trial's value is the mean return of its last evaluation (the zoo's trial evaluation, "
        "deterministic; its episodes and evaluations per trial are in the command).",
        "",
        f"## Best trial: {best.number}, value {best.value:.1f}",
        "",
        "| hyperparameter | best trial | shipped file |",
        "|---|---|---|",
    ]
    for key in TUNED:
        lines.append(f"| {key} | {_fmt(hyper.get(key, ''))} | {_fmt((shipped or {}).get(key, ''))} |")
    if baseline is not None:
        steps, returns = baseline
        above = sum(t.value > returns[-1] for t in complete)
        lines += [
            "",
            f"The shipped hyperparameters in the same protocol: {returns[-1]:.1f} at their last "
            f"evaluation ({steps[-1]} steps; all: {', '.join(f'{r:.1f}' for r in returns)}); "
            f"{above} of the {len(complete)} complete trials score above it.",
        ]
    ranked = sorted(complete, key=lambda t: -t.value)[:10]
    lines += [
        "",
        "## The ten best complete trials",
        "",
        "| trial | value | lr | n_steps | batch | n_epochs | gamma | ent_coef | net | activation | minutes |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for t in ranked:
        p, a = t.params, t.user_attrs
        lines.append(
            f"| {t.number} | {t.value:.1f} | {p['learning_rate']:.2g} | {a.get('n_steps', '')} | "
            f"{a.get('batch_size', '')} | {p['n_epochs']} | {a.get('gamma', math.nan):.4f} | "
            f"{p['ent_coef']:.2g} | {p['net_arch']} | {p['activation_fn']} | {_seconds(t) / 60:.1f} |"
        )
    entry = {env_id_of(study): {**(shipped or {}), **hyper}}
    return rows, "\n".join(lines) + "\n", entry


def main(argv: list[str] | None = None) -> int:
    """Write the report of ``--storage``'s study in ``--out``; 0 on success."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--storage", required=True, help="the study's SQLite file (or a storage URL)")
    parser.add_argument("--study-name", default=None, help="the study (default: the storage's only one)")
    parser.add_argument("--out", required=True, help="folder for trials.csv, summary.md and best.yml")
    parser.add_argument(
        "--shipped-run",
        default=None,
        help="a training run of the shipped hyperparameters in the trials' protocol, to compare with",
    )
    args = parser.parse_args(argv)
    try:
        study = load(args.storage, args.study_name)
        env_id = env_id_of(study)
        from ghc_gym.training.config import default_conf_file

        shipped = yaml.load(Path(default_conf_file("ppo")).read_text(), Loader=yaml.SafeLoader).get(env_id)
        baseline = baseline_evaluations(args.shipped_run) if args.shipped_run else None
        rows, summary, entry = report(study, shipped, baseline)
    except ValueError as exc:
        parser.error(str(exc))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with (out / "trials.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)
    (out / "summary.md").write_text(summary)
    (out / "best.yml").write_text(yaml.safe_dump(entry, sort_keys=False))
    print(summary, end="")
    print(f"wrote trials.csv, summary.md and best.yml in {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
