"""A policy that chooses among hierarchies, played as the priority matrix its choice expects.

A PPO policy on a hierarchy layer (``action="hierarchies"``, every ``-v2`` id) gives a
probability ``p_k(s)`` to each hierarchy ``k``; the ``sb3:`` spec plays its most probable one,
so the policy switches whenever the top two swap, and each switch is a torque transient. GHC
commands any matrix between strict hierarchies, so the same policy can instead command

    alpha(s) = sum_k w_k(s) alpha_k,    w = softmax(logits(s) / T),

the priority matrix the policy's distribution expects (``T = 1``; ``T -> 0`` is the most probable
hierarchy, larger ``T`` blends more), through the priority layer with the full parametrization,
whose action is linear in ``alpha`` and so targets exactly that matrix; the priorities move to
each step's target along the run's eq. 15 transition (with a transition as long as the decision
period they trail a target that moves every step). Where the policy is sure, this is its choice;
where it hesitates between two hierarchies, it blends them instead of switching back and forth.
The model then observes blended priorities, which it met in training only during transitions.
Nothing is retrained: the spec
``sb3-expected:PATH`` (``sb3-expected[T]:PATH`` for another temperature) plays a run's model
this way in its run's set-up with ``action="priorities", parametrization="full"``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ghc_gym.batch_policy import BatchPolicy
from ghc_gym.controller.priorities import parse_hierarchy
from ghc_gym.training.run_setup import RunSetup
from ghc_gym.training.sb3_policy import SB3Policy

__all__ = [
    "EXPECTED_KIND",
    "ExpectedPrioritiesPolicy",
    "expected_setup",
    "is_expected_spec",
    "parse_expected_kind",
]

#: The policy spec kind (``sb3-expected:PATH``, ``sb3-expected[T]:PATH``).
EXPECTED_KIND = "sb3-expected"

#: The env arguments of the priority layer the policy plays through.
_PLAY_KWARGS = {"action": "priorities", "parametrization": "full"}
#: Hierarchy-layer options that the priority layer does not take (dropped from the run's kwargs).
_HIERARCHY_ONLY = ("hierarchies", "dwell_time", "switch_cost")


def is_expected_spec(spec: str) -> bool:
    """Whether a policy spec is an ``sb3-expected`` one."""
    return spec.startswith((EXPECTED_KIND + ":", EXPECTED_KIND + "["))


def parse_expected_kind(kind: str) -> float | None:
    """The temperature of an ``sb3-expected`` spec kind (None: another kind).

    Args:
        kind: the part of a policy spec before its first colon.

    Returns:
        ``"sb3-expected"`` -> 1.0, ``"sb3-expected[1.5]"`` -> 1.5; None for another kind.

    Raises:
        ValueError: a malformed temperature, or one that is not a finite number > 0.
    """
    if kind == EXPECTED_KIND:
        return 1.0
    if not kind.startswith(EXPECTED_KIND + "["):
        return None
    text = kind[len(EXPECTED_KIND) + 1 :]
    value = None
    if text.endswith("]"):
        try:
            value = float(text[:-1])
        except ValueError:
            value = None
    if value is None or not math.isfinite(value) or value <= 0:
        raise ValueError(
            f"{kind!r}: the temperature of sb3-expected[T]:PATH must be a number > 0, "
            "e.g. 'sb3-expected[1.5]:PATH' (or 'sb3-expected:PATH' for T = 1)"
        )
    return value


def expected_setup(run: RunSetup) -> RunSetup:
    """Where a hierarchy run is played as its expected priorities: its set-up on the priority layer.

    Args:
        run: the run's training set-up.

    Returns:
        The run's env kwargs with ``action="priorities", parametrization="full"``, its hierarchy
        choices left out (the policy reads them from the run), its eq. 15 transition kept.

    Raises:
        ValueError: the run was trained with a dwell time (which holds discrete choices back) or
            a switch cost (which a blend never pays, so its return would not be the run's
            reward): neither can be kept.
    """
    kwargs = dict(run.env_kwargs)
    options = dict(kwargs.pop("action_options", None) or {})
    for name in ("dwell_time", "switch_cost"):
        value = kwargs.get(name) or options.get(name) or 0.0
        if value:
            raise ValueError(
                f"sb3-expected: the run was trained with {name}={value}, which a blend of hierarchies "
                "cannot keep (it never switches); play it with sb3:PATH"
            )
    for name in _HIERARCHY_ONLY:
        kwargs.pop(name, None)
        options.pop(name, None)
    kwargs.update(_PLAY_KWARGS)
    if options:
        kwargs["action_options"] = options
    return RunSetup(run.env_id, kwargs, run.max_episode_steps)


class ExpectedPrioritiesPolicy(BatchPolicy):
    """A hierarchy policy of a training run, played as its expected priority matrix.

    Args:
        path: a run folder or model file (as for ``sb3:``) of a policy with a probability per
            hierarchy (PPO) trained on a hierarchy layer without an ``env_wrapper``.
        env: an env of :func:`expected_setup` of the run (a priority layer with the full
            parametrization) whose observations are the run's.
        temperature: ``T`` of the module docstring (> 0).

    Raises:
        ValueError: the model does not choose among hierarchies, has no action distribution, the
            env is not the priority layer with the full parametrization, or its observations
            differ from the run's.
    """

    def __init__(self, path: str | Path, env: gym.Env, temperature: float = 1.0) -> None:
        if isinstance(temperature, bool) or not (
            isinstance(temperature, int | float) and math.isfinite(temperature) and temperature > 0
        ):
            raise ValueError(f"temperature must be a number > 0, got {temperature!r}")
        self.temperature = float(temperature)
        self.inner = SB3Policy(path)
        model = self.inner.model
        if not isinstance(model.action_space, gym.spaces.Discrete):
            raise ValueError(
                f"sb3-expected: {self.inner.path} acts in {model.action_space}; it plays policies that "
                "choose among hierarchies (action='hierarchies'): use sb3:PATH"
            )
        if not hasattr(model.policy, "get_distribution"):
            raise ValueError(
                f"sb3-expected: {self.inner.path} ({self.inner.run.algo}) has no action distribution to "
                "take the expectation of; it plays PPO policies (use sb3:PATH)"
            )
        if self.inner.run.env_wrapper:
            raise ValueError(
                f"sb3-expected: {self.inner.path} was trained under env_wrapper "
                f"{self.inner.run.env_wrapper!r}; it plays runs of a hierarchy layer (use sb3:PATH)"
            )
        own = self.inner.setup
        limit = {"max_episode_steps": own.max_episode_steps} if own.max_episode_steps else {}
        trained = gym.make(own.env_id, **own.env_kwargs, **limit)
        try:
            layer = trained.unwrapped.action_layer
            if layer.name != "hierarchies":
                raise ValueError(
                    f"sb3-expected: {self.inner.path} was trained with action={layer.name!r}; it plays "
                    "runs of a hierarchy layer (use sb3:PATH)"
                )
            if layer.action_space.n != model.action_space.n:
                raise ValueError(
                    f"sb3-expected: {self.inner.path} chooses among {model.action_space.n} hierarchies, "
                    f"its run's env offers {layer.action_space.n}"
                )
            #: The hierarchies the policy chooses among, in the order of its actions.
            self.hierarchies: list[str] = list(layer.hierarchies)
            n_tasks = len(trained.unwrapped.task_names)
        finally:
            trained.close()
        #: Their priority matrices, ``(k, n_tasks, n_tasks)``.
        self.matrices = np.stack([parse_hierarchy(h, n_tasks) for h in self.hierarchies])
        base = env.unwrapped
        kind = getattr(getattr(base.action_layer, "parametrization", None), "kind", None)
        if base.action_layer.name != "priorities" or kind != "full":
            raise ValueError(
                "sb3-expected: the env must have action='priorities', parametrization='full' (it has "
                f"action={base.action_layer.name!r}, parametrization={kind!r}); play it in its own set-up"
            )
        if env.observation_space != model.observation_space:
            raise ValueError(
                f"sb3-expected: the env observes {env.observation_space}, the model "
                f"{model.observation_space}; play it in its run's set-up"
            )
        self._encode = base.encode_action
        self.setup = expected_setup(self.inner.setup)

    def weights(self, observations: np.ndarray) -> np.ndarray:
        """The weights of the hierarchies.

        Args:
            observations: unnormalized observations ``(n, obs_dim)`` (normalized here as in
                training).

        Returns:
            ``w = softmax(logits / T)``, ``(n, k)``, in the order of :attr:`hierarchies`.
        """
        import torch

        obs = np.asarray(observations, dtype=float)
        if self.inner.obs_rms is not None:
            obs = self.inner.obs_rms.normalize_obs(obs)
        policy = self.inner.model.policy
        with torch.no_grad():
            tensor, _ = policy.obs_to_tensor(obs)
            logits = policy.get_distribution(tensor).distribution.logits.cpu().numpy().astype(float)
        z = (logits - logits.max(axis=1, keepdims=True)) / self.temperature
        w = np.exp(z)
        return w / w.sum(axis=1, keepdims=True)

    def expected_alpha(self, observations: np.ndarray) -> np.ndarray:
        """The expected priority matrices.

        Args:
            observations: unnormalized observations ``(n, obs_dim)``.

        Returns:
            ``sum_k w_k alpha_k``, ``(n, n_tasks, n_tasks)``, clipped to [0, 1] (an entry that is
            1 in every hierarchy can sum to one rounding error above it).
        """
        return np.clip(np.einsum("nk,kij->nij", self.weights(observations), self.matrices), 0.0, 1.0)

    def predict_batch(
        self, observations: np.ndarray, state: Any, episode_start: np.ndarray | None, deterministic: bool
    ) -> tuple[np.ndarray, Any]:
        """The priority layer's action for :meth:`expected_alpha` (deterministic by construction)."""
        del episode_start, deterministic
        actions = [self._encode(alpha) for alpha in self.expected_alpha(observations)]
        return np.stack(actions).astype(np.float32), state
