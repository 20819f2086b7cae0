"""Learning curves: mean and std over seeds against env steps, per env set-up and algorithm.

Reads every ``evaluations.npz`` (written by EvalCallback, and by CMA-ES once per generation)
under a log folder, with the run's ``config.yml`` beside it for the env, its keyword arguments,
the algorithm and the seed. Runs of one env id with different keyword arguments (another preset,
control rate or phase order) are different set-ups, with returns on different scales: each set-up
gets its own figure.
"""

from __future__ import annotations

import argparse
import re
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ghc_gym.training.config import env_name

__all__ = ["collect_curves", "main", "plot_learning_curves", "setup_label"]


def setup_label(env_id: str, env_kwargs: dict | None, max_episode_steps: int | None = None) -> str:
    """``env_id`` followed by its keyword arguments, sorted: ``"ghc_gym/X-v1 {preset: real}"``."""
    kwargs = dict(env_kwargs or {})
    if max_episode_steps:
        kwargs["max_episode_steps"] = int(max_episode_steps)
    if not kwargs:
        return env_id
    return env_id + " {" + ", ".join(f"{k}: {kwargs[k]}" for k in sorted(kwargs)) + "}"


def _file_stem(label: str) -> str:
    name, _, kwargs = label.partition(" ")
    stem = env_name(name)
    if kwargs:
        stem += "_" + "_".join(
            re.sub(r"[^A-Za-z0-9.]+", "-", part.strip(" {}")).strip("-") for part in kwargs.split(",")
        )
    return stem


def collect_curves(log_folder: str | Path) -> dict[str, dict[str, list[tuple[int, np.ndarray, np.ndarray]]]]:
    """``{set-up: {algo: [(seed, timesteps, mean return per evaluation), ...]}}`` of the runs.

    A set-up is :func:`setup_label` of the run's env id, env keyword arguments and episode limit.
    """
    from ghc_gym.training.train import read_run_config

    curves: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for path in sorted(Path(log_folder).rglob("evaluations.npz")):
        config = read_run_config(path.parent)
        if not config:
            continue
        data = np.load(path)
        if len(data["timesteps"]) == 0:
            continue
        returns = np.asarray(data["results"], dtype=float).reshape(len(data["timesteps"]), -1).mean(axis=1)
        label = setup_label(config["env_id"], config.get("env_kwargs"), config.get("max_episode_steps"))
        curves[label][config["algo"]].append((int(config["seed"]), data["timesteps"], returns))
    return {env: dict(algos) for env, algos in curves.items()}


def plot_learning_curves(log_folder: str | Path, out: str | Path | None = None) -> list[Path]:
    """One PNG per env set-up: each algorithm's mean return over seeds (line) +- std (band).

    The file is ``learning_curves_<EnvName>.png``, with the set-up's keyword arguments appended
    to the name when there are any (``learning_curves_KukaObstacle-v1_preset-real.png``).

    Runs of different lengths are compared on the evaluation points all of them reached.

    Args:
        log_folder: the folder the runs were trained into.
        out: output folder (default: ``log_folder``).

    Returns:
        The PNG files written.
    """
    from ghc_gym.plotting import pyplot, save

    plt = pyplot()
    out_dir = Path(out) if out is not None else Path(log_folder)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for env_id, algos in sorted(collect_curves(log_folder).items()):
        fig, ax = plt.subplots(figsize=(8, 4.5))
        for algo, runs in sorted(algos.items()):
            n = min(len(t) for _, t, _ in runs)
            steps = np.mean([t[:n] for _, t, _ in runs], axis=0)
            values = np.array([r[:n] for _, _, r in runs])
            mean, std = values.mean(axis=0), values.std(axis=0)
            seeds = f"{len(runs)} seed" + ("" if len(runs) == 1 else "s")
            ax.plot(steps, mean, marker="o", markersize=3, label=f"{algo} ({seeds})")
            ax.fill_between(steps, mean - std, mean + std, alpha=0.25)
        ax.set_xlabel("env steps")
        ax.set_ylabel("evaluation return (mean +- std over seeds)")
        ax.set_title(f"{env_id}: learning curves", fontsize=10 if len(env_id) < 60 else 8)
        ax.legend(loc="lower right")
        path = out_dir / f"learning_curves_{_file_stem(env_id)}.png"
        save(fig, path)
        written.append(path)
    return written


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``agents/plot_curves.py``."""
    parser = argparse.ArgumentParser(prog="plot_curves", description=__doc__.splitlines()[0])
    parser.add_argument("--log-folder", default="logs", help="the runs' folder (default: %(default)s)")
    parser.add_argument("--out", default=None, help="output folder (default: the log folder)")
    args = parser.parse_args(argv)
    for path in plot_learning_curves(args.log_folder, args.out):
        print(f"wrote {path}")
    return 0
