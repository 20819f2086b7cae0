"""Saving and restoring an env's state: :meth:`get_state` and :meth:`set_state`."""

from __future__ import annotations

import copy
from typing import Any

import mujoco
import numpy as np

from ghc_gym.controller import Task, validate_alpha
from ghc_gym.envs.validation import check_mapping, check_real

__all__ = ["EnvState"]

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


class EnvState:
    """``get_state`` / ``set_state`` of :class:`~ghc_gym.envs.base.GHCEnv` (a mixin)."""

    def get_state(self) -> dict[str, Any]:
        """Everything the next steps depend on, so that :meth:`set_state` continues bit-identically.

        Holds MuJoCo's state (``time``, ``qpos``, ``qvel``, ``act``, ``ctrl``, ``qacc_warmstart``,
        ``mocap_pos``, ``mocap_quat``, plus a copy of its whole data as ``mjdata``, whose derived
        quantities the next tick reads), the priorities and their eq. 15 transition, every task's
        targets and internal state (integrators, the force task's contact hysteresis), the
        fallback count, the env's own state (phases, obstacle motion, measurements) and the state
        of ``np_random``. Wrappers' counters (the time limit's step count) are not part of it.
        The dict holds copies and pickles.
        """
        data = self.sim.data
        return {
            "env": type(self).__name__,
            "task_names": self.task_names,
            **{key: np.copy(getattr(data, key)) for key in _MJ_STATE},
            "time": float(data.time),
            "mjdata": copy.copy(data),
            "alpha": self._alpha.copy(),
            "alpha_from": self._alpha_from.copy(),
            "alpha_to": self._alpha_to.copy(),
            "params": self._params.copy(),
            "transition_start": self._transition_start,
            "transition_time": self._transition_time,
            "tasks": {t.name: _object_state(t) for t in self.tasks},
            "fallback_run": self._fallback_run,
            "refreshed": self._refreshed_key == (self._episode, data.time),
            "np_random": copy.deepcopy(self.np_random.bit_generator.state),
            "extra": copy.deepcopy(self._extra_state()),
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore a state from :meth:`get_state` of an env built with the same arguments.

        If MuJoCo's named entries (``qpos``, ``qvel``, ...) were changed, they are applied and
        MuJoCo's derived quantities recomputed (``mj_forward``); otherwise ``mjdata`` is copied
        back as it was, for a bit-identical continuation.

        Raises:
            TypeError: ``state`` is not a dict.
            ValueError: it is missing entries or comes from a different env or robot.
        """
        state = check_mapping("state", state, allow_none=False)
        missing = [k for k in (*_MJ_STATE, "time", "alpha", "tasks", "np_random", "extra") if k not in state]
        if missing:
            raise ValueError(f"state is missing {missing}; pass a dict from get_state()")
        if state.get("env") != type(self).__name__ or tuple(state.get("task_names", ())) != self.task_names:
            raise ValueError(
                f"state comes from {state.get('env')!r} with tasks {state.get('task_names')}, "
                f"not from {type(self).__name__} with tasks {self.task_names}"
            )
        data, model = self.sim.data, self.sim.model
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
            self.sim.forward()
        self._alpha = validate_alpha(state["alpha"], len(self.tasks), "state['alpha']")
        self._alpha_from = np.array(state["alpha_from"], dtype=float)
        self._alpha_to = np.array(state["alpha_to"], dtype=float)
        self._params = np.array(state["params"], dtype=float)
        self._transition_start = float(state["transition_start"])
        self.transition_time = state["transition_time"]
        for task in self.tasks:
            _restore_object(task, state["tasks"][task.name])
        self._fallback_run = int(state["fallback_run"])
        self.np_random.bit_generator.state = copy.deepcopy(state["np_random"])
        self._set_extra_state(copy.deepcopy(state["extra"]))
        self._episode += 1  # cached task errors are stale; the refresh is as it was
        self._errors_key = None
        self._refreshed_key = (self._episode, data.time) if state.get("refreshed") else None
