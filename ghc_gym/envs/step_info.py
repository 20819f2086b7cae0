"""The ``info`` dict of an env step: the controller's record, the smoothness and limit meters."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the env calls this module: a runtime import would be a cycle
    from ghc_gym.envs.base import GHCEnv
    from ghc_gym.envs.failures import StepRecord

__all__ = ["step_info"]


def step_info(env: GHCEnv, record: StepRecord, terms: dict[str, float], clipped: bool) -> dict[str, Any]:
    """The step's ``info`` (see :class:`~ghc_gym.envs.base.GHCEnv`), before timing and termination keys."""
    return {
        "task_errors": env._named_errors(),
        "tau": env.sim.data.ctrl[env.sim._act].copy(),
        "alpha": env.alpha,
        "solver_status": record.status,
        "active_limits": tuple(sorted(record.active)),
        "slack_max": record.slack_max,
        "max_torque_ratio": record.tau_ratio,
        "torque_rate": env.smoothness.torque_rate,
        "torque_variation": env.smoothness.variation,
        "jerk": env.smoothness.jerk,
        **env.limit_meter.info(),
        "reward_terms": terms,
        "fallback": record.fallback_ticks > 0,
        "fallback_ticks": record.fallback_ticks,
        "action_clipped": clipped,
        "switched": env.action_layer.switched,
        "time": env.time,
        **env._extra_info(),
    }
