"""A step's outcome: its reward with named terms, whether it ends, and the failure penalty.

The reward is the env's own terms (``_reward``), which sample the state at the step's end, times
:func:`reward_scale` (with ``reward_period`` given: per that much simulated time), plus the
``torque_rate`` term (:mod:`~ghc_gym.envs.smoothness`), a total variation over the step's control
ticks that needs no scale, the ``jerk`` term if ``jerk_weight`` is set (summed over the ticks too),
plus the action layer's ``switch`` term if it charges one (the
hierarchy layer's ``switch_cost``, per switch, also unscaled). An episode that ends before its
limit pays the failure penalty instead: the lowest reward a step can pay times the step limit, so
ending early never pays.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ghc_gym.envs.smoothness import MAX_JERK_TERM, MAX_TORQUE_RATE_TERM

if TYPE_CHECKING:  # the env calls this module: a runtime import would be a cycle
    from ghc_gym.envs.base import GHCEnv

__all__ = ["failure_penalty", "reward_scale", "step_outcome"]


def reward_scale(policy_period: float, reward_period: float | None) -> float:
    """The factor of the env's own reward terms: ``policy_period / reward_period`` (1 without one).

    Exactly 1.0 when the two periods agree to 1e-9 (so that the ``-v2`` rewards are unchanged).
    """
    if reward_period is None:
        return 1.0
    ratio = policy_period / reward_period
    return 1.0 if abs(ratio - 1.0) < 1e-9 else ratio


def failure_penalty(
    worst_env_reward: float,
    limit: int,
    *,
    scale: float = 1.0,
    torque_rate_weight: float = 0.0,
    jerk_weight: float = 0.0,
    max_step_cost: float = 0.0,
) -> float:
    """The lowest reward a step can pay, times ``limit`` steps.

    Args:
        worst_env_reward: the lowest sum of the env's own terms in a step (unscaled).
        limit: the episode's step limit.
        scale: the factor of the env's terms (:func:`reward_scale`).
        torque_rate_weight: weight of the ``torque_rate`` term (whose unweighted value is at most
            ``MAX_TORQUE_RATE_TERM``).
        jerk_weight: weight of the ``jerk`` term (unweighted, at most ``MAX_JERK_TERM``).
        max_step_cost: the action layer's largest step cost (a switch cost).
    """
    smoothness = torque_rate_weight * MAX_TORQUE_RATE_TERM + jerk_weight * MAX_JERK_TERM
    return (worst_env_reward * scale - smoothness - max_step_cost) * limit


def step_outcome(env: GHCEnv, failure: str) -> tuple[float, dict[str, float], bool, bool, str]:
    """``(reward, terms, terminated, truncated, reason)`` of the step ``env`` just took.

    A failure (``failure``, or a non-finite state) truncates; an unsafe state or the env's own
    condition terminates; either pays ``env.failure_penalty``.
    """
    if failure:
        terminated, reason = False, failure
        reward, terms = 0.0, {}
    else:
        reward, terms = env._reward()
        scale = env.reward_scale
        if scale != 1.0:  # the env's terms sample the step's end: per reward_period
            reward, terms = reward * scale, {k: v * scale for k, v in terms.items()}
        if env.torque_rate_weight > 0.0:  # a total variation over the ticks: per time already
            terms = {**terms, "torque_rate": env.smoothness.term(env.torque_rate_weight)}
            reward += terms["torque_rate"]
        if env.jerk_weight > 0.0:  # summed over the ticks as well
            terms = {**terms, "jerk": env.smoothness.jerk_term(env.jerk_weight)}
            reward += terms["jerk"]
        layer = env.action_layer
        if layer.max_step_cost > 0.0:  # the layer's charge for its action (per switch: no scale)
            terms = {**terms, "switch": -layer.step_cost()}
            reward += terms["switch"]
        terminated, reason = env.failures.unsafe()
        if reason == "non-finite state":  # a failure, not a state of the task
            terminated = False
        elif not terminated:
            terminated, reason = env._terminate()
    if reason:  # an episode that ends before its limit pays the failure penalty (never profits)
        reward = env.failure_penalty
        terms = {"failure": reward}
    return reward, terms, terminated, bool(reason) and not terminated, reason
