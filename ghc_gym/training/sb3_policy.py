"""A stable-baselines3 model of a training run, played as in training (the ``sb3:`` policy spec)."""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ghc_gym.batch_policy import BatchPolicy
from ghc_gym.training.run_setup import RunSetup

__all__ = ["SB3Policy"]


class SB3Policy(BatchPolicy):
    """A stable-baselines3 model of a training run (zoo or ``ghc-gym train`` layout).

    The run's ``VecNormalize`` statistics normalize the observation. A run trained under an
    ``env_wrapper`` (e.g. :class:`~ghc_gym.envs.HierarchyActions`) acts in the env that
    :meth:`wrap_env` returns, as in training. :attr:`setup` is the env of the run's configuration,
    which the evaluation plays unless told otherwise.

    Args:
        path: a run folder (its final model), or a model file in one (``best_model.zip``, the
            zoo's ``<EnvName>.zip``, ``model.zip``).
        env: unused; kept so that every policy takes the env it acts in.
    """

    def __init__(self, path: str | Path, env: gym.Env | None = None) -> None:
        from ghc_gym.training.config import make_wrapper
        from ghc_gym.training.train import algo_class
        from ghc_gym.training.zoo import read_run

        run = read_run(path)
        self.run = run
        self.path = run.model_path
        self.model = algo_class(run.algo).load(run.model_path, device="cpu")
        self.obs_rms = None
        if run.vecnormalize_path is not None:
            with run.vecnormalize_path.open("rb") as f:
                self.vec_normalize = pickle.load(f)
            if self.vec_normalize.norm_obs:
                self.obs_rms = self.vec_normalize
        self._wrap = make_wrapper(run.env_wrapper)
        self.seed = run.seed
        self.setup = RunSetup(run.env_id, dict(run.env_kwargs), run.max_episode_steps)

    def wrap_env(self, env: gym.Env) -> gym.Env:
        """The env as in training (the run's ``env_wrapper`` applied, if any).

        Raises:
            ValueError: the (wrapped) env's action space is not the model's.
        """
        env = self._wrap(env) if self._wrap is not None else env
        if env.action_space != self.model.action_space:
            raise ValueError(
                f"{self.path} acts in {self.model.action_space}, the env in {env.action_space}; "
                "evaluate it in its run's set-up (leave out --env, --env-kwargs and --max-episode-steps)"
            )
        return env

    def predict_batch(
        self, observations: np.ndarray, state: Any, episode_start: np.ndarray | None, deterministic: bool
    ) -> tuple[np.ndarray, Any]:
        """The model's ``(actions, state)`` for unnormalized observations, normalized as in training."""
        if self.obs_rms is not None:
            observations = self.obs_rms.normalize_obs(observations)
        return self.model.predict(observations, state, episode_start, deterministic)
