"""Train an agent on a ghc_gym env: PPO, SAC, TD3, DQN through rl-baselines3-zoo, or CMA-ES.

The SB3 algorithms run the zoo's own training (:mod:`ghc_gym.training.zoo`): the runs are in the
zoo's layout, ``<log-folder>/<algo>/<EnvName>_<N>/`` (``<EnvName>.zip``, ``best_model.zip``,
``evaluations.npz``, ``<EnvName>/config.yml``, ``args.yml``, ``vecnormalize.pkl``), plus
``timing.json`` (sampling and update time). ``--seed`` takes several seeds and trains one run
per seed. ``--trained-agent`` trains finished zoo runs on (:mod:`ghc_gym.training.resume`).
CMA-ES runs go under ``<log-folder>/cmaes/<EnvName>_<seed>/`` and hold
``best_profile.json``, ``cmaes_state.pkl`` (resumable), ``config.yml`` and ``evaluations.npz``.
The hyperparameter files ship in the package (``ghc_gym/hyperparams/<algo>.yml``);
``--conf-file`` names another.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ghc_gym.machine import limit_threads
from ghc_gym.training.cmaes import CMAESSettings, run_cmaes
from ghc_gym.training.config import (
    ALGOS,
    default_conf_file,
    env_name,
    load_hyperparams,
    parse_kwargs,
    parse_overrides,
)
from ghc_gym.training.resume import OFF_POLICY, hyperparameter_differences, resumable_run
from ghc_gym.training.zoo import ZOO_ALGOS, RunInfo, train_with_zoo

__all__ = ["add_train_arguments", "algo_class", "main", "read_run_config", "train"]

#: The env trained on when neither ``--env`` nor ``--trained-agent`` names one.
DEFAULT_ENV = "ghc_gym/KukaObstacle-v1"


def algo_class(algo: str) -> Any:
    """The stable-baselines3 class of ``algo`` (``ppo``, ``sac``, ``td3``, ``dqn``).

    Raises:
        SystemExit: stable-baselines3 is not installed.
        ValueError: another algorithm (such as a zoo run of ``a2c``).
    """
    try:
        import stable_baselines3 as sb3
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise SystemExit('training needs stable-baselines3: pip install "ghc-gym[train]"') from exc
    if algo not in ZOO_ALGOS:
        raise ValueError(
            f"algo must be one of {sorted(ZOO_ALGOS)} (the algorithms ghc_gym trains and plays), got {algo!r}"
        )
    return getattr(sb3, algo.upper())


def read_run_config(run_dir: str | Path) -> dict[str, Any]:
    """The configuration of a run folder, zoo or ghc-gym layout (empty if it is neither).

    Keys: ``algo``, ``env_id``, ``env_kwargs``, ``max_episode_steps``, ``seed``, ``hyperparams``.
    """
    from ghc_gym.training.zoo import zoo_run_config

    run_dir = Path(run_dir)
    zoo = zoo_run_config(run_dir)
    if zoo is not None:
        return {k: v for k, v in zoo.items() if k != "params_dir"}
    path = run_dir / "config.yml"
    if not path.is_file():
        return {}
    import yaml

    return yaml.safe_load(path.read_text()) or {}


def add_train_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the options of ``ghc-gym train`` to ``parser``."""
    parser.add_argument("--algo", choices=ALGOS, required=True, help="learning algorithm")
    parser.add_argument(
        "--env",
        default=None,
        help=f"env id (default: the --trained-agent runs' env, else {DEFAULT_ENV})",
    )
    parser.add_argument(
        "--env-kwargs", default=None, help="env keyword arguments: a YAML/JSON mapping or a file holding one"
    )
    parser.add_argument(
        "--seed",
        type=int,
        nargs="+",
        default=None,
        help="random seeds, one run each (default: the --trained-agent runs' seeds, else 0)",
    )
    parser.add_argument("--n-envs", type=int, default=None, help="parallel envs (SubprocVecEnv when > 1)")
    parser.add_argument(
        "--total-timesteps",
        type=int,
        default=None,
        help="env steps (default: the conf file's); with --trained-agent, env steps more",
    )
    parser.add_argument(
        "--max-episode-steps", type=int, default=None, help="shorter episodes (default: registered)"
    )
    parser.add_argument(
        "--eval-freq", type=int, default=10000, help="env steps between evaluations (<= 0: none)"
    )
    parser.add_argument("--eval-episodes", type=int, default=5, help="episodes per evaluation")
    parser.add_argument(
        "--log-folder", default="logs", help="runs go to LOG_FOLDER/ALGO/ENV_SEED (default: logs)"
    )
    parser.add_argument(
        "--conf-file",
        default=None,
        help="hyperparameters (default: the shipped ghc_gym/hyperparams/ALGO.yml)",
    )
    parser.add_argument(
        "--hyperparams", nargs="*", default=None, metavar="KEY=VALUE", help="override conf-file entries"
    )
    parser.add_argument(
        "--checkpoint-freq", type=int, default=0, help="env steps between checkpoints (0: none)"
    )
    parser.add_argument(
        "--trained-agent",
        nargs="+",
        default=None,
        metavar="RUN",
        help="train on from these zoo runs (folders or their .zip; one per seed), in their own "
        "set-up; SB3 algorithms only",
    )
    parser.add_argument(
        "--save-replay-buffer",
        action="store_true",
        help="keep an off-policy run's replay buffer (replay_buffer.pkl), so that it can be trained on",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--device", default="cpu", help="torch device (default: cpu)")
    parser.add_argument("-v", "--verbose", type=int, default=1)
    cluster = parser.add_argument_group("RLlib (--backend rllib, PPO only; the rllib extra)")
    cluster.add_argument(
        "--backend",
        choices=("sb3", "rllib"),
        default="sb3",
        help="sb3: stable-baselines3 through rl-baselines3-zoo (and the built-in CMA-ES); rllib: "
        "RLlib's PPO on a Ray cluster (default: %(default)s)",
    )
    cluster.add_argument("--address", default=None, help="a running Ray cluster (default: start a local one)")
    cluster.add_argument("--num-env-runners", type=int, default=None, help="env-runner processes (default 1)")
    cluster.add_argument(
        "--num-envs-per-env-runner", type=int, default=None, help="envs per env runner (default 1)"
    )
    return parser


#: The options that only the RLlib backend takes.
RLLIB_OPTIONS = ("address", "num_env_runners", "num_envs_per_env_runner")


def _resolve(args: argparse.Namespace, seed: int, resumed: RunInfo | None = None) -> dict[str, Any]:
    """The configuration of one run (one seed) from the command line and the conf file.

    Args:
        args: the parsed command line (``env`` and ``seed`` already resolved).
        seed: the run's seed.
        resumed: the run trained on from (``--trained-agent``), whose set-up the run keeps.
    """
    conf_file = Path(args.conf_file) if args.conf_file else default_conf_file(args.algo)
    hyper = load_hyperparams(conf_file, args.env)
    overrides = parse_overrides(args.hyperparams)
    hyper.update(overrides)
    if resumed is not None:
        if "env_kwargs" in overrides:
            raise ValueError("--hyperparams env_kwargs: a run trained on from --trained-agent keeps its own")
        n_envs = {} if args.n_envs is None else {"n_envs": int(args.n_envs)}
        differences = hyperparameter_differences(resumed.hyperparams, {**hyper, **n_envs})
        if differences:
            raise ValueError(
                f"--trained-agent {resumed.run_dir} was trained with other hyperparameters than "
                f"{conf_file}'s entry for {args.env} (with --hyperparams and --n-envs) gives "
                f"({'; '.join(differences)}): give the run's values (the file it was trained with "
                "through --conf-file, or --hyperparams, --n-envs)"
            )
    env_kwargs = dict(hyper.pop("env_kwargs", None) or {})
    env_kwargs.update(parse_kwargs(args.env_kwargs))
    if resumed is not None:
        env_kwargs = dict(resumed.env_kwargs)  # --env-kwargs is refused with --trained-agent
    n_envs = int(args.n_envs if args.n_envs is not None else hyper.pop("n_envs", 1))
    hyper.pop("n_envs", None)
    total = args.total_timesteps
    if total is None and args.algo == "cmaes":
        total = int(float(hyper.pop("n_timesteps")))
    hyper.pop("n_timesteps", None)
    if n_envs < 1 or (total is not None and total < 1):
        raise ValueError("--n-envs and --total-timesteps must be positive")
    return {
        "algo": args.algo,
        "env_id": args.env,
        "env_kwargs": env_kwargs,
        "seed": int(seed),
        "n_envs": n_envs,
        "n_envs_override": args.n_envs,
        "total_timesteps": total,
        "max_episode_steps": resumed.max_episode_steps if resumed is not None else args.max_episode_steps,
        "trained_agent": str(resumed.model_path) if resumed is not None else None,
        "eval_freq": int(args.eval_freq),
        "eval_episodes": int(args.eval_episodes),
        "checkpoint_freq": int(args.checkpoint_freq),
        "save_replay_buffer": bool(getattr(args, "save_replay_buffer", False)),
        "conf_file": str(conf_file),
        "overrides": overrides,
        "hyperparams": hyper,
        "device": args.device,
        "progress_bar": not args.no_progress,
        "verbose": int(args.verbose),
    }


def _write_config(config: dict[str, Any], run_dir: Path) -> None:
    import yaml

    kept = {k: v for k, v in config.items() if k not in ("overrides", "n_envs_override")}
    (run_dir / "config.yml").write_text(yaml.safe_dump(kept, sort_keys=False))


def train(config: dict[str, Any], log_folder: str | Path) -> Path:
    """Train as ``config`` says (see :func:`add_train_arguments`); return the run folder."""
    limit_threads()
    import ghc_gym  # noqa: F401

    if config["algo"] in ZOO_ALGOS:
        run_dir = train_with_zoo(config, log_folder)
        print(f"wrote {run_dir}")
        return run_dir
    run_dir = Path(log_folder) / config["algo"] / f"{env_name(config['env_id'])}_{config['seed']}"
    run_dir.mkdir(parents=True, exist_ok=True)
    _write_config(config, run_dir)
    settings = CMAESSettings(**config["hyperparams"])
    summary = run_cmaes(
        config["env_id"],
        config["env_kwargs"],
        run_dir,
        settings,
        seed=config["seed"],
        n_workers=config["n_envs"],
        max_episode_steps=config["max_episode_steps"],
        total_timesteps=config["total_timesteps"],
        verbose=config["verbose"],
    )
    print(f"best fitness {summary['fitness']:.2f} (generation {summary['generation']}); wrote {run_dir}")
    return run_dir


def _run_rllib(args: argparse.Namespace) -> int:
    """``ghc-gym train --backend rllib``: RLlib's PPO, one run per seed."""
    if args.algo != "ppo":
        raise SystemExit(f"ghc-gym train: --backend rllib runs PPO only, not {args.algo}")
    sb3_only = ("n_envs", "checkpoint_freq", "save_replay_buffer")
    ignored = [f"--{n.replace('_', '-')}" for n in sb3_only if getattr(args, n, None)]
    if ignored:
        raise SystemExit(f"ghc-gym train: {ignored} are options of the sb3 backend; use --num-env-runners")
    import importlib.util

    if importlib.util.find_spec("ray") is None or importlib.util.find_spec("ray.rllib") is None:
        raise SystemExit(
            "ghc-gym train: --backend rllib needs RLlib: pip install -e '.[rllib]' (in an environment of "
            "its own: RLlib pins gymnasium 1.2.2)"
        )
    from ghc_gym.training.rllib import train_rllib

    limit_threads()
    conf_file = Path(args.conf_file) if args.conf_file else default_conf_file("ppo")
    try:
        hyper = load_hyperparams(conf_file, args.env)
        hyper.update(parse_overrides(args.hyperparams))
        env_kwargs = dict(hyper.get("env_kwargs") or {})
        env_kwargs.update(parse_kwargs(args.env_kwargs))
    except (ValueError, KeyError, FileNotFoundError) as exc:
        raise SystemExit(f"ghc-gym train: {exc}") from exc
    hyper["env_kwargs"] = env_kwargs
    runners = 1 if args.num_env_runners is None else args.num_env_runners
    per_runner = 1 if args.num_envs_per_env_runner is None else args.num_envs_per_env_runner
    if runners < 0 or per_runner < 1:
        raise SystemExit("ghc-gym train: --num-env-runners must be >= 0 and --num-envs-per-env-runner >= 1")
    for seed in args.seed:
        run_dir = train_rllib(
            args.env,
            hyper,
            log_folder=args.log_folder,
            seed=int(seed),
            total_timesteps=args.total_timesteps,
            num_env_runners=runners,
            num_envs_per_env_runner=per_runner,
            address=args.address,
            max_episode_steps=args.max_episode_steps,
            eval_seeds=tuple(range(1000, 1000 + args.eval_episodes)) if args.eval_freq > 0 else (),
            verbose=args.verbose > 0,
        )
        print(f"wrote {run_dir}")
    return 0


def _default_env_and_seed(args: argparse.Namespace) -> None:
    """Set ``env`` and ``seed`` where the command line leaves them to their defaults."""
    args.env = DEFAULT_ENV if args.env is None else args.env
    args.seed = [0] if args.seed is None else args.seed


def _resumed_runs(args: argparse.Namespace) -> list[RunInfo | None]:
    """The runs of ``--trained-agent``, one per seed (None each without it); sets ``env`` and ``seed``.

    Raises:
        ValueError: a run is not resumable by ``--algo``, its env is not ``--env``, the runs are of
            several envs, their number is not the seeds', or an option would change their set-up.
    """
    paths = getattr(args, "trained_agent", None)
    if not paths:
        _default_env_and_seed(args)
        return [None] * len(args.seed)
    if args.algo not in ZOO_ALGOS:
        raise ValueError(f"--trained-agent resumes zoo runs of {', '.join(ZOO_ALGOS)}, not {args.algo}")
    setup = (("--env-kwargs", args.env_kwargs), ("--max-episode-steps", args.max_episode_steps))
    given = [option for option, value in setup if value is not None]
    if given:
        raise ValueError(f"{' and '.join(given)}: a run trained on from --trained-agent keeps its own set-up")
    repeated = sorted({p for p in paths if paths.count(p) > 1})
    if repeated:
        raise ValueError(f"--trained-agent names {', '.join(repeated)} more than once")
    runs = [resumable_run(path, args.algo) for path in paths]
    envs = sorted({info.env_id for info in runs})
    if len(envs) > 1:
        raise ValueError(
            f"--trained-agent names runs of several envs ({', '.join(envs)}); resume one env at a time"
        )
    if args.env is not None and args.env != envs[0]:
        raise ValueError(f"--trained-agent names {envs[0]} runs, not --env {args.env}")
    args.env = envs[0]
    if args.seed is None:
        args.seed = [int(info.seed) if info.seed is not None else 0 for info in runs]
    elif len(args.seed) != len(runs):
        raise ValueError(
            f"--seed gives {len(args.seed)} seeds for {len(runs)} --trained-agent runs; give one each"
        )
    return runs


def run(args: argparse.Namespace) -> int:
    """Run ``ghc-gym train`` from parsed arguments."""
    if getattr(args, "backend", "sb3") == "rllib":
        if getattr(args, "trained_agent", None):
            raise SystemExit("ghc-gym train: --trained-agent resumes zoo runs (the sb3 backend)")
        _default_env_and_seed(args)
        return _run_rllib(args)
    given = [f"--{n.replace('_', '-')}" for n in RLLIB_OPTIONS if getattr(args, n, None) is not None]
    if given:
        raise SystemExit(f"ghc-gym train: {given} are options of --backend rllib")
    if getattr(args, "save_replay_buffer", False) and args.algo not in OFF_POLICY:
        raise SystemExit(f"ghc-gym train: --save-replay-buffer: {args.algo} has no replay buffer")
    try:
        resumed = _resumed_runs(args)
        configs = [_resolve(args, seed, info) for seed, info in zip(args.seed, resumed, strict=True)]
    except (ValueError, KeyError, FileNotFoundError) as exc:
        raise SystemExit(f"ghc-gym train: {exc}") from exc
    for config in configs:
        train(config, args.log_folder)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``agents/train.py``."""
    parser = add_train_arguments(argparse.ArgumentParser(prog="train", description=__doc__.splitlines()[0]))
    return run(parser.parse_args(argv))
