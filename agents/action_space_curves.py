r"""Learning curves of the action-space study: every layer on one figure per env.

Reads the runs of ``agents/action_space_runs.py`` (``<log folder>/<layer>/ppo/<EnvName>_<N>/``:
the zoo's ``evaluations.npz``, the run's configuration and its monitor files) and plots, per env,
the evaluation return (mean and std over seeds) of each layer against three clocks:

- env steps (the budget the study holds equal),
- simulated seconds (env steps times the run's decision period: a 250 Hz policy takes 25 steps
  per 0.1 s),
- wall time [s], from the monitor files (the time at which the training envs had taken that many
  steps in all); without them, from ``timing.json`` at the run's mean rate.

The returns are per 0.1 s of simulated time at every rate (``reward_period``). Where the env's
held-out evaluation ``<out>/<EnvName>/results.json`` exists, the rule's and the best fixed order's
IQM are drawn as dashed lines. Writes
``<out>/learning_curves_<EnvName>.png`` and ``<out>/curves_<EnvName>.json`` (the points plotted).

Usage::

    python agents/action_space_curves.py --log-folder agents/logs/action_spaces/study \\
        --out agents/results/action_spaces
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from ghc_gym.plotting import pyplot
from ghc_gym.training.config import env_name
from ghc_gym.training.train import read_run_config

sys.path.insert(0, str(Path(__file__).resolve().parent))
import action_space_table  # noqa: E402  (agents/action_space_table.py: one choice of baselines)

#: The clocks of the three panels: (key, axis label).
CLOCKS = (("steps", "env steps"), ("sim_s", "simulated time [s]"), ("wall_s", "wall time [s]"))


def wall_times(run_dir: Path, steps: np.ndarray) -> tuple[np.ndarray, str]:
    """Wall time [s] at which the run's training envs had taken ``steps`` env steps in all.

    Returns:
        The times and their source (``"monitor"`` or ``"timing"``; NaN without either).
    """
    ends = []
    for path in sorted(run_dir.glob("*.monitor.csv")):
        with path.open() as f:
            next(f)  # the JSON header line
            ends += [(float(row["t"]), int(row["l"])) for row in csv.DictReader(f)]
    if ends:
        ends.sort()
        t = np.array([0.0] + [e[0] for e in ends])
        done = np.cumsum([0] + [e[1] for e in ends])
        return np.interp(steps, done, t), "monitor"
    timing = run_dir / "timing.json"
    if timing.is_file():
        rate = json.loads(timing.read_text())["env_steps_per_s"]
        return steps / rate, "timing"
    return np.full(len(steps), np.nan), "none"


def collect(log_folder: Path) -> dict[str, dict[str, list[dict]]]:
    """``{env id: {layer: [run, ...]}}``; a run has its seed, clocks and returns per evaluation."""
    out: dict[str, dict[str, list[dict]]] = defaultdict(lambda: defaultdict(list))
    for path in sorted(log_folder.glob("*/ppo/*/evaluations.npz")):
        run_dir, layer = path.parent, path.parents[2].name
        config = read_run_config(run_dir)
        if not config:
            continue
        data = np.load(path)
        steps = np.asarray(data["timesteps"], dtype=float)
        if len(steps) == 0:
            continue
        kwargs = config.get("env_kwargs") or {}
        period = float(kwargs.get("timestep", 0.004)) * int(kwargs.get("control_substeps", 25))
        wall, source = wall_times(run_dir, steps)
        returns = np.asarray(data["results"], dtype=float).reshape(len(steps), -1).mean(axis=1)
        out[config["env_id"]][layer].append(
            {
                "seed": config.get("seed"),
                "decision_rate_hz": 1.0 / period,
                "steps": steps.tolist(),
                "sim_s": (steps * period).tolist(),
                "wall_s": wall.tolist(),
                "wall_source": source,
                "returns": returns.tolist(),
            }
        )
    return {env: dict(layers) for env, layers in out.items()}


def held_out_baselines(results: Path) -> list[tuple[str, float]]:
    """The rule's and the best fixed order's held-out IQM from an evaluation's ``results.json``.

    Empty if the file does not exist.
    """
    if not results.is_file():
        return []
    iqms = {r["policy"]: r["iqm"] for r in json.loads(results.read_text())["results"]}
    return [
        (
            f"best fixed order {spec.removeprefix('fixed:')} (held-out IQM)"
            if spec.startswith("fixed:")
            else f"rule {spec.removeprefix('scripted:')} (held-out IQM)",
            iqms[spec],
        )
        for spec in action_space_table.baseline_specs(iqms)
    ]


def plot(
    env_id: str, layers: dict[str, list[dict]], path: Path, baselines: list[tuple[str, float]] = ()
) -> None:
    """Three panels: the mean return over seeds (line) +- std (band) per layer against each clock.

    The returns span from a few hundred to the failure penalty's -12,000: the axis is symmetric-log.
    ``baselines`` (label, return) are drawn as dashed lines.
    """
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6), sharey=True)
    for layer, runs in sorted(layers.items()):
        n = min(len(r["steps"]) for r in runs)
        values = np.array([r["returns"][:n] for r in runs])
        mean, std = values.mean(axis=0), values.std(axis=0)
        rate = runs[0]["decision_rate_hz"]
        label = f"{layer} ({rate:g} Hz, {len(runs)} seed{'s' if len(runs) > 1 else ''})"
        for ax, (key, _) in zip(axes, CLOCKS, strict=True):
            x = np.mean([r[key][:n] for r in runs], axis=0)
            (line,) = ax.plot(x, mean, marker="o", markersize=3, label=label)
            ax.fill_between(x, mean - std, mean + std, alpha=0.2, color=line.get_color())
    for ax, (_, name) in zip(axes, CLOCKS, strict=True):
        for k, (label, value) in enumerate(baselines):
            ax.axhline(value, color="0.3", linestyle=("--", ":")[k % 2], linewidth=1, label=label)
        ax.set_xlabel(name)
        ax.set_yscale("symlog", linthresh=100.0)
        ax.set_ylim(top=0.0)  # every return is a penalty
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("evaluation return [-] (symmetric log scale)")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.suptitle(
        f"{env_id}: PPO in each action layer (mean +- std over seeds; rewards per 0.1 s), "
        "against env steps, simulated time and wall time"
    )
    fig.tight_layout(rect=(0, 0.12, 1, 1))  # room for the legend below the panels
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Write each env's figure and points."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--log-folder", type=Path, default=Path("agents/logs/action_spaces/study"))
    parser.add_argument("--out", type=Path, default=Path("agents/results/action_spaces"))
    args = parser.parse_args(argv)
    curves = collect(args.log_folder)
    if not curves:
        parser.error(f"no runs with evaluations under {args.log_folder}")
    for env_id, layers in curves.items():
        stem = env_name(env_id)
        out = args.out / stem
        out.mkdir(parents=True, exist_ok=True)
        plot(env_id, layers, out / f"learning_curves_{stem}.png", held_out_baselines(out / "results.json"))
        (out / f"curves_{stem}.json").write_text(json.dumps(layers, indent=1))
        print(f"wrote {out / f'learning_curves_{stem}.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
