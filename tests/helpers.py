"""Shared builders for controller tests."""

import numpy as np
from scipy.optimize import linprog

from ghc_gym.controller import FramePositionTask, PostureTask, make_controller, next_velocity_bounds
from ghc_gym.robots import get_robot

SPEC = get_robot("kuka_lwr4")
J2 = np.array([0.0, 0.0, 0.3105])  # the elbow moves on a sphere of radius 0.40 m around joint 2


def elbow_target(direction):
    d = np.asarray(direction, dtype=float)
    return J2 + 0.40 * d / np.linalg.norm(d)


def three_tasks(ee=(0.4, 0.2, 0.7), elbow=(0.3, 0.4, 0.8), posture=None):
    return [
        FramePositionTask("ee", "ee", ee),
        FramePositionTask("elbow", "elbow", elbow_target(elbow)),
        PostureTask("posture", np.zeros(7) if posture is None else posture),
    ]


def controller(name, preset="paper", limits=True, tasks=None, **kwargs):
    model = SPEC.robot_model(preset)
    lim = SPEC.limits(preset) if limits else None
    return make_controller(name, model, tasks or three_tasks(), lim, **kwargs)


def random_state(rng, v_scale=0.3, q_scale=0.8):
    return rng.uniform(-q_scale, q_scale, 7) * SPEC.q_limit, rng.normal(scale=v_scale, size=7)


def randomize_targets(ctrl, rng):
    ee, elbow, posture = ctrl.tasks
    ee.set_target(rng.uniform([-0.6, -0.6, 0.2], [0.6, 0.6, 1.0]))
    elbow.set_target(elbow_target(rng.normal(size=3) + [0, 0, 1.0]))
    posture.set_target(rng.uniform(-1, 1, 7))


def well_conditioned(ctrl, q, threshold=0.05):
    """Away from kinematic singularities: ee rank 3, elbow rank 2 with margin."""
    state = ctrl.model.compute(q, np.zeros(7))
    s_ee = np.linalg.svd(state.frame("ee").jacobian[:3], compute_uv=False)
    s_el = np.linalg.svd(state.frame("elbow").jacobian[:3], compute_uv=False)
    return s_ee[2] > threshold and s_el[1] > threshold


def limits_feasible(ctrl, q, v, contact_torque=None):
    """LP oracle: some qdd meets the torque bounds and the next-velocity bounds with zero slack.

    Over every ``qdd`` (GHC reaches them all when a task has nothing above it, as in a strict
    hierarchy with the posture task last).
    """
    n = q.size
    state = ctrl.model.compute(q, v)
    lim = ctrl.limits
    M, h = state.mass_matrix, state.bias - (0.0 if contact_torque is None else contact_torque)
    b = next_velocity_bounds(lim, q, v)
    A = np.vstack([M, -M, np.eye(n), -np.eye(n)])
    ub = np.concatenate([lim.tau_max - h, lim.tau_max + h, (b.upper - v) / ctrl.dt, (v - b.lower) / ctrl.dt])
    res = linprog(np.zeros(n), A_ub=A, b_ub=ub - 1e-6, bounds=[(None, None)] * n, method="highs")
    return res.status == 0


def layer_kwargs(env_id, **options):
    """``gym.make`` keyword arguments choosing an action layer on ``env_id``.

    The options the id registers that the chosen layer does not take (the ``-v2`` ids register
    the hierarchy layer's ``transition_time``) are given as None, which drops them.
    """
    from ghc_gym.envs.layers import ACTION_LAYERS
    from ghc_gym.envs.registration import ENV_KWARGS

    layer = ACTION_LAYERS[options.get("action", "priorities")]
    layer_options = ("parametrization", "transition_time", "max_rate", "hierarchies", "dwell_time")
    dropped = {k: None for k in ENV_KWARGS[env_id] if k in layer_options and k not in layer.option_defaults}
    return {**dropped, **options}


def class_ids():
    """One registered id per env class: its first version."""
    from ghc_gym.envs.registration import ENV_VERSIONS

    seen = {}
    for env_id, version in ENV_VERSIONS.items():
        seen.setdefault(version.cls, env_id)
    return sorted(seen.values())


def in_order(env):
    """The strict hierarchy of an env's tasks in their index order (``"1>2>3"``, ``"1>2>3>4"``)."""
    return ">".join(str(k + 1) for k in range(len(env.unwrapped.task_names)))


def play(env, actions, seed):
    """Reset ``env`` with ``seed`` and step ``actions``: ``([obs, obs+reward, ...], reset info)``."""
    obs, info = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, reward, *_ = env.step(a)
        out.append(np.r_[obs, reward])
    return out, info


def record_torques(env):
    """Record ``(time, torque)`` of every tick MuJoCo steps (wraps ``env.sim.step``); returns the list."""
    ticks = []
    step = env.sim.step

    def record(tau):
        ticks.append((env.sim.data.time, np.array(tau, dtype=float)))
        step(tau)

    env.sim.step = record
    return ticks
