"""The action and state fuzz of the envs: one fuzzed episode and its checks (tests and benchmarks).

An episode starts an env from an extreme state set through ``reset(options={"qpos", "qvel"})``
(the stretched arm, joints at their limits, velocities near and past their bounds) and sends
extreme, rapidly alternating or random actions, one control tick per step. Asserted at every
step: no exception, a finite observation and reward, torques within their bounds; and, whenever
braking was possible, the velocity and braking-distance bounds held with zero slack. The oracle
for "braking possible": an LP finds some ``qdd`` that meets the torque bounds and the next-velocity
bounds with zero slack, with a margin (``BRAKING_MARGIN``), at that state. ``tests/test_fuzz.py``
draws the episodes with hypothesis; ``benchmarks/fuzz.py`` draws more and writes the counts.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from scipy.optimize import linprog

import ghc_gym.envs  # noqa: F401 - the env classes
from ghc_gym.controller import generalized_projectors, next_velocity_bounds
from ghc_gym.envs.base import ACTION_MODES
from ghc_gym.envs.registration import ENV_KWARGS, ENV_SPECS

__all__ = ["BRAKING_MARGIN", "ENV_IDS", "Counts", "fuzz_episode"]

ENV_IDS = sorted(ENV_SPECS)
STEPS = 25
#: MuJoCo integrates its own model of the arm (and adds its contact forces): the next velocity may
#: differ from the controller's by this share of the bound.
MODEL_MARGIN = 0.01


def task_jacobian(ctrl, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The stacked task Jacobian at (q, v) with the tasks' current targets (no integration)."""
    state = ctrl.model.compute(q, v)
    return np.concatenate([t.terms(state, 0.0).jacobian for t in ctrl.tasks])


#: "Braking possible": the limit rows are met with this margin [N m on the torque rows, rad/s^2
#: on the velocity rows]. Closer to infeasible, the exact penalty can give way: the multipliers of
#: a nearly infeasible set grow without bound (seen once in ~20,000 fuzzed ticks, at a margin of
#: 0.9, with 0.005 rad/s of slack).
BRAKING_MARGIN = 1.0


def braking_margin(ctrl, q, v, jacobian, alpha, contact_torque) -> tuple[float, object]:
    """LP oracle: the margin by which the limits can all be met with zero slack at (q, v).

    The largest margin (capped at ``BRAKING_MARGIN``) by which the torque and next-velocity bounds
    can all be met; negative when they cannot.

    Over GHC's own accelerations, ``qdd`` in the range of ``S = [P_1 ... P_nt]`` at this state and
    these priorities (with tasks deleted or projected out, some accelerations are out of its
    reach), parametrised by an orthonormal basis ``U`` of that range (``qdd = U z``).
    """
    state = ctrl.model.compute(q, v)
    S = np.hstack(list(generalized_projectors(jacobian, alpha, ctrl.task_dims, ctrl.eps)))
    U, sigma, _ = np.linalg.svd(S, full_matrices=False)
    U = U[:, sigma > 1e-9 * sigma[0]]
    lim = ctrl.limits
    h = state.bias - (0.0 if contact_torque is None else contact_torque)
    MU = state.mass_matrix @ U
    b = next_velocity_bounds(lim, q, v)
    A = np.vstack([MU, -MU, U, -U])
    ub = np.concatenate([lim.tau_max - h, lim.tau_max + h, (b.upper - v) / ctrl.dt, (v - b.lower) / ctrl.dt])
    r = U.shape[1]
    cost = np.zeros(r + 1)
    cost[-1] = -1.0  # maximise t subject to A z + t <= ub
    res = linprog(
        cost,
        A_ub=np.hstack([A, np.ones((A.shape[0], 1))]),
        b_ub=ub,
        bounds=[(None, None)] * r + [(None, BRAKING_MARGIN)],
        method="highs",
    )
    if res.status != 0:
        return -np.inf, b
    z, t = res.x[:r], res.x[-1]
    return min(t, float(np.min(ub - A @ z))), b  # the margin the point actually has


def start_state(kind: str, v_scale: float, rng: np.random.Generator, spec, limits) -> tuple:
    n = spec.n_joints
    if kind == "stretched":
        q = np.zeros(n)
    elif kind == "at_limits":
        q = rng.choice([-1.0, 1.0], n) * 0.999 * limits.q_max
    else:
        q = rng.uniform(0.9 * limits.q_min, 0.9 * limits.q_max)
    v = rng.choice([-1.0, 1.0], n) * v_scale * limits.v_max * rng.uniform(0.5, 1.0, n)
    return q, v


def actions(pattern: str, shape: tuple[int, ...], rng: np.random.Generator) -> list[np.ndarray]:
    if pattern == "extreme":
        return [rng.choice([-1.0, 1.0], shape) for _ in range(STEPS)]
    if pattern == "alternating":
        a = rng.choice([-1.0, 1.0], shape)
        return [a * (-1) ** k for k in range(STEPS)]
    return [rng.uniform(-1.0, 1.0, shape) for _ in range(STEPS)]


class Counts:
    """Counts of the fuzzed examples, steps and braking cases (accumulated over episodes)."""

    examples = steps = braking_possible = braking_barely = braking_impossible = ended = 0


def fuzz_episode(env_id, action_mode, parametrization, preset, kind, v_scale, pattern, seed, counts=Counts):
    """One fuzzed episode; asserts the properties of the module docstring at every step."""
    rng = np.random.default_rng(seed)
    layer = ACTION_MODES[action_mode]
    # the learning ids register the hierarchy layer's transition: the rate layer takes none
    dropped = (
        {"transition_time": None}
        if layer == "priority_rates" and "transition_time" in ENV_KWARGS[env_id]
        else {}
    )
    env = gym.make(
        env_id,
        preset=preset,
        action=layer,
        parametrization=parametrization,
        control_substeps=1,
        **dropped,
    ).unwrapped
    q0, v0 = start_state(kind, v_scale, rng, env.robot, env.sim.limits)
    obs, _ = env.reset(seed=seed, options={"qpos": q0, "qvel": v0})
    assert np.all(np.isfinite(obs))
    ctrl = env.controller
    tau_max = env.sim.limits.tau_max
    counts.examples += 1
    for action in actions(pattern, env.action_space.shape, rng):
        env._refresh()
        contact = env._contact()
        ct = None if contact is None else contact[0].T @ contact[1]
        q, v = env.sim.q, env.sim.v
        jacobian = task_jacobian(ctrl, q, v)
        obs, reward, terminated, truncated, info = env.step(action)
        # The priorities of that tick (one tick per step): the state before it, its alpha.
        margin_lp, bounds = braking_margin(ctrl, q, v, jacobian, info["alpha"], ct)
        possible = margin_lp >= BRAKING_MARGIN - 1e-9
        counts.steps += 1
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)
        assert np.all(np.abs(info["tau"]) <= tau_max + 1e-9)
        if terminated or truncated:
            assert info["termination_reason"]
            counts.ended += 1
            break
        in_contact = contact is not None or env._contact() is not None
        if possible and not info["fallback"]:
            counts.braking_possible += 1
            assert info["slack_max"] <= 1e-9, info["active_limits"]
            # MuJoCo's next velocity, away from MuJoCo's own joint-limit constraints (its soft
            # limit forces act within a few hundredths of a radian of the range).
            v = env.sim.v
            lim = env.sim.limits
            near_limit = np.any(env.sim.q > 0.98 * lim.q_max) or np.any(env.sim.q < 0.98 * lim.q_min)
            margin = MODEL_MARGIN * lim.v_max + 1e-9
            # Contacts are measured, not predicted (MuJoCo's impact forces act within the tick),
            # and MuJoCo's joint-limit forces on one joint move all of them.
            if not (in_contact or near_limit):
                assert np.all(v <= bounds.upper + margin) and np.all(v >= bounds.lower - margin)
        elif margin_lp > 0.0:
            counts.braking_barely += 1
        else:
            counts.braking_impossible += 1
    env.close()
