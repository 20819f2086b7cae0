"""Saving and restoring an env's state: ``get_state`` and ``set_state``.

``GHCEnv.get_state`` and ``GHCEnv.set_state`` save and restore everything the next steps
depend on (bit-identical continuation); ``reset(options={"qpos": ..., "qvel": ...})`` chooses
the start state (checked for shape, finiteness and joint limits; the velocity may exceed its
bound). Pickling an env re-runs its constructor with the arguments it was built with
(EzPickle): the copy is a new env, not a saved state; use ``set_state`` on it to carry a
state over.
"""

from __future__ import annotations

import copy
from typing import Any

import mujoco
import numpy as np

from ghc_gym.controller import Task
from ghc_gym.envs.validation import check_mapping, check_real

__all__ = ["capture_state", "restore_state"]

#: MuJoCo's state entries in :meth:`GHCEnv.get_state` (with ``time``).
_MJ_STATE = ("qpos", "qvel", "act", "ctrl", "qacc_warmstart", "mocap_pos", "mocap_quat")


def _object_state(obj: Any) -> dict[str, Any]:
    """A deep copy of an object's attributes, nested tasks as their own states."""
    return {
        key: ("task", _object_state(value)) if isinstance(value, Task) else ("value", copy.deepcopy(value))
        for key, value in vars(obj).items()
    }


def _restore_object(obj: Any, state: dict[str, Any]) -> None:
    """Put back what :func:`_object_state` returned, in place (nested tasks keep their identity)."""
    for key, (kind, value) in state.items():
        if kind == "task":
            _restore_object(getattr(obj, key), value)
        else:
            setattr(obj, key, copy.deepcopy(value))


def capture_state(env: Any) -> dict[str, Any]:
    """Everything the next steps depend on, so that :func:`restore_state` continues bit-identically.

    Holds MuJoCo's state (``time``, ``qpos``, ``qvel``, ``act``, ``ctrl``, ``qacc_warmstart``,
    ``mocap_pos``, ``mocap_quat``, plus a copy of its whole data as ``mjdata``, whose derived
    quantities the next tick reads), the action layer's state (the priorities, their eq. 15
    transition or integrated parameters), the previous tick's torque and acceleration (the
    torque rate and jerk of the next tick), the conditions' delay queue, noise generator and
    draws (:mod:`~ghc_gym.envs.conditions`), every task's targets and internal state (integrators,
    the force task's contact hysteresis), the fallback count, the env's own state (phases,
    obstacle motion, measurements) and the state of ``np_random``. Wrappers' counters (the time
    limit's step count) are not part of it. The dict holds copies and pickles.
    """
    data = env.sim.data
    return {
        "env": type(env).__name__,
        "task_names": env.task_names,
        **{key: np.copy(getattr(data, key)) for key in _MJ_STATE},
        "time": float(data.time),
        "mjdata": copy.copy(data),
        "action_layer": env.action_layer.name,
        "action": env.action_layer.get_state(),
        "tasks": {t.name: _object_state(t) for t in env.tasks},
        "fallback_run": env.failures.fallback_run,
        "smoothness": env.smoothness.get_state(),
        "conditions": env.conditions.get_state(),
        "refreshed": env._refreshed_key == (env._episode, data.time),
        "np_random": copy.deepcopy(env.np_random.bit_generator.state),
        "extra": copy.deepcopy(env._extra_state()),
    }


def restore_state(env: Any, state: dict[str, Any]) -> None:
    """Restore a state from :func:`capture_state` of an env built with the same arguments.

    If MuJoCo's named entries (``qpos``, ``qvel``, ...) were changed, they are applied and
    MuJoCo's derived quantities recomputed (``mj_forward``); otherwise ``mjdata`` is copied
    back as it was, for a bit-identical continuation.

    Raises:
        TypeError: ``state`` is not a dict.
        ValueError: it is missing entries or comes from a different env or robot.
    """
    state = check_mapping("state", state, allow_none=False)
    required = (*_MJ_STATE, "time", "action", "tasks", "smoothness", "conditions", "np_random", "extra")
    missing = [k for k in required if k not in state]
    if missing:
        raise ValueError(f"state is missing {missing}; pass a dict from get_state()")
    if state.get("env") != type(env).__name__ or tuple(state.get("task_names", ())) != env.task_names:
        raise ValueError(
            f"state comes from {state.get('env')!r} with tasks {state.get('task_names')}, "
            f"not from {type(env).__name__} with tasks {env.task_names}"
        )
    if state.get("action_layer") != env.action_layer.name:
        raise ValueError(
            f"state comes from an env with action={state.get('action_layer')!r}, "
            f"not action={env.action_layer.name!r}"
        )
    data, model = env.sim.data, env.sim.model
    for key in _MJ_STATE:
        if np.shape(state[key]) != getattr(data, key).shape:
            raise ValueError(
                f"state[{key!r}] must have shape {getattr(data, key).shape}, got {np.shape(state[key])}"
            )
    saved = state.get("mjdata")
    exact = isinstance(saved, mujoco.MjData) and float(saved.time) == float(state["time"])
    exact = exact and all(np.array_equal(getattr(saved, k), state[k]) for k in _MJ_STATE)
    if exact:
        mujoco.mj_copyData(data, model, saved)
    else:
        mujoco.mj_resetData(model, data)
        for key in _MJ_STATE:
            getattr(data, key)[...] = state[key]
        data.time = check_real("state['time']", state["time"], low=0.0)
        env.sim.forward()
    env.action_layer.set_state(copy.deepcopy(state["action"]))
    for task in env.tasks:
        _restore_object(task, state["tasks"][task.name])
    env.failures.fallback_run = int(state["fallback_run"])
    env.smoothness.set_state(copy.deepcopy(state["smoothness"]))
    env.conditions.set_state(state["conditions"])
    env.np_random.bit_generator.state = copy.deepcopy(state["np_random"])
    env._set_extra_state(copy.deepcopy(state["extra"]))
    env._episode += 1  # cached task errors are stale; the refresh is as it was
    env._refreshed_key = (env._episode, data.time) if state.get("refreshed") else None
