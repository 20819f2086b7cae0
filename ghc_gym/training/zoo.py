"""Training with rl-baselines3-zoo: ``ghc-gym train`` runs the zoo's own training for the SB3 algorithms.

``ghc-gym train --algo ppo --env ID --seed 0 1 2`` runs, once per seed, what

    python -m rl_zoo3.train --algo ppo --env ID --gym-packages ghc_gym
        --conf-file <ghc_gym/hyperparams/ppo.yml> --seed 0 -f logs ...

runs: the zoo parses the same arguments and its ``ExperimentManager`` reads the same
hyperparameter file, builds the same envs, wrappers, normalization and callbacks, trains and
saves in its layout, so that the zoo's tools (``rl_zoo3.enjoy``, ``record_video``,
``plot_train``, Optuna tuning with ``-optimize``) work on the runs. One thing is added: the time
spent sampling (env steps, with the evaluation callback's episodes) and in gradient updates,
written to ``timing.json`` in the run folder.

A zoo run ``<log>/<algo>/<EnvName>_<N>/`` holds ``<EnvName>.zip`` (the final model),
``best_model.zip`` and ``evaluations.npz`` (the zoo's evaluation callback),
``<EnvName>/config.yml`` (the hyperparameters), ``<EnvName>/args.yml`` (the command line),
``<EnvName>/vecnormalize.pkl`` and the monitor files; ``<EnvName>`` is the id with ``/``
replaced by ``-``. :func:`read_run` reads it (and the layout of the runs that ``ghc-gym train``
wrote before it used the zoo: ``model.zip`` and ``config.yml``).
"""

from __future__ import annotations

import json
import sys
import time
from collections import OrderedDict
from collections.abc import Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = [
    "ZOO_ALGOS",
    "RunInfo",
    "read_run",
    "train_with_zoo",
    "zoo_arguments",
    "zoo_env_name",
    "zoo_run_config",
]

#: The algorithms ``ghc-gym train`` runs through the zoo.
ZOO_ALGOS = ("ppo", "sac", "td3", "dqn")


def zoo_env_name(env_id: str) -> str:
    """The zoo's file name of an env id: ``ghc_gym/KukaObstacle-v2`` -> ``ghc_gym-KukaObstacle-v2``."""
    name = env_id.replace("/", "-")
    return name.split(":")[-1]


def _python_literal(value: Any) -> str:
    """``value`` as the zoo's command line wants it (it evaluates ``key:value`` as Python)."""
    return repr(value)


def zoo_arguments(config: dict[str, Any], log_folder: str | Path) -> list[str]:
    """The ``rl_zoo3.train`` command line of a resolved ``ghc-gym train`` configuration.

    Args:
        config: from ``ghc_gym.training.train`` (``algo``, ``env_id``, ``seed``, ``conf_file``,
            ``total_timesteps``, ``env_kwargs``, ``overrides``, ``n_envs``, ``trained_agent``, ...).
        log_folder: the zoo's ``-f``.
    """
    argv = [
        "--algo",
        config["algo"],
        "--env",
        config["env_id"],
        "--gym-packages",
        "ghc_gym",
        "--conf-file",
        str(config["conf_file"]),
        "--seed",
        str(config["seed"]),
        "-f",
        str(log_folder),
        "--eval-freq",
        str(config["eval_freq"] if config["eval_freq"] > 0 else -1),
        "--eval-episodes",
        str(config["eval_episodes"]),
        "--device",
        str(config["device"]),
        "--verbose",
        str(config["verbose"]),
        "-tb",
        str(Path(log_folder) / "tensorboard"),
        "--num-threads",
        "1",
    ]
    if config.get("total_timesteps"):
        argv += ["-n", str(config["total_timesteps"])]
    if config.get("trained_agent"):
        argv += ["--trained-agent", str(config["trained_agent"])]
    if config.get("save_replay_buffer"):
        argv += ["--save-replay-buffer"]
    if config.get("checkpoint_freq", 0) > 0:
        argv += ["--save-freq", str(config["checkpoint_freq"])]
    env_kwargs = dict(config.get("env_kwargs") or {})
    if config.get("max_episode_steps"):
        env_kwargs["max_episode_steps"] = int(config["max_episode_steps"])
    if env_kwargs:
        argv += ["--env-kwargs", *(f"{k}:{_python_literal(v)}" for k, v in env_kwargs.items())]
    overrides = dict(config.get("overrides") or {})
    if config.get("trained_agent"):
        # the zoo builds a resumed run's envs from the file's env kwargs unless the command line
        # gives some: the run's own (even none) go to it as a hyperparameter too
        overrides["env_kwargs"] = env_kwargs
    if config.get("n_envs_override"):
        overrides["n_envs"] = int(config["n_envs_override"])
    if overrides:
        argv += ["--hyperparams", *(f"{k}:{_python_literal(v)}" for k, v in overrides.items())]
    if config.get("n_envs", 1) > 1:
        argv += ["--vec-env", "subproc"]
    if config.get("progress_bar"):
        argv += ["--progress"]
    return argv


def _timed_manager(base: type) -> type:
    """The zoo's ExperimentManager, measuring sampling and gradient-update time."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Timer(BaseCallback):
        """Wall time of the rollouts (with the evaluations inside them) and of the updates between."""

        def __init__(self) -> None:
            super().__init__()
            self.sampling = 0.0
            self.start = self._mark = time.perf_counter()
            self.rollouts = 0

        def _on_rollout_start(self) -> None:
            self._mark = time.perf_counter()

        def _on_rollout_end(self) -> None:
            self.sampling += time.perf_counter() - self._mark
            self.rollouts += 1

        def _on_step(self) -> bool:
            return True

    class TimedExperimentManager(base):
        #: The run folder of the last training (set when it starts).
        save_dir: Path | None = None

        def learn(self, model: Any) -> None:
            type(self).save_dir = Path(self.save_path)
            timer = Timer()
            self.callbacks = [*self.callbacks, timer]
            try:
                super().learn(model)
            finally:
                total = time.perf_counter() - timer.start
                steps = int(model.num_timesteps)
                timing = {
                    "env_steps": steps,
                    "wall_time_s": total,
                    "env_steps_per_s": steps / total if total > 0 else 0.0,
                    "sampling_s": timer.sampling,
                    "updates_s": total - timer.sampling,
                    "sampling_fraction": timer.sampling / total if total > 0 else 0.0,
                    "n_envs": int(self.n_envs),
                }
                Path(self.save_path).mkdir(parents=True, exist_ok=True)
                (Path(self.save_path) / "timing.json").write_text(json.dumps(timing, indent=2))
                print(
                    f"{steps} env steps in {total:.1f} s ({timing['env_steps_per_s']:.0f} steps/s; "
                    f"sampling {100 * timing['sampling_fraction']:.0f} %)"
                )

    return TimedExperimentManager


@contextmanager
def _argv(argv: Sequence[str]):
    saved = sys.argv
    sys.argv = ["rl_zoo3.train", *argv]
    try:
        yield
    finally:
        sys.argv = saved


def train_with_zoo(config: dict[str, Any], log_folder: str | Path) -> Path:
    """Run the zoo's training for ``config`` (see :func:`zoo_arguments`); return the run folder."""
    import rl_zoo3.train as zoo_train

    argv = zoo_arguments(config, log_folder)
    if config.get("verbose", 1):
        print("python -m rl_zoo3.train " + " ".join(_shell_quote(a) for a in argv))
    base = zoo_train.ExperimentManager
    manager = _timed_manager(base)
    zoo_train.ExperimentManager = manager
    try:
        with _argv(argv):
            zoo_train.train()
    finally:
        zoo_train.ExperimentManager = base
    if manager.save_dir is None:  # pragma: no cover - the zoo always trains
        raise RuntimeError(f"the zoo trained no run under {Path(log_folder) / config['algo']}")
    return manager.save_dir


def _shell_quote(text: str) -> str:
    import shlex

    return shlex.quote(text)


# ---------------------------------------------------------------------------------- reading runs
def _yaml_loader():
    """A safe YAML loader that also reads the zoo's ``OrderedDict`` tags (and nothing else)."""
    import yaml

    class Loader(yaml.SafeLoader):
        pass

    def ordered(loader: Any, node: Any) -> OrderedDict:
        pairs = loader.construct_sequence(node.value[0], deep=True) if node.value else []
        return OrderedDict((k, v) for k, v in pairs)

    Loader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", ordered)
    return yaml, Loader


def load_zoo_yaml(path: Path) -> dict[str, Any]:
    """A zoo ``config.yml`` or ``args.yml`` as a plain dict (no Python objects are built)."""
    yaml, loader = _yaml_loader()
    value = yaml.load(path.read_text(), Loader=loader) or {}
    return _plain(value)


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


@dataclass
class RunInfo:
    """What a saved training run says about itself.

    Attributes:
        run_dir: the run folder.
        layout: ``"zoo"`` or ``"ghc_gym"`` (runs written before training used the zoo).
        algo: ``ppo``, ``sac``, ``td3`` or ``dqn``.
        env_id: the env id trained on.
        env_kwargs: the env keyword arguments of training (``max_episode_steps`` apart).
        max_episode_steps: the episode limit of training (None: the registered one).
        env_wrapper: the hyperparameter file's ``env_wrapper`` entry (None: none).
        seed: the training seed.
        model_path: the final model.
        best_model_path: the evaluation callback's best model (None if there is none).
        vecnormalize_path: the normalization statistics (None if there are none).
        hyperparams: the run's hyperparameters.
    """

    run_dir: Path
    layout: str
    algo: str
    env_id: str
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    max_episode_steps: int | None = None
    env_wrapper: Any = None
    seed: int | None = None
    model_path: Path | None = None
    best_model_path: Path | None = None
    vecnormalize_path: Path | None = None
    hyperparams: dict[str, Any] = field(default_factory=dict)


def _zoo_params_dir(run_dir: Path) -> Path | None:
    for sub in sorted(run_dir.iterdir()) if run_dir.is_dir() else ():
        if sub.is_dir() and (sub / "args.yml").is_file() and (sub / "config.yml").is_file():
            return sub
    return None


def zoo_run_config(run_dir: str | Path) -> dict[str, Any] | None:
    """The configuration of a zoo run folder, or None if it is not one.

    Keys: ``algo``, ``env_id``, ``env_kwargs`` (``max_episode_steps`` apart),
    ``max_episode_steps``, ``seed``, ``hyperparams`` and ``params_dir`` (``<EnvName>/``).
    """
    params = _zoo_params_dir(Path(run_dir))
    if params is None:
        return None
    args = load_zoo_yaml(params / "args.yml")
    hyper = load_zoo_yaml(params / "config.yml")
    # the zoo's rule: the command line's env kwargs replace the file's
    env_kwargs = dict(args.get("env_kwargs") or hyper.get("env_kwargs") or {})
    steps = env_kwargs.pop("max_episode_steps", None)
    return {
        "algo": str(args.get("algo", "")),
        "env_id": str(args.get("env", "")),
        "env_kwargs": env_kwargs,
        "max_episode_steps": int(steps) if steps else None,
        "seed": args.get("seed"),
        "hyperparams": hyper,
        "params_dir": params,
    }


def read_run(path: str | Path) -> RunInfo:
    """Read a run folder or a model file inside one (zoo or ``ghc-gym train`` layout).

    Raises:
        FileNotFoundError: no run there (the message says what was looked for).
        ValueError: the run does not name a stable-baselines3 algorithm.
    """
    path = Path(path)
    model_file = path if path.suffix == ".zip" else None
    if model_file is not None and not model_file.is_file():
        raise FileNotFoundError(f"no model file {path}")
    run_dir = path.parent if model_file is not None else path
    if (run_dir / "args.yml").is_file() and zoo_run_config(run_dir.parent) is not None:
        raise FileNotFoundError(
            f"{path} is the parameters folder of the zoo run {run_dir.parent}; name the run folder"
        )
    zoo = zoo_run_config(run_dir)
    if zoo is not None:
        params = zoo["params_dir"]
        final = run_dir / f"{params.name}.zip"
        best = run_dir / "best_model.zip"
        stats = params / "vecnormalize.pkl"
        info = RunInfo(
            run_dir=run_dir,
            layout="zoo",
            algo=zoo["algo"],
            env_id=zoo["env_id"],
            env_kwargs=zoo["env_kwargs"],
            max_episode_steps=zoo["max_episode_steps"],
            env_wrapper=zoo["hyperparams"].get("env_wrapper"),
            seed=zoo["seed"],
            model_path=model_file or (final if final.is_file() else None),
            best_model_path=best if best.is_file() else None,
            vecnormalize_path=stats if stats.is_file() else None,
            hyperparams=zoo["hyperparams"],
        )
    elif (run_dir / "config.yml").is_file():
        import yaml

        config = yaml.safe_load((run_dir / "config.yml").read_text()) or {}
        hyper = dict(config.get("hyperparams") or {})
        stats = run_dir / "vecnormalize.pkl"
        final = run_dir / "model.zip"
        best = run_dir / "best_model.zip"
        info = RunInfo(
            run_dir=run_dir,
            layout="ghc_gym",
            algo=str(config.get("algo", "")),
            env_id=str(config.get("env_id", "")),
            env_kwargs=dict(config.get("env_kwargs") or {}),
            max_episode_steps=config.get("max_episode_steps"),
            env_wrapper=hyper.get("env_wrapper"),
            seed=config.get("seed"),
            model_path=model_file or (final if final.is_file() else None),
            best_model_path=best if best.is_file() else None,
            vecnormalize_path=stats if stats.is_file() else None,
            hyperparams=hyper,
        )
    else:
        raise FileNotFoundError(
            f"no training run at {path}: expected a zoo run (<EnvName>.zip and <EnvName>/args.yml) "
            "or a ghc-gym run (model.zip and config.yml)"
        )
    if info.algo not in ZOO_ALGOS:
        raise ValueError(
            f"the run at {run_dir} does not name a stable-baselines3 algorithm (got {info.algo!r})"
        )
    if info.model_path is None or not info.model_path.is_file():
        raise FileNotFoundError(
            f"the run at {run_dir} has no saved model (training still running, it failed, or only "
            "its statistics were kept)"
        )
    return info
