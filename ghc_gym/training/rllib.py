"""PPO on a ghc_gym env through RLlib (``ghc-gym train --backend rllib``), on one machine or a cluster.

RLlib (Ray's RL library, its current API stack) runs env runners on every node of a Ray cluster
and one learner; this module maps the shipped hyperparameter files onto its PPO, trains, saves a
checkpoint with the resolved config, and restores the policy for ``ghc-gym evaluate --policy
rllib:CHECKPOINT``. Install it with ``pip install -e ".[rllib]"`` (RLlib pins its own Gymnasium).

The env is created in every env-runner process by :func:`make_env`, registered under
:data:`ENV_NAME` with ``tune.register_env``: it imports ``ghc_gym`` first (RLlib's runners
would otherwise not know the ids).

Hyperparameters mapped from the zoo's PPO entries (:data:`MAPPED`): ``learning_rate`` (a constant),
``n_steps * n_envs`` (the rollout of one update), ``batch_size``, ``n_epochs``, ``gamma``,
``gae_lambda``, ``clip_range``, ``ent_coef``, ``vf_coef``, ``max_grad_norm``,
``policy_kwargs.net_arch`` (the policy's hidden sizes; RLlib's value network takes the same),
``normalize.norm_obs`` (a mean-std filter in front of the module); the keys that do not map are
listed in the saved config under ``unmapped``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ghc_gym.training.rllib_policy import RUN_FILE

__all__ = ["ENV_NAME", "MAPPED", "RUN_FILE", "make_env", "ppo_config", "train_rllib"]

#: The name the env creator is registered under (the env id and kwargs go in its config).
ENV_NAME = "ghc_gym_env"
#: Zoo PPO keys and what they become in RLlib's PPO config.
MAPPED = {
    "learning_rate": "lr",
    "n_steps": "train_batch_size_per_learner (times n_envs)",
    "n_envs": "train_batch_size_per_learner (times n_steps)",
    "batch_size": "minibatch_size",
    "n_epochs": "num_epochs",
    "gamma": "gamma",
    "gae_lambda": "lambda_",
    "clip_range": "clip_param",
    "ent_coef": "entropy_coeff",
    "vf_coef": "vf_loss_coeff",
    "max_grad_norm": "grad_clip",
    "policy": "MlpPolicy: RLlib's default fully connected module",
    "policy_kwargs": "net_arch -> fcnet_hiddens",
    "normalize": "norm_obs -> MeanStdFilter",
    "n_timesteps": "total env steps",
    "env_kwargs": "the env's keyword arguments",
}
#: SB3's MlpPolicy activation for PPO (kept, so that the network is the same).
ACTIVATION = "tanh"


def make_env(config: dict[str, Any]) -> gym.Env:
    """The env of an RLlib env config ``{"env_id", "env_kwargs", "max_episode_steps"}``."""
    import ghc_gym  # noqa: F401 - registers the ids in this (env-runner) process

    kwargs = dict(config.get("env_kwargs") or {})
    steps = config.get("max_episode_steps")
    if steps is not None:
        kwargs["max_episode_steps"] = int(steps)
    return gym.make(config["env_id"], **kwargs)


def ppo_config(
    env_id: str,
    hyperparams: dict[str, Any],
    *,
    num_env_runners: int = 1,
    num_envs_per_env_runner: int = 1,
    seed: int = 0,
    max_episode_steps: int | None = None,
) -> tuple[Any, dict[str, Any], list[str]]:
    """RLlib's ``PPOConfig`` for ``env_id`` from a zoo hyperparameter entry.

    Returns:
        ``(config, env_config, unmapped)``: the config, the env creator's config and the zoo keys
        that do not map (see :data:`MAPPED`).

    Raises:
        ValueError: a key maps but its value cannot (a schedule string, different policy and
            value network sizes, an env wrapper).
    """
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.connectors.env_to_module import MeanStdFilter
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    hp = dict(hyperparams)
    unmapped = sorted(k for k in hp if k not in MAPPED)
    if hp.get("env_wrapper"):
        raise ValueError(f"{env_id}: the RLlib backend takes no env_wrapper (got {hp['env_wrapper']!r})")
    if hp.get("policy", "MlpPolicy") != "MlpPolicy":
        raise ValueError(f"{env_id}: the RLlib backend maps only MlpPolicy, got {hp['policy']!r}")
    lr = hp.get("learning_rate", 3e-4)
    if not isinstance(lr, (int, float)):
        raise ValueError(f"learning_rate must be a number for the RLlib backend, got {lr!r}")
    kwargs = dict(hp.get("policy_kwargs") or {})
    arch = kwargs.pop("net_arch", {"pi": [64, 64], "vf": [64, 64]})
    if isinstance(arch, dict):
        if arch.get("pi") != arch.get("vf"):
            raise ValueError(f"net_arch must give the same pi and vf sizes for the RLlib backend, got {arch}")
        arch = arch["pi"]
    unmapped += [f"policy_kwargs.{k}" for k in sorted(kwargs)]
    normalize = hp.get("normalize", False)
    norm_obs = bool(normalize.get("norm_obs", True)) if isinstance(normalize, dict) else bool(normalize)
    norm_reward = bool(normalize.get("norm_reward", True)) if isinstance(normalize, dict) else bool(normalize)
    if norm_reward:  # RLlib's PPO has no reward normalisation
        unmapped.append("normalize.norm_reward")
    n_envs = int(hp.get("n_envs", 1))
    env_config = {
        "env_id": env_id,
        "env_kwargs": dict(hp.get("env_kwargs") or {}),
        "max_episode_steps": max_episode_steps,
    }
    config = (
        PPOConfig()
        .environment(env=ENV_NAME, env_config=env_config)
        .env_runners(
            num_env_runners=num_env_runners,
            num_envs_per_env_runner=num_envs_per_env_runner,
            num_cpus_per_env_runner=1,
            env_to_module_connector=(lambda env, spaces, device: MeanStdFilter()) if norm_obs else None,
        )
        .training(
            lr=float(lr),
            train_batch_size_per_learner=int(hp.get("n_steps", 2048)) * n_envs,
            minibatch_size=int(hp.get("batch_size", 64)),
            num_epochs=int(hp.get("n_epochs", 10)),
            gamma=float(hp.get("gamma", 0.99)),
            lambda_=float(hp.get("gae_lambda", 0.95)),
            clip_param=float(hp.get("clip_range", 0.2)),
            entropy_coeff=float(hp.get("ent_coef", 0.0)),
            vf_loss_coeff=float(hp.get("vf_coef", 0.5)),
            grad_clip=float(hp.get("max_grad_norm", 0.5)),
            grad_clip_by="global_norm",
        )
        .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=list(arch), fcnet_activation=ACTIVATION))
        .debugging(seed=seed)
    )
    return config, env_config, unmapped


def _mean_return(result: dict[str, Any]) -> float:
    value = result.get("env_runners", {}).get("episode_return_mean", float("nan"))
    return float(value) if value is not None else float("nan")


def train_rllib(
    env_id: str,
    hyperparams: dict[str, Any],
    *,
    log_folder: str | Path,
    seed: int = 0,
    total_timesteps: int | None = None,
    num_env_runners: int = 1,
    num_envs_per_env_runner: int = 1,
    address: str | None = None,
    max_episode_steps: int | None = None,
    eval_seeds: tuple[int, ...] = (),
    verbose: bool = True,
) -> Path:
    """Train PPO with RLlib; return the run folder (``checkpoint/`` and :data:`RUN_FILE` in it).

    Args:
        env_id: a ghc_gym id.
        hyperparams: its zoo PPO entry (see :func:`ppo_config`).
        log_folder: the runs' folder; the run is ``<log_folder>/rllib/<EnvId>_<seed>``.
        seed: the training seed.
        total_timesteps: env steps (None: the entry's ``n_timesteps``).
        num_env_runners: remote env runners (processes, spread over the cluster's nodes).
        num_envs_per_env_runner: envs each runner steps.
        address: a running cluster's address (None: start a local one).
        max_episode_steps: episode limit (None: the registered one).
        eval_seeds: episodes the trained policy plays at the end in this process (deterministic),
            their returns saved in :data:`RUN_FILE` (the restored policy must give the same).
        verbose: print progress per iteration.
    """
    import ray
    from ray import tune

    steps = int(total_timesteps if total_timesteps is not None else hyperparams.get("n_timesteps", 1e6))
    config, env_config, unmapped = ppo_config(
        env_id,
        hyperparams,
        num_env_runners=num_env_runners,
        num_envs_per_env_runner=num_envs_per_env_runner,
        seed=seed,
        max_episode_steps=max_episode_steps,
    )
    run = Path(log_folder) / "rllib" / f"{env_id.split('/')[-1]}_{seed}"
    run.mkdir(parents=True, exist_ok=True)
    started_here = not ray.is_initialized()
    if started_here:
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    tune.register_env(ENV_NAME, make_env)
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(str(run / "tensorboard"))
    algo = config.build_algo()
    history = []
    start = time.perf_counter()
    try:
        sampled = 0
        iteration = 0
        while sampled < steps:
            result = algo.train()
            iteration += 1
            sampled = int(result.get("num_env_steps_sampled_lifetime", 0))
            elapsed = time.perf_counter() - start
            entry = {
                "iteration": iteration,
                "env_steps": sampled,
                "episode_return_mean": _mean_return(result),
                "env_steps_per_s": sampled / elapsed if elapsed > 0 else 0.0,
                "wall_time_s": elapsed,
            }
            history.append(entry)
            for key in ("episode_return_mean", "env_steps_per_s"):
                if np.isfinite(entry[key]):
                    writer.add_scalar(f"rllib/{key}", entry[key], sampled)
            if verbose:
                print(
                    f"iteration {iteration}: {sampled} env steps, "
                    f"mean return {entry['episode_return_mean']:.1f}, "
                    f"{entry['env_steps_per_s']:.0f} env steps/s",
                    flush=True,
                )
        checkpoint = run / "checkpoint"
        algo.save_to_path(str(checkpoint.resolve()))
        record = {
            "env_id": env_id,
            "env_kwargs": env_config["env_kwargs"],
            "max_episode_steps": max_episode_steps,
            "seed": seed,
            "total_timesteps": steps,
            "num_env_runners": num_env_runners,
            "num_envs_per_env_runner": num_envs_per_env_runner,
            "hyperparams": hyperparams,
            "unmapped": unmapped,
            "rllib_config": _jsonable(config.to_dict()),
            "history": history,
        }
        if eval_seeds:
            from ghc_gym.training.rllib_policy import RLlibPolicy

            policy = RLlibPolicy.from_parts(algo.get_module(), _filter_state(algo), record)
            record["evaluation"] = {
                "seeds": list(eval_seeds),
                "returns": _returns(policy, record, eval_seeds),
            }
        (run / RUN_FILE).write_text(json.dumps(record, indent=2))
    finally:
        writer.close()
        algo.stop()
        if started_here:
            ray.shutdown()
    return run


def _jsonable(value: Any) -> Any:
    """A JSON-safe copy (classes and functions as their names)."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return getattr(value, "__name__", repr(value))


def _filter_state(algo: Any) -> dict[str, Any] | None:
    """The mean-std filter's state of the algorithm's env runners (None: no filter)."""
    runner = algo.env_runner_group.local_env_runner
    pipeline = getattr(runner, "_env_to_module", None)
    if pipeline is None:
        return None
    for connector in pipeline.connectors:
        if type(connector).__name__ == "MeanStdFilter":
            return connector.get_state()
    return None


def _returns(policy: Any, record: dict[str, Any], seeds: tuple[int, ...]) -> list[float]:
    """The policy's deterministic return on each seed, in the run's env."""
    env = make_env(record)
    out = []
    try:
        for seed in seeds:
            obs, _ = env.reset(seed=seed)
            total, done = 0.0, False
            while not done:
                obs, reward, terminated, truncated, _ = env.step(policy.predict(obs)[0])
                total += float(reward)
                done = terminated or truncated
            out.append(total)
    finally:
        env.close()
    return out
