"""Policies with stable-baselines3's ``predict``: trained agents and the baselines, evaluated alike.

Every policy here takes one observation or a batch ``(n_envs, obs_dim)`` and returns actions of
the env's ``Box`` action space (``"alpha"`` mode). The baselines read what they need from the
*unnormalized* observation: the time since the reset (its last entry), the obstacle distance,
the phase's reward weights. Under ``VecNormalize`` pass them ``venv.get_original_obs()``.

Policy specs (``ghc-gym evaluate --policy``):

===================  =====================================================================
``sb3:PATH``         a model saved by ``ghc-gym train`` (``model.zip``, ``best_model.zip`` or
                     its run folder; ``VecNormalize`` statistics and wrappers found beside it).
                     A glob pattern (quoted) matches several runs, e.g. one per training seed.
``cmaes:PATH``       a priority profile saved by CMA-ES (``best_profile.json`` or its folder).
``fixed:1>2>3``      a constant hierarchy.
``alpha:0.8,0.5,1``  constant pairwise values in [0, 1] (non-strict), one per task pair
                     ``(1,2), (1,3), (2,3)``, then optionally one activation per deletable task.
``schedule:paper``   the paper's schedule (:class:`~ghc_gym.schedules.SchedulePolicy`) with the
                     env's phase duration; ``schedule:3>2>1 => 1>2>3`` any other.
``scripted``         the env's own rule (``env.unwrapped.scripted_hierarchy(observation)``).
``random``           uniform random actions, seeded per episode.
===================  =====================================================================
"""

from __future__ import annotations

import glob
import pickle
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ghc_gym.schedules import PAPER_SCHEDULE, Schedule, SchedulePolicy

__all__ = [
    "FixedPolicy",
    "RandomPolicy",
    "SB3Policy",
    "ScriptedPolicy",
    "load_policies",
]


def _batched(observation: Any) -> tuple[np.ndarray, bool]:
    obs = np.asarray(observation, dtype=float)
    return (obs[None] if obs.ndim == 1 else obs), obs.ndim == 1


class FixedPolicy:
    """A constant action: a hierarchy string or pairwise priority values.

    Args:
        env: an env of the configuration the policy acts in.
        hierarchy: a hierarchy (``"1>2>3"``) or a priority matrix.
        params: instead, the parameters in [0, 1] of the env's parametrization (pairwise: one
            value per task pair, then optionally the activations, 1 when left out).
    """

    def __init__(self, env: gym.Env, hierarchy: str | np.ndarray | None = None, params=None) -> None:
        base = env.unwrapped
        if (hierarchy is None) == (params is None):
            raise ValueError("give exactly one of hierarchy and params")
        if hierarchy is not None:
            self.action = base.encode_action(hierarchy)
        else:
            p = np.asarray(params, dtype=float)
            size = base.parametrization.size
            n_pairs = len(base.parametrization.pairs) if base.parametrization.kind == "pairwise" else size
            if p.size == n_pairs and n_pairs < size:
                p = np.concatenate([p, np.ones(size - n_pairs)])
            if p.shape != (size,) or np.any((p < 0) | (p > 1)):
                raise ValueError(f"expected {n_pairs} or {size} values in [0, 1], got {params!r}")
            self.action = (2.0 * p - 1.0).astype(np.float32)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """Return ``(action, state)`` (one action per observation of a batch)."""
        obs, single = _batched(observation)
        actions = np.repeat(self.action[None], len(obs), axis=0)
        return (actions[0] if single else actions), state


class ScriptedPolicy:
    """The env's own rule, ``env.unwrapped.scripted_hierarchy(observation)``, as a policy.

    Args:
        env: an env of the configuration the policy acts in; only its rule and action encoding
            are used, so it need not be the env stepped.
    """

    def __init__(self, env: gym.Env) -> None:
        self.base = env.unwrapped
        if not hasattr(self.base, "scripted_hierarchy"):
            raise ValueError(f"{type(self.base).__name__} has no scripted rule")
        self._cache: dict[str, np.ndarray] = {}

    def _action(self, row: np.ndarray) -> np.ndarray:
        h = self.base.scripted_hierarchy(row)
        if h not in self._cache:
            self._cache[h] = self.base.encode_action(h)
        return self._cache[h]

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """Return ``(action, state)``; the observation must be unnormalized."""
        obs, single = _batched(observation)
        actions = np.stack([self._action(row) for row in obs])
        return (actions[0] if single else actions), state


class RandomPolicy:
    """Uniform random actions in ``[-1, 1]``, reproducible through :meth:`reset`.

    Args:
        action_space: the env's action space.
        seed: seed of the random stream until :meth:`reset` reseeds it.
    """

    def __init__(self, action_space: gym.spaces.Box, seed: int = 0) -> None:
        self.action_space = action_space
        self.rng = np.random.default_rng(seed)

    def reset(self, seed: int) -> None:
        """Reseed (the evaluation does so at every episode start with the episode's seed)."""
        self.rng = np.random.default_rng(seed)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """Return ``(action, state)``."""
        obs, single = _batched(observation)
        shape = (len(obs), *self.action_space.shape)
        actions = self.rng.uniform(self.action_space.low, self.action_space.high, shape).astype(np.float32)
        return (actions[0] if single else actions), state


class SB3Policy:
    """A stable-baselines3 model saved by ``ghc-gym train``, acting on unnormalized observations.

    The run's ``VecNormalize`` statistics (``vecnormalize.pkl``) normalize the observation. A
    run trained under an ``env_wrapper`` (e.g. :class:`~ghc_gym.envs.HierarchyActions`) acts in
    the env that :meth:`wrap_env` returns, as in training.

    Args:
        path: ``model.zip``, ``best_model.zip`` or a run folder (its ``model.zip``).
        env: an env of the configuration the policy acts in.
    """

    def __init__(self, path: str | Path, env: gym.Env) -> None:
        from ghc_gym.training.config import make_wrapper
        from ghc_gym.training.train import algo_class, read_run_config

        path = Path(path)
        model_path = path / "model.zip" if path.is_dir() else path
        if not model_path.is_file():
            raise FileNotFoundError(f"no model at {model_path}")
        self.path = model_path
        config = read_run_config(model_path.parent)
        algo = config.get("algo")
        if algo not in ("ppo", "sac", "td3", "dqn"):
            raise ValueError(
                f"{model_path.parent / 'config.yml'} does not name a stable-baselines3 algorithm"
            )
        self.model = algo_class(algo).load(model_path, device="cpu")
        self.obs_rms = None
        stats = model_path.parent / "vecnormalize.pkl"
        if stats.is_file():
            with stats.open("rb") as f:
                self.vec_normalize = pickle.load(f)
            if self.vec_normalize.norm_obs:
                self.obs_rms = self.vec_normalize
        self._wrap = make_wrapper(config.get("hyperparams", {}).get("env_wrapper"))
        self.seed = config.get("seed")
        if self._wrap is None and env.action_space != self.model.action_space:
            raise ValueError(f"{model_path} acts in {self.model.action_space}, the env in {env.action_space}")

    def wrap_env(self, env: gym.Env) -> gym.Env:
        """The env as in training (the run's ``env_wrapper`` applied, if any)."""
        return self._wrap(env) if self._wrap is not None else env

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """Return ``(action, state)`` for unnormalized observations."""
        obs, single = _batched(observation)
        if self.obs_rms is not None:
            obs = self.obs_rms.normalize_obs(obs)
        actions, state = self.model.predict(obs, state, episode_start, deterministic)
        return (actions[0] if single else actions), state


def _paths(pattern: str, model_file: str) -> list[str]:
    """The runs or files a spec names; a glob that matches none says which models exist nearby.

    Raises:
        FileNotFoundError: a glob pattern matched nothing.
    """
    matches = sorted(glob.glob(pattern))
    if matches or not glob.has_magic(pattern):
        # Matches of a glob without the model (only a run's config and curves): left out, said so.
        if len(matches) > 1:
            kept = [m for m in matches if Path(m).is_file() or (Path(m) / model_file).is_file()]
            if kept:
                if len(kept) < len(matches):
                    left = ", ".join(m for m in matches if m not in kept)
                    print(f"{pattern}: left out the runs without a {model_file}: {left}", file=sys.stderr)
                return kept
        return matches or [pattern]
    parent = Path(pattern).parent
    while glob.has_magic(str(parent)):
        parent = parent.parent
    found = sorted(str(p.parent) for p in parent.glob(f"**/{model_file}"))[:20] if parent.is_dir() else []
    listed = ", ".join(found) if found else f"none under {parent}"
    raise FileNotFoundError(f"no run matches {pattern!r}; models found: {listed}")


def load_policies(spec: str, env: gym.Env) -> list[Any]:
    """The policies of a spec (several when a glob pattern matches several runs).

    Args:
        spec: a policy spec (see the module docstring).
        env: an env of the configuration the policies act in.

    Raises:
        ValueError: an unknown spec.
    """
    kind, _, arg = spec.partition(":")
    base = env.unwrapped
    if kind == "sb3":
        return [SB3Policy(p, env) for p in _paths(arg, "model.zip")]
    if kind == "cmaes":
        from ghc_gym.training.cmaes import ProfilePolicy

        return [ProfilePolicy.load(p, env) for p in _paths(arg, "best_profile.json")]
    if kind == "fixed":
        return [FixedPolicy(env, hierarchy=arg.strip())]
    if kind == "alpha":
        return [FixedPolicy(env, params=[float(x) for x in arg.replace(" ", ",").split(",") if x])]
    if kind == "schedule":
        text = PAPER_SCHEDULE if arg.strip() in ("", "paper") else arg
        phase = float(getattr(base, "phase_duration", 10.0))
        transition = 0.005 if arg.strip() in ("", "paper") else base.transition_time
        return [SchedulePolicy(Schedule.parse(text, phase, len(base.task_names), transition), env)]
    if kind == "scripted":
        return [ScriptedPolicy(env)]
    if kind == "random":
        return [RandomPolicy(env.action_space, int(arg) if arg else 0)]
    raise ValueError(
        f"unknown policy spec {spec!r}: use sb3:PATH, cmaes:PATH, fixed:1>2>3, alpha:v12,v13,v23, "
        "schedule:paper, scripted or random"
    )
