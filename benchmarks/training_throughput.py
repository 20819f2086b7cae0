"""Training throughput: env steps/s of whole PPO runs, SB3 (the zoo) against RLlib, by worker count.

SB3 PPO through ``ghc-gym train`` with 1 and 2 envs (``SubprocVecEnv`` when 2; the run's
``timing.json``), and RLlib PPO through ``ghc-gym train --backend rllib`` with 1 and 2 env runners
(the last iteration's env steps/s, algorithm set-up excluded). Both read the same hyperparameters
(``ghc_gym/hyperparams/ppo.yml``) on the same env. Run each backend in its own environment (RLlib
pins Gymnasium 1.2.2) on an otherwise idle machine::

    python benchmarks/training_throughput.py --backend sb3          # the main environment
    python benchmarks/training_throughput.py --backend rllib        # the rllib environment

Writes ``benchmarks/results/training_throughput_<backend>.json`` and prints a table.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

from ghc_gym.machine import limit_threads
from ghc_gym.training.config import default_conf_file, load_hyperparams

RESULTS = Path(__file__).resolve().parent / "results"


def sb3_case(env_id: str, workers: int, steps: int, folder: Path) -> dict:
    """One SB3 PPO run through the zoo with ``workers`` envs; its env steps/s."""
    from ghc_gym.training.train import add_train_arguments, run

    args = add_train_arguments(argparse.ArgumentParser()).parse_args(
        [
            "--algo",
            "ppo",
            "--env",
            env_id,
            "--n-envs",
            str(workers),
            "--total-timesteps",
            str(steps),
            "--eval-freq",
            "0",
            "--log-folder",
            str(folder),
            "--no-progress",
            "-v",
            "0",
        ]
    )
    start = time.perf_counter()
    run(args)
    wall = time.perf_counter() - start
    (timing_file,) = folder.glob("ppo/*/timing.json")
    timing = json.loads(timing_file.read_text())
    return {
        "backend": "sb3",
        "workers": workers,
        "env_steps": timing["env_steps"],
        "env_steps_per_s": timing["env_steps_per_s"],
        "sampling_fraction": timing["sampling_fraction"],
        "wall_time_s": wall,
    }


def rllib_case(env_id: str, workers: int, steps: int, folder: Path) -> dict:
    """One RLlib PPO run with ``workers`` env runners on a local Ray instance; its env steps/s."""
    from ghc_gym.training.rllib import train_rllib

    hp = load_hyperparams(default_conf_file("ppo"), env_id)
    start = time.perf_counter()
    run = train_rllib(
        env_id, hp, log_folder=folder, total_timesteps=steps, num_env_runners=workers, verbose=False
    )
    wall = time.perf_counter() - start
    history = json.loads((run / "ghc_gym_run.json").read_text())["history"]
    last = history[-1]
    return {
        "backend": "rllib",
        "workers": workers,
        "env_steps": last["env_steps"],
        "env_steps_per_s": last["env_steps_per_s"],
        "wall_time_s": wall,
    }


def main() -> int:
    """Run the cases of one backend (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", choices=("sb3", "rllib"), required=True)
    parser.add_argument("--env", default="ghc_gym/KukaObstacle-v2")
    parser.add_argument("--steps", type=int, default=6144, help="env steps per run")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    limit_threads()
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    case = sb3_case if args.backend == "sb3" else rllib_case
    rows = []
    for workers in args.workers:
        with tempfile.TemporaryDirectory() as tmp:
            rows.append(case(args.env, workers, args.steps, Path(tmp)))
        print(
            f"{args.backend} {workers} worker(s): {rows[-1]['env_steps_per_s']:.0f} env steps/s", flush=True
        )
    out = {
        "env_id": args.env,
        "steps": args.steps,
        "machine": {
            "cpus": os.cpu_count(),
            "platform": platform.platform(),
            "python": platform.python_version(),
        },
        "rows": rows,
    }
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f"training_throughput_{args.backend}.json"
    path.write_text(json.dumps(out, indent=2))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
