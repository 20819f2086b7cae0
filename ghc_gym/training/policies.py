"""Policies with stable-baselines3's ``predict``: trained agents and the baselines, evaluated alike.

Every policy here takes one observation or a batch ``(n_envs, obs_dim)`` and returns actions of
the env's ``Box`` action space (``"alpha"`` mode). The baselines read what they need from the
*unnormalized* observation: the time since the reset (its last entry), the obstacle distance,
the phase's reward weights. Under ``VecNormalize`` pass them ``venv.get_original_obs()``.

Policy specs (``ghc-gym evaluate --policy``):

========================  =====================================================================
``sb3:PATH``              a training run (``ghc-gym train`` or ``python -m rl_zoo3.train``): its folder
                          (the final model) or a model file in it (``best_model.zip``); the run's
                          ``VecNormalize`` statistics and wrappers are applied and it is played in
                          its run's env set-up. A glob pattern (quoted) matches several runs, e.g.
                          one per training seed.
``sb3-expected:PATH``     a PPO run of a hierarchy layer played as the priority matrix its
                          distribution over hierarchies expects, through the priority layer
                          (:mod:`~ghc_gym.training.expected_priorities`); ``sb3-expected[T]:PATH``
                          with the temperature ``T`` (default 1).
``cmaes:PATH``            a priority profile saved by CMA-ES (``best_profile.json`` or its folder).
``fixed:1>2>3``           a constant hierarchy.
``alpha:0.8,0.5,1``       constant pairwise values in [0, 1] (non-strict), one per task pair
                          ``(1,2), (1,3), (2,3)``, then optionally one activation per deletable task.
``schedule:paper``        the paper's schedule (:class:`~ghc_gym.schedules.SchedulePolicy`) with the
                          env's phase duration; ``schedule:3>2>1 => 1>2>3`` any other.
``scripted``              the env's own rule (``env.unwrapped.scripted_hierarchy(observation)``);
                          ``scripted:near=0.3`` with other thresholds.
``random``                uniform random actions, seeded per episode.
========================  =====================================================================
"""

from __future__ import annotations

import glob
import inspect
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ghc_gym.batch_policy import BatchPolicy
from ghc_gym.schedules import PAPER_SCHEDULE, Schedule, SchedulePolicy
from ghc_gym.training.expected_priorities import (
    ExpectedPrioritiesPolicy,
    expected_setup,
    is_expected_spec,
    parse_expected_kind,
)
from ghc_gym.training.run_setup import RunSetup
from ghc_gym.training.sb3_policy import SB3Policy

__all__ = [
    "FixedPolicy",
    "RandomPolicy",
    "RunSetup",
    "SB3Policy",
    "ScriptedPolicy",
    "load_policies",
    "played_setups",
    "spec_setup",
    "spec_setups",
]


class FixedPolicy(BatchPolicy):
    """A constant action: a hierarchy string or pairwise priority values.

    Args:
        env: an env of the configuration the policy acts in.
        hierarchy: a hierarchy (``"1>2>3"``) or a priority matrix.
        params: instead, the parameters in [0, 1] of the env's parametrization (pairwise: one
            value per task pair, then optionally the activations, 1 when left out).
    """

    def __init__(self, env: gym.Env, hierarchy: str | np.ndarray | None = None, params: Any = None) -> None:
        base = env.unwrapped
        if (hierarchy is None) == (params is None):
            raise ValueError("give exactly one of hierarchy and params")
        if hierarchy is not None:
            self.action = np.asarray(base.encode_action(hierarchy))
        else:
            if not hasattr(base.action_layer, "parametrization"):
                raise ValueError(
                    f"constant priority values need a priority layer; this env has action="
                    f"{base.action_layer.name!r} (give env kwargs {{action: priorities}})"
                )
            p = np.asarray(params, dtype=float)
            size = base.parametrization.size
            n_pairs = len(base.parametrization.pairs) if base.parametrization.kind == "pairwise" else size
            if p.size == n_pairs and n_pairs < size:
                p = np.concatenate([p, np.ones(size - n_pairs)])
            if p.shape != (size,) or np.any((p < 0) | (p > 1)):
                raise ValueError(f"expected {n_pairs} or {size} values in [0, 1], got {params!r}")
            self.action = (2.0 * p - 1.0).astype(np.float32)

    def act(self, observations: np.ndarray) -> np.ndarray:
        """The constant action, once per observation."""
        return np.repeat(self.action[None], len(observations), axis=0)


class ScriptedPolicy(BatchPolicy):
    """The env's own rule, ``env.unwrapped.scripted_hierarchy(observation)``, as a policy.

    Args:
        env: an env of the configuration the policy acts in; only its rule and action encoding
            are used, so it need not be the env stepped.
        **parameters: the rule's thresholds (keyword arguments of its ``scripted_hierarchy``,
            such as ``near`` on KukaObstacle).

    Raises:
        ValueError: the env has no rule, or its rule has no such parameter.
    """

    def __init__(self, env: gym.Env, **parameters: float) -> None:
        self.base = env.unwrapped
        if not hasattr(self.base, "scripted_hierarchy"):
            raise ValueError(f"{type(self.base).__name__} has no scripted rule")
        known = [n for n in inspect.signature(self.base.scripted_hierarchy).parameters if n != "observation"]
        unknown = sorted(set(parameters) - set(known))
        if unknown:
            raise ValueError(
                f"the rule of {type(self.base).__name__} has no parameter {unknown}; "
                f"it takes {known or 'none'}"
            )
        self.parameters = {k: float(v) for k, v in parameters.items()}
        self._cache: dict[str, np.ndarray] = {}

    def _action(self, row: np.ndarray) -> np.ndarray:
        h = self.base.scripted_hierarchy(row, **self.parameters)
        if h not in self._cache:
            self._cache[h] = np.asarray(self.base.encode_action(h))
        return self._cache[h]

    def act(self, observations: np.ndarray) -> np.ndarray:
        """The rule's action for each (unnormalized) observation."""
        return np.stack([self._action(row) for row in observations])


class RandomPolicy(BatchPolicy):
    """Uniform random actions (in the box, or among the discrete choices), reproducible per episode.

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

    def act(self, observations: np.ndarray) -> np.ndarray:
        """One uniform random action per observation."""
        if isinstance(self.action_space, gym.spaces.Discrete):
            return self.rng.integers(0, self.action_space.n, len(observations)) + self.action_space.start
        shape = (len(observations), *self.action_space.shape)
        low, high = self.action_space.low, self.action_space.high
        return self.rng.uniform(low, high, shape).astype(np.float32)


def _is_run(path: str) -> bool:
    """Whether ``path`` is a run folder or model file that :class:`SB3Policy` can load."""
    from ghc_gym.training.zoo import read_run

    try:
        read_run(path)
    except (FileNotFoundError, ValueError, OSError):
        return False
    return True


def _is_rllib_run(path: str) -> bool:
    p = Path(path)
    p = p.parent if p.name == "checkpoint" else p
    return (p / "ghc_gym_run.json").is_file() and (p / "checkpoint").is_dir()


def spec_setup(spec: str) -> RunSetup | None:
    """The training set-up of a learned spec's first run (``sb3:``, ``cmaes:``, ``rllib:``; else None)."""
    setups = spec_setups(spec, played=False)
    return setups[0] if setups else None


def played_setups(spec: str, trained: list[RunSetup]) -> list[RunSetup]:
    """Where a spec plays runs, from their training set-ups: the same, except for ``sb3-expected``.

    An ``sb3-expected`` spec plays each run on the priority layer
    (:func:`~ghc_gym.training.expected_priorities.expected_setup`).
    """
    return [expected_setup(s) for s in trained] if is_expected_spec(spec) else list(trained)


def spec_setups(spec: str, played: bool = True) -> list[RunSetup] | None:
    """The set-up of each run a learned spec names, in the order of :func:`load_policies`.

    Args:
        spec: a policy spec.
        played: the set-up the spec plays the run in (:func:`played_setups`); False: the run's
            training set-up.

    Returns:
        One set-up per run; None: not a learned spec, or a CMA-ES profile without its run's
        configuration.
    """
    kind, _, arg = spec.partition(":")
    if kind == "rllib":
        import json

        out = []
        for match in _paths(arg, _is_rllib_run):
            path = Path(match)
            path = path.parent if path.name == "checkpoint" else path
            record = json.loads((path / "ghc_gym_run.json").read_text())
            out.append(RunSetup(record["env_id"], dict(record["env_kwargs"]), record["max_episode_steps"]))
        return out
    if kind == "sb3" or parse_expected_kind(kind) is not None:
        from ghc_gym.training.zoo import read_run

        runs = [read_run(p) for p in _paths(arg, _is_run)]
        setups = [RunSetup(run.env_id, dict(run.env_kwargs), run.max_episode_steps) for run in runs]
        return played_setups(spec, setups) if played else setups
    if kind == "cmaes":
        setups = [_profile_setup(p) for p in _paths(arg, _is_profile)]
        return setups if all(s is not None for s in setups) else None
    return None


def _profile_setup(match: str) -> RunSetup | None:
    """The set-up of a CMA-ES run's configuration (None: a profile file without one)."""
    from ghc_gym.training.train import read_run_config

    path = Path(match)
    config = read_run_config(path if path.is_dir() else path.parent)
    if not config.get("env_id"):
        return None
    return RunSetup(config["env_id"], dict(config.get("env_kwargs") or {}), config.get("max_episode_steps"))


def _is_profile(path: str) -> bool:
    p = Path(path)
    return p.is_file() or (p / "best_profile.json").is_file()


def _paths(pattern: str, usable: Any) -> list[str]:
    """The runs or files a spec names; a glob that matches none says which models exist nearby.

    Args:
        pattern: a path or a glob pattern.
        usable: function of a matched path: whether it holds a model (matches without one, such
            as a run still training, are left out and named on stderr).

    Raises:
        FileNotFoundError: a glob pattern matched nothing usable.
    """
    matches = sorted(glob.glob(pattern))
    if not glob.has_magic(pattern):
        return [pattern]
    kept = [m for m in matches if usable(m)]
    if kept:
        if len(kept) < len(matches):
            left = ", ".join(m for m in matches if m not in kept)
            print(f"{pattern}: left out the matches without a model: {left}", file=sys.stderr)
        return kept
    parent = Path(pattern).parent
    while glob.has_magic(str(parent)):
        parent = parent.parent
    found: list[str] = []
    if parent.is_dir():
        candidates = {
            str(p.parent) for name in ("*.zip", "best_profile.json") for p in parent.glob(f"**/{name}")
        }
        found = sorted(c for c in candidates if usable(c))[:20]
    listed = ", ".join(found) if found else f"none under {parent}"
    raise FileNotFoundError(f"no run with a model matches {pattern!r}; models found: {listed}")


def _rule_parameters(text: str) -> dict[str, float]:
    """``"near=0.3,far=0.5"`` -> ``{"near": 0.3, "far": 0.5}`` (the thresholds of a ``scripted:`` spec)."""
    parameters: dict[str, float] = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        name, sep, value = item.partition("=")
        try:
            parameters[name.strip()] = float(value)
        except ValueError:
            sep = ""
        if not sep:
            raise ValueError(f"scripted: takes NAME=NUMBER pairs such as 'scripted:near=0.3', got {text!r}")
    return parameters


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
        return [SB3Policy(p, env) for p in _paths(arg, _is_run)]
    temperature = parse_expected_kind(kind)
    if temperature is not None:
        return [ExpectedPrioritiesPolicy(p, env, temperature) for p in _paths(arg, _is_run)]
    if kind == "cmaes":
        from ghc_gym.training.cmaes import ProfilePolicy

        return [ProfilePolicy.load(p, env) for p in _paths(arg, _is_profile)]
    if kind == "rllib":
        try:
            from ghc_gym.training.rllib_policy import RLlibPolicy
        except ImportError as exc:  # pragma: no cover - the rllib extra is not installed
            raise ValueError(f"rllib: needs the rllib extra (pip install -e '.[rllib]'): {exc}") from None
        return [RLlibPolicy(p, env) for p in _paths(arg, _is_rllib_run)]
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
        return [ScriptedPolicy(env, **_rule_parameters(arg))]
    if kind == "random":
        return [RandomPolicy(env.action_space, int(arg) if arg else 0)]
    raise ValueError(
        f"unknown policy spec {spec!r}: use sb3:PATH, sb3-expected:PATH, sb3-expected[T]:PATH, cmaes:PATH, "
        "rllib:PATH, "
        "fixed:1>2>3, alpha:v12,v13,v23, "
        "schedule:paper, scripted or random"
    )
