"""Train an agent on a ghc_gym env: PPO, SAC, TD3, DQN (on discrete hierarchies) or CMA-ES.

Everything of a run goes under ``<log-folder>/<algo>/<EnvName>_<seed>/``: ``model.zip``,
``vecnormalize.pkl`` (when observations or rewards are normalized), ``config.yml`` (the resolved
settings), ``tb/`` (tensorboard), ``checkpoints/``, ``best_model.zip`` and ``evaluations.npz``
(EvalCallback). CMA-ES runs hold ``best_profile.json``, ``cmaes_state.pkl`` (resumable) and
``evaluations.npz`` instead.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ghc_gym.machine import limit_threads
from ghc_gym.training.cmaes import CMAESSettings, run_cmaes
from ghc_gym.training.config import (
    ALGOS,
    RUN_KEYS,
    default_conf_file,
    env_name,
    load_hyperparams,
    make_wrapper,
    parse_kwargs,
    parse_overrides,
)

__all__ = ["add_train_arguments", "algo_class", "main", "read_run_config", "train"]


def algo_class(algo: str) -> Any:
    """The stable-baselines3 class of ``algo`` (``ppo``, ``sac``, ``td3``, ``dqn``).

    Raises:
        SystemExit: stable-baselines3 is not installed.
        KeyError: an unknown algorithm.
    """
    try:
        import stable_baselines3 as sb3
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise SystemExit('training needs stable-baselines3: pip install "ghc-gym[train]"') from exc
    return getattr(sb3, {"ppo": "PPO", "sac": "SAC", "td3": "TD3", "dqn": "DQN"}[algo])


def read_run_config(run_dir: str | Path) -> dict[str, Any]:
    """The resolved ``config.yml`` of a run (empty if there is none)."""
    path = Path(run_dir) / "config.yml"
    if not path.is_file():
        return {}
    import yaml

    return yaml.safe_load(path.read_text()) or {}


def add_train_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the options of ``ghc-gym train`` to ``parser``."""
    parser.add_argument("--algo", choices=ALGOS, required=True, help="learning algorithm")
    parser.add_argument("--env", default="ghc_gym/KukaObstacle-v1", help="env id (default: %(default)s)")
    parser.add_argument(
        "--env-kwargs", default=None, help="env keyword arguments: a YAML/JSON mapping or a file holding one"
    )
    parser.add_argument("--seed", type=int, default=0, help="random seed (default: %(default)s)")
    parser.add_argument("--n-envs", type=int, default=None, help="parallel envs (SubprocVecEnv when > 1)")
    parser.add_argument(
        "--total-timesteps", type=int, default=None, help="env steps (default: the conf file's)"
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
        "--conf-file", default=None, help="hyperparameters (default: agents/hyperparams/ALGO.yml)"
    )
    parser.add_argument(
        "--hyperparams", nargs="*", default=None, metavar="KEY=VALUE", help="override conf-file entries"
    )
    parser.add_argument(
        "--checkpoint-freq", type=int, default=0, help="env steps between checkpoints (0: none)"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--device", default="cpu", help="torch device (default: cpu)")
    parser.add_argument("-v", "--verbose", type=int, default=1)
    return parser


def _resolve(args: argparse.Namespace) -> dict[str, Any]:
    conf_file = Path(args.conf_file) if args.conf_file else default_conf_file(args.algo)
    hyper = load_hyperparams(conf_file, args.env)
    hyper.update(parse_overrides(args.hyperparams))
    env_kwargs = dict(hyper.pop("env_kwargs", None) or {})
    env_kwargs.update(parse_kwargs(args.env_kwargs))
    n_envs = int(args.n_envs if args.n_envs is not None else hyper.pop("n_envs", 1))
    hyper.pop("n_envs", None)
    total = int(args.total_timesteps if args.total_timesteps is not None else float(hyper.pop("n_timesteps")))
    hyper.pop("n_timesteps", None)
    if n_envs < 1 or total < 1:
        raise ValueError("--n-envs and --total-timesteps must be positive")
    return {
        "algo": args.algo,
        "env_id": args.env,
        "env_kwargs": env_kwargs,
        "seed": int(args.seed),
        "n_envs": n_envs,
        "total_timesteps": total,
        "max_episode_steps": args.max_episode_steps,
        "eval_freq": int(args.eval_freq),
        "eval_episodes": int(args.eval_episodes),
        "checkpoint_freq": int(args.checkpoint_freq),
        "conf_file": str(conf_file),
        "hyperparams": hyper,
        "device": args.device,
        "progress_bar": not args.no_progress,
        "verbose": int(args.verbose),
    }


def _env_factory(env_id: str, env_kwargs: dict[str, Any], max_episode_steps: int | None, wrapper_spec: Any):
    def make():
        limit_threads()
        import gymnasium as gym

        import ghc_gym  # noqa: F401

        kwargs = dict(env_kwargs)
        if max_episode_steps:
            kwargs["max_episode_steps"] = int(max_episode_steps)
        return gym.make(env_id, **kwargs)

    return make


def make_vec_env(config: dict[str, Any], n_envs: int, seed: int, monitor_dir: str | None = None):
    """The (possibly parallel) vectorized env of a run, with Monitor and the conf file's wrapper."""
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    wrapper_spec = config["hyperparams"].get("env_wrapper")
    factory = _env_factory(config["env_id"], config["env_kwargs"], config["max_episode_steps"], wrapper_spec)
    return sb3_make_vec_env(
        factory,
        n_envs=n_envs,
        seed=seed,
        monitor_dir=monitor_dir,
        wrapper_class=make_wrapper(wrapper_spec),
        vec_env_cls=SubprocVecEnv if n_envs > 1 else DummyVecEnv,
    )


def _schedule(value: Any) -> Any:
    """The zoo's ``lin_<value>`` strings as linear schedules."""
    if isinstance(value, str) and value.startswith("lin_"):
        initial = float(value[4:])
        return lambda progress: progress * initial
    return float(value) if isinstance(value, str) else value


def _model_kwargs(config: dict[str, Any], n_actions: int | None) -> dict[str, Any]:
    import numpy as np

    kwargs = {k: v for k, v in config["hyperparams"].items() if k not in RUN_KEYS}
    policy = kwargs.pop("policy", "MlpPolicy")
    for key in ("learning_rate", "clip_range", "clip_range_vf"):
        if key in kwargs:
            kwargs[key] = _schedule(kwargs[key])
    if isinstance(kwargs.get("policy_kwargs"), str):
        raise ValueError("policy_kwargs must be a YAML mapping (strings are not evaluated)")
    if "train_freq" in kwargs and isinstance(kwargs["train_freq"], list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    noise_type = kwargs.pop("noise_type", None)
    noise_std = float(kwargs.pop("noise_std", 0.1))
    if noise_type is not None:
        from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

        cls = {"normal": NormalActionNoise, "ornstein-uhlenbeck": OrnsteinUhlenbeckActionNoise}[noise_type]
        kwargs["action_noise"] = cls(np.zeros(n_actions), noise_std * np.ones(n_actions))
    return {"policy": policy, **kwargs}


def _normalize_kwargs(config: dict[str, Any]) -> dict[str, Any] | None:
    spec = config["hyperparams"].get("normalize", False)
    if spec is False or spec is None:
        return None
    kwargs = dict(spec) if isinstance(spec, dict) else {}
    if "gamma" in config["hyperparams"]:
        kwargs["gamma"] = float(config["hyperparams"]["gamma"])
    return kwargs


def run_dir_of(config: dict[str, Any], log_folder: str | Path) -> Path:
    """``<log_folder>/<algo>/<EnvName>_<seed>``."""
    return Path(log_folder) / config["algo"] / f"{env_name(config['env_id'])}_{config['seed']}"


def _write_config(config: dict[str, Any], run_dir: Path) -> None:
    import yaml

    (run_dir / "config.yml").write_text(yaml.safe_dump(config, sort_keys=False))


def train(config: dict[str, Any], log_folder: str | Path) -> Path:
    """Train as ``config`` says (see :func:`add_train_arguments`); return the run folder."""
    limit_threads()
    import ghc_gym  # noqa: F401

    run_dir = run_dir_of(config, log_folder)
    run_dir.mkdir(parents=True, exist_ok=True)
    _write_config(config, run_dir)
    if config["algo"] == "cmaes":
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

    from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
    from stable_baselines3.common.vec_env import VecNormalize

    limit_threads()
    cls = algo_class(config["algo"])
    env = make_vec_env(config, config["n_envs"], config["seed"], monitor_dir=str(run_dir / "monitor"))
    norm = _normalize_kwargs(config)
    if norm is not None:
        env = VecNormalize(env, **norm)
    callbacks = []
    if config["eval_freq"] > 0:
        eval_env = make_vec_env(config, 1, config["seed"] + 10_000)
        if norm is not None:
            eval_env = VecNormalize(eval_env, **{**norm, "training": False, "norm_reward": False})
        callbacks.append(
            EvalCallback(
                eval_env,
                n_eval_episodes=config["eval_episodes"],
                eval_freq=max(config["eval_freq"] // config["n_envs"], 1),
                log_path=str(run_dir),
                best_model_save_path=str(run_dir),
                deterministic=True,
                verbose=config["verbose"],
            )
        )
    if config["checkpoint_freq"] > 0:
        callbacks.append(
            CheckpointCallback(
                max(config["checkpoint_freq"] // config["n_envs"], 1),
                str(run_dir / "checkpoints"),
                name_prefix="model",
                save_vecnormalize=True,
            )
        )
    n_actions = env.action_space.shape[0] if env.action_space.shape else None
    kwargs = _model_kwargs(config, n_actions)
    model = cls(
        env=env,
        seed=config["seed"],
        tensorboard_log=str(run_dir / "tb"),
        device=config["device"],
        verbose=config["verbose"],
        **kwargs,
    )
    start = time.perf_counter()
    try:
        model.learn(config["total_timesteps"], callback=callbacks, progress_bar=config["progress_bar"])
    finally:
        model.save(run_dir / "model.zip")
        if norm is not None:
            env.save(str(run_dir / "vecnormalize.pkl"))
        env.close()
        for cb in callbacks:
            if isinstance(cb, EvalCallback):
                cb.eval_env.close()
    print(
        f"trained {config['total_timesteps']} steps in {time.perf_counter() - start:.1f} s; wrote {run_dir}"
    )
    return run_dir


def run(args: argparse.Namespace) -> int:
    """Run ``ghc-gym train`` from parsed arguments."""
    try:
        config = _resolve(args)
    except (ValueError, KeyError, FileNotFoundError) as exc:
        raise SystemExit(f"ghc-gym train: {exc}") from exc
    train(config, args.log_folder)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``agents/train.py``."""
    parser = add_train_arguments(argparse.ArgumentParser(prog="train", description=__doc__.splitlines()[0]))
    return run(parser.parse_args(argv))
