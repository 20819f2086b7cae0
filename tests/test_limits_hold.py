"""The limits hold whenever they can be met, however far the targets (1 km away).

Oracle: before each control tick, an LP decides whether the hard limit rows alone (torque bounds
and the next-velocity bounds, in ``qdd``) are feasible at that state with zero slack; whenever
they are, the controller's slacks must be zero and the next velocity within its bounds. The
count of such ticks is asserted too, so the check is not vacuous.
"""

import gymnasium as gym
import numpy as np
import pytest
from helpers import limits_feasible

import ghc_gym  # noqa: F401 - registers the envs
from ghc_gym.controller import next_velocity_bounds

FAR = 1000.0  # [m]


def _far_priority_switch(env):
    env.reset(seed=0, options={"targets": {"ee": [FAR, 0.0, 0.5], "elbow": [0.0, -FAR, 0.6]}})


def _far_lemniscate(env):
    env.reset(seed=0, options={"targets": {"elbow": [0.0, FAR, 0.6]}})


def _far_task_target(task_name, target):
    def reset(env):
        env.reset(seed=0)
        task = next(t for t in env.tasks if t.name == task_name)
        task.set_target(target)

    return reset


CASES = {
    "ghc_gym/KukaPrioritySwitch-v1": (_far_priority_switch, "1>2>3"),
    "ghc_gym/KukaLemniscate-v1": (_far_lemniscate, "2>1>3"),
    "ghc_gym/KukaObstacle-v1": (_far_task_target("ee", [FAR, FAR, 0.5]), "2>1>3"),
    "ghc_gym/KukaForce-v1": (_far_task_target("ee", [FAR, 0.0, 0.3]), "1>2>3"),
}


@pytest.mark.parametrize("preset", ["paper", "real"])
@pytest.mark.parametrize("env_id", sorted(CASES))
def test_limits_hold_with_targets_a_kilometre_away(env_id, preset):
    reset, hierarchy = CASES[env_id]
    env = gym.make(env_id, preset=preset, control_substeps=1).unwrapped
    reset(env)
    action = env.encode_action(hierarchy)
    ctrl = env.controller
    ticks = feasible = 0
    for _ in range(400):
        env._refresh()
        contact = env._contact()
        ct = None if contact is None else contact[0].T @ contact[1]
        q, v = env.sim.q, env.sim.v
        ok = limits_feasible(ctrl, q, v, ct)
        bounds = next_velocity_bounds(ctrl.limits, q, v)
        _, _, terminated, truncated, info = env.step(action)
        assert not info["fallback"]
        ticks += 1
        if ok:
            feasible += 1
            assert info["slack_max"] <= 1e-9, (ticks, info["active_limits"])
            v_next = env.sim.v
            # MuJoCo integrates its own dynamics: allow 1 % of the bound for model mismatch.
            assert np.all(v_next <= bounds.upper + 0.01 * ctrl.limits.v_max + 1e-9)
            assert np.all(v_next >= bounds.lower - 0.01 * ctrl.limits.v_max - 1e-9)
        if terminated or truncated:
            break
    assert ticks == 400, info.get("termination_reason")
    assert feasible >= 0.9 * ticks
    assert np.max(np.abs(env.sim.v) / ctrl.limits.v_max) <= 1.01
