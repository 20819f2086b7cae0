r"""Train the action-space study's PPO runs with each layer's tuned settings.

Reads the best complete trial of a layer's tuning on KukaObstacle-v2
(``agents/results/action_spaces/tuning/ghc_gym-KukaObstacle-v2/<layer>.json``, written by
``agents/tune_layer.py``) and runs ``ghc-gym train --algo ppo`` with its decision rate, layer
options and PPO values, one run per seed. On ``KukaCrossing-v1`` the same settings are reused; the
task-target layer's fixed hierarchy is carried over by task: obstacle ``avoid`` becomes
``avoid_a>avoid_b``, ``ee`` and ``posture`` keep their place.

Usage::

    python agents/action_space_runs.py --env ghc_gym/KukaObstacle-v2 --layer torque --seed 0 1 2
    python agents/action_space_runs.py --env ghc_gym/KukaCrossing-v1 --layer task_target --dry-run
    python agents/action_space_runs.py --layer torque --seed 0 --env-kwargs '{"preset": "real"}' \
        --log-folder agents/logs/action_spaces/real
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym

import ghc_gym  # noqa: F401  (registers the ids)
from ghc_gym.controller.priorities import parse_hierarchy

sys.path.insert(0, str(Path(__file__).resolve().parent))
import tune_layer  # noqa: E402  (agents/tune_layer.py: the tuned set-ups are built in one place)

TUNING = Path("agents/results/action_spaces/tuning/ghc_gym-KukaObstacle-v2")
#: Where the runs go: ``<log folder>/<layer>/ppo/<env>_<k>``.
LOG_FOLDER = Path("agents/logs/action_spaces/study")
#: The tuning env's tasks, in order.
TUNING_TASKS = ("avoid", "ee", "posture")


def carry_hierarchy(hierarchy: str, task_names: tuple[str, ...]) -> str:
    """``hierarchy`` over :data:`TUNING_TASKS` as a strict order of ``task_names`` (by name).

    ``avoid`` stands for every task whose name starts with ``avoid``, in their order.

    Raises:
        ValueError: ``hierarchy`` is not a strict order of the tuning tasks.
    """
    digits = hierarchy.split(">")
    order = [TUNING_TASKS[int(k) - 1] for k in digits if k in ("1", "2", "3")]
    if len(order) != len(digits) or sorted(order) != sorted(TUNING_TASKS):
        raise ValueError(f"hierarchy must be a strict order of {TUNING_TASKS}, got {hierarchy!r}")
    names = []
    for task in order:
        names += [n for n in task_names if n.startswith(task)] if task == "avoid" else [task]
    out = ">".join(str(task_names.index(n) + 1) for n in names)
    parse_hierarchy(out, len(task_names))  # a valid hierarchy of the env
    return out


def best_trial(layer: str, tuning: Path = TUNING) -> dict[str, Any]:
    """The best complete trial of ``layer``'s tuning."""
    path = tuning / f"{layer}.json"
    best = json.loads(path.read_text()).get("best")
    if not best:
        raise ValueError(f"{path} has no complete trial yet")
    return best


def train_command(
    env_id: str,
    layer: str,
    seeds: list[int],
    steps: int | None,
    tuning: Path = TUNING,
    extra_kwargs: dict[str, Any] | None = None,
    log_folder: Path = LOG_FOLDER,
) -> list[str]:
    """The ``ghc-gym train`` command line of ``layer``'s tuned settings on ``env_id``.

    The env set-up and PPO's values come from the tuner's own :func:`tune_layer.setup` and
    :func:`tune_layer.ppo_arguments`, evaluated for ``env_id``. ``extra_kwargs`` (a preset, the
    conditions of a randomised training) are added to the env's arguments; they may not replace
    one the tuning chose. The runs go to ``<log_folder>/<layer>/``.

    Raises:
        ValueError: ``extra_kwargs`` names an argument of the tuned set-up.
    """
    params = best_trial(layer, tuning)["params"]
    kwargs, episode = tune_layer.setup(env_id, layer, params)
    clash = sorted(set(extra_kwargs or {}) & set(kwargs))
    if clash:
        raise ValueError(f"extra_kwargs may not replace the tuned set-up's {clash}")
    kwargs.update(extra_kwargs or {})
    if "hierarchy" in kwargs.get("action_options", {}):
        names = tuple(gym.make(env_id).unwrapped.task_names)
        kwargs["action_options"]["hierarchy"] = carry_hierarchy(kwargs["action_options"]["hierarchy"], names)
    ppo = tune_layer.ppo_arguments(env_id, params)
    hyper = {
        k: ppo[k] for k in ("n_steps", "batch_size", "learning_rate", "ent_coef", "gamma", "policy_kwargs")
    }
    cmd = ["ghc-gym", "train", "--algo", "ppo", "--env", env_id, "--env-kwargs", json.dumps(kwargs)]
    cmd += ["--max-episode-steps", str(episode), "--seed", *map(str, seeds)]
    cmd += ["--log-folder", str(log_folder / layer), "--no-progress"]
    cmd += ["--eval-freq", "25000", "--eval-episodes", "5"]
    if steps is not None:
        cmd += ["--total-timesteps", str(steps)]
    cmd += ["--hyperparams", *(f"{k}={json.dumps(v)}" for k, v in hyper.items())]
    return cmd


def main(argv: list[str] | None = None) -> int:
    """Print or run the training command."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="ghc_gym/KukaObstacle-v2")
    parser.add_argument(
        "--layer", required=True, choices=["hierarchies", "torque", "joint_target", "task_target"]
    )
    parser.add_argument("--seed", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=None, help="env steps (default: the conf file's)")
    parser.add_argument("--tuning", type=Path, default=TUNING, help="the folder of the tunings' JSON files")
    parser.add_argument(
        "--env-kwargs",
        type=json.loads,
        default=None,
        help='JSON env arguments added to the tuned set-up, e.g. \'{"preset": "real"}\'',
    )
    parser.add_argument("--log-folder", type=Path, default=LOG_FOLDER, help="default: %(default)s")
    parser.add_argument("--dry-run", action="store_true", help="print the command only")
    args = parser.parse_args(argv)
    try:
        cmd = train_command(
            args.env, args.layer, args.seed, args.steps, args.tuning, args.env_kwargs, args.log_folder
        )
    except ValueError as exc:
        parser.error(f"--env-kwargs: {exc}")
    print(shlex.join(cmd), flush=True)
    return 0 if args.dry_run else subprocess.call(cmd, stdout=sys.stdout, stderr=sys.stderr)


if __name__ == "__main__":
    raise SystemExit(main())
