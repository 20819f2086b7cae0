"""A policy restored from an RLlib checkpoint of ``ghc-gym train --backend rllib`` (``rllib:PATH``)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ghc_gym.batch_policy import BatchPolicy
from ghc_gym.training.run_setup import RunSetup

__all__ = ["RUN_FILE", "RLlibPolicy"]

#: The file beside a checkpoint with the run's set-up and resolved config.
RUN_FILE = "ghc_gym_run.json"


class RLlibPolicy(BatchPolicy):
    """A policy restored from an RLlib checkpoint of :func:`train_rllib` (``rllib:PATH``).

    Applies the checkpoint's observation filter (mean and std, without updating them), then the
    module's deterministic action (the most likely choice, or the mean of a continuous action).

    Args:
        path: the run folder or its ``checkpoint`` folder.
        env: unused; kept so that every policy takes the env it acts in.
    """

    def __init__(self, path: str | Path, env: gym.Env | None = None) -> None:
        from ray.rllib.core.rl_module.rl_module import RLModule

        run = Path(path)
        if run.name == "checkpoint":
            run = run.parent
        checkpoint = run / "checkpoint"
        if not (run / RUN_FILE).is_file() or not checkpoint.is_dir():
            raise FileNotFoundError(
                f"{path} is not an RLlib run of ghc-gym train --backend rllib (no {RUN_FILE})"
            )
        record = json.loads((run / RUN_FILE).read_text())
        module = RLModule.from_checkpoint(
            checkpoint / "learner_group" / "learner" / "rl_module" / "default_policy"
        )
        state = None
        connector = checkpoint / "env_runner" / "env_to_module_connector"
        if connector.is_dir():
            from ray.rllib.connectors.env_to_module import EnvToModulePipeline

            pipeline = EnvToModulePipeline.from_checkpoint(connector)
            for c in pipeline.connectors:
                if type(c).__name__ == "MeanStdFilter":
                    state = c.get_state()
        self._setup(module, state, record)
        self.path = run

    @classmethod
    def from_parts(
        cls, module: Any, filter_state: dict[str, Any] | None, record: dict[str, Any]
    ) -> RLlibPolicy:
        """The policy of a module and filter state in memory (the training process's own)."""
        policy = cls.__new__(cls)
        policy._setup(module, filter_state, record)
        policy.path = None
        return policy

    def _setup(self, module: Any, filter_state: dict[str, Any] | None, record: dict[str, Any]) -> None:
        self.module = module
        self.record = record
        self.seed = record.get("seed")
        self.setup = RunSetup(record["env_id"], dict(record["env_kwargs"]), record["max_episode_steps"])
        self._filter = None
        if filter_state:
            from ray.rllib.utils.filter import MeanStdFilter, RunningStat

            (agent_state,) = filter_state.values()
            f = MeanStdFilter(
                tuple(agent_state["shape"]),
                demean=agent_state["de_mean_to_zero"],
                destd=agent_state["de_std_to_one"],
                clip=agent_state["clip_by_value"],
            )
            f.running_stats = RunningStat.from_state(agent_state["running_stats"][0])
            self._filter = f

    def act(self, observations: np.ndarray) -> np.ndarray:
        """The module's deterministic actions for unnormalized observations."""
        import torch
        from ray.rllib.core.columns import Columns

        batch = observations
        if self._filter is not None:
            batch = np.stack([self._filter(row, update=False) for row in batch])
        with torch.no_grad():
            out = self.module.forward_inference({Columns.OBS: torch.as_tensor(batch, dtype=torch.float32)})
        logits = out[Columns.ACTION_DIST_INPUTS].numpy()
        space = self.module.action_space
        if isinstance(space, gym.spaces.Discrete):
            return logits.argmax(axis=-1)
        n = int(np.prod(space.shape))
        return np.clip(logits[:, :n], space.low, space.high).astype(space.dtype)
