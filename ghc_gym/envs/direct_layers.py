"""Direct action layers: the same envs acted on without choosing priorities.

They answer "what does acting through priorities buy": the scene, tasks, reward, observation,
episode, termination and penalty stay those of the env; only the action differs.

======================  ===================================================================
``action=``             the action
======================  ===================================================================
``"torque"``            the joint torque, ``Box(-1, 1)^n`` scaled to the torque bounds; no QP
``"joint_target"``      joint-position deltas, ``Box(-1, 1)^n`` scaled to ``max_speed``, the
                        target tracked by a joint PD with compensation of h(q, v); no QP
``"task_target"``       an offset of one task's target (default the end effector),
                        ``Box(-1, 1)^3`` scaled to ``max_offset`` metres; GHC runs with a fixed
                        hierarchy (default: that task on top, the others in their order)
======================  ===================================================================

Every layer takes ``transition_time`` [s]: a new command is reached along the profile of eq. 15
(``0.5 - 0.5 cos``) over that time, evaluated at every control tick (0: at once). Every action
restarts the ramp and a step's first tick applies its start, so with one control tick per step it
must be 0 (:func:`~ghc_gym.envs.action_layers.check_transition`). An action
outside ``[-1, 1]`` is clipped and ``info["action_clipped"]`` says so.

The PD's compensation uses the controller's nominal robot model (never MuJoCo's), so a mismatch
between the two (:mod:`~ghc_gym.envs.conditions`) affects it as it affects the controller.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from ghc_gym.controller.priorities import parse_hierarchy, transition_profile
from ghc_gym.envs.action_layers import DEFAULT_TRANSITION_TIME, ActionContext, ActionLayer, check_transition
from ghc_gym.envs.observation import ObsEntry
from ghc_gym.envs.validation import check_choice, check_real, check_string

__all__ = ["JointTargetLayer", "TaskTargetLayer", "TorqueLayer"]

#: Default joint PD: natural frequency [rad/s] with the nominal inertia (critically damped).
DEFAULT_PD_FREQUENCY = 10.0
#: Largest ``frequency * control period`` of the joint PD (a margin of 2 below discrete instability).
MAX_FREQUENCY_TICKS = 0.5
#: Default largest speed [rad/s] of the joint-target layer's target.
DEFAULT_MAX_SPEED = 1.0
#: Default bound of the task-target offset [m].
DEFAULT_MAX_OFFSET = 0.15


def _per_joint(name: str, value: Any, n: int, unit: str) -> np.ndarray:
    """A positive scalar or ``(n,)`` array, checked."""
    arr = np.asarray(value, dtype=float) if not isinstance(value, str) else None
    if arr is None or arr.ndim > 1 or (arr.ndim == 1 and arr.shape != (n,)):
        raise TypeError(f"{name} must be a number or {n} numbers [{unit}], got {value!r}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0.0):
        raise ValueError(f"{name} must be finite and >= 0 [{unit}], got {value!r}")
    return np.broadcast_to(arr, (n,)).astype(float)


#: The joint PD's choices of each joint's inertia (see :class:`JointTargetLayer`).
INERTIAS = ("apparent", "diagonal")


def joint_inertias(mass_matrix: np.ndarray, inertia: str) -> np.ndarray:
    """Each joint's inertia [kg m^2] for the PD gains: ``1 / (M^-1)_jj`` or ``M_jj``."""
    m = np.asarray(mass_matrix, dtype=float)
    if inertia == "apparent":
        return 1.0 / np.diag(np.linalg.inv(m))
    if inertia == "diagonal":
        return np.diag(m).copy()
    raise ValueError(f"inertia must be one of {INERTIAS}, got {inertia!r}")


class _RampLayer(ActionLayer):
    """A continuous layer whose command ``u`` in ``[-1, 1]^k`` is reached along eq. 15's profile."""

    option_defaults: ClassVar[dict[str, Any]] = {"transition_time": DEFAULT_TRANSITION_TIME}

    def __init__(self, context: ActionContext, size: int, **options: Any) -> None:
        super().__init__(context, **options)
        opts = {**self.option_defaults, **options}
        self.transition_time = opts["transition_time"]
        self._space = spaces.Box(-1.0, 1.0, shape=(size,), dtype=np.float32)
        self._from = np.zeros(size)
        self._to = np.zeros(size)
        self._start = 0.0
        self._command = np.zeros(size)

    @property
    def transition_time(self) -> float:
        """Duration [s] of the ramp to a new command (checked when set: :func:`check_transition`)."""
        return self._transition_time

    @transition_time.setter
    def transition_time(self, value: float) -> None:
        value = check_real("transition_time", value, low=0.0, unit="s")
        self._transition_time = check_transition(self.context, value)

    @property
    def action_space(self) -> spaces.Box:
        """The env's action space."""
        return self._space

    def options(self) -> dict[str, Any]:
        """The layer's options as set."""
        return {"transition_time": self.transition_time}

    def _rest(self) -> np.ndarray:
        """The command at the reset (default: zero)."""
        return np.zeros(self._space.shape[0])

    def reset(self, alpha: np.ndarray) -> None:
        super().reset(alpha)
        rest = self._rest()
        self._from, self._to, self._command, self._start = rest.copy(), rest.copy(), rest.copy(), 0.0

    def command(self, action: Any, time: float) -> bool:
        """Take the step's action: clip it to ``[-1, 1]`` and start the ramp to it."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self._space.shape:
            raise ValueError(f"action must have shape {self._space.shape}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action contains NaN or infinite values: {action!r}")
        clipped = bool(np.any(np.abs(a) > 1.0))
        self._from = self._command.copy()
        self._to = np.clip(a, -1.0, 1.0)
        self._start = time
        return clipped

    def _ramp(self, time: float) -> np.ndarray:
        """The command in ``[-1, 1]^k`` at ``time`` [s]."""
        s = transition_profile(time - self._start, self._transition_time)
        self._command = self._to if s >= 1.0 else self._from + (self._to - self._from) * s
        return self._command

    def get_state(self) -> dict[str, Any]:
        return {
            **super().get_state(),
            "from": self._from.copy(),
            "to": self._to.copy(),
            "command": self._command.copy(),
            "start": self._start,
            "transition_time": self.transition_time,
        }

    def set_state(self, state: dict[str, Any]) -> None:
        super().set_state(state)
        self._from = np.array(state["from"], dtype=float)
        self._to = np.array(state["to"], dtype=float)
        self._command = np.array(state["command"], dtype=float)
        self._start = float(state["start"])
        self.transition_time = state["transition_time"]


class TorqueLayer(_RampLayer):
    """``action="torque"``: the joint torques, ``tau = a * tau_max``; no QP.

    Keeps the torque bounds only (by the scaling and MuJoCo's actuator range); velocity and
    position bounds are the policy's to keep (the env's unsafe-state check still ends an episode
    that breaks them by its margin). Options: ``transition_time`` [s].
    """

    name = "torque"
    drives_controller = False
    keeps_limits = "torque bounds only (the action is scaled to them); no velocity or position bound"

    def __init__(self, context: ActionContext, **options: Any) -> None:
        super().__init__(context, context.n_joints, **options)
        self._tau_max = np.asarray(context.tau_max, dtype=float)

    def labels(self) -> list[str]:
        """One label per action entry."""
        return [f"tau_{j + 1} / tau_max" for j in range(self.context.n_joints)]

    def torque(self, time: float, q: np.ndarray, v: np.ndarray, bias: np.ndarray) -> np.ndarray:
        """The torque [N m] of the tick at ``time`` [s]."""
        return self._ramp(time) * self._tau_max

    def observation_entries(self) -> list[ObsEntry]:
        """The layer's entries of the observation."""
        n = self.context.n_joints
        return [ObsEntry("tau_command", n, -1.0, 1.0, "commanded torque / tau_max", "")]

    def observation_values(self) -> list[np.ndarray]:
        """The values of :meth:`observation_entries`, in order."""
        return [self._command]


class JointTargetLayer(_RampLayer):
    """``action="joint_target"``: joint-position deltas tracked by a joint PD; no QP.

    Each step moves the joint target by ``a * max_speed * policy_period`` (clipped to the position
    range; the target starts at the reset posture, so ``a = 0`` holds it), reached along eq. 15's
    profile over ``transition_time``; every tick applies ``tau = kp (q_target - q) - kd v +
    h(q, v)``, ``h`` from the controller's nominal model, clipped to the torque bounds. Keeps the
    torque bounds (clipped) and keeps the targets inside the position range; the velocity bounds
    are left to the gains and ``max_speed``.

    Options: ``transition_time`` [s]; ``max_speed`` [rad/s] (default 1); ``frequency`` [rad/s]
    (default 10, at most ``0.5 / control period``); ``kp`` [N m/rad] and ``kd`` [N m s/rad],
    scalars or one per joint; ``inertia`` (default ``"apparent"``). By default each joint is a
    critically damped oscillator of natural frequency ``w = frequency`` with a nominal inertia
    ``I_j`` at the episode's start posture: ``kp = w^2 I_j``, ``kd = 2 w I_j`` (fixed gains would be
    stiff on the heavy joints and unstable at the control rate on the light wrist). The gains stay
    diagonal, so a joint held at its torque bound does not drive the others. ``inertia`` chooses
    ``I_j``:

    * ``"apparent"``: ``1 / (M(q0)^-1)_jj``, the inertia joint ``j`` moves with when the others
      are free. The coupled closed loop's modes then lie within ``[0, 2] w^2`` on the KUKA's start
      postures (``M^-1 diag(I)`` has eigenvalues up to 2.0), so the damping stays within the
      explicit tick's stability (``2 w dt * 2.0 <= 2``) up to ``frequency``'s bound of ``0.5 /
      control period``, with no margin left at the bound: near it (120 rad/s at 250 Hz) random
      actions end episodes under the real preset, at the study's 36 rad/s they do not.
    * ``"diagonal"``: ``M_jj(q0)``, as the layer's first version did. It ignores the inertial
      coupling: on the KUKA's start postures ``M^-1 diag(M)`` has eigenvalues up to 13, and from
      ``w`` of about 20 rad/s at 250 Hz the damping alone is past the tick's stability. Under the
      paper preset's 1.5 N m bounds the clipping holds that oscillation; under the real preset a
      zero action diverges (at 36 rad/s within 0.15 s).

    Given ``kp`` or ``kd`` replace the default ones.
    """

    name = "joint_target"
    drives_controller = False
    keeps_limits = "torque bounds (clipped) and targets inside the position range; velocity via the gains"
    option_defaults: ClassVar[dict[str, Any]] = {
        "transition_time": DEFAULT_TRANSITION_TIME,
        "max_speed": DEFAULT_MAX_SPEED,
        "frequency": DEFAULT_PD_FREQUENCY,
        "kp": None,
        "kd": None,
        "inertia": "apparent",
    }

    def __init__(self, context: ActionContext, **options: Any) -> None:
        super().__init__(context, context.n_joints, **options)
        if context.q_min is None or context.q_max is None:
            raise ValueError("action='joint_target' needs the joint position range in the context")
        n = context.n_joints
        opts = {**self.option_defaults, **options}
        self._tau_max = np.asarray(context.tau_max, dtype=float)
        self.max_speed = check_real("max_speed", opts["max_speed"], low=0.0, low_open=True, unit="rad/s")
        # kd dt / M = 2 w dt: past w dt = 0.5 the explicit PD loses its damping margin at the tick
        self.frequency = check_real(
            "frequency",
            opts["frequency"],
            low=0.0,
            low_open=True,
            high=MAX_FREQUENCY_TICKS / context.control_period,
            unit="rad/s",
        )
        self._kp_given = None if opts["kp"] is None else _per_joint("kp", opts["kp"], n, "N m/rad")
        self._kd_given = None if opts["kd"] is None else _per_joint("kd", opts["kd"], n, "N m s/rad")
        self.inertia = check_choice("inertia", opts["inertia"], list(INERTIAS))
        # Unit inertias until a reset: start() sets the episode's gains from M(q0) before any tick.
        self.kp, self.kd = self._gains(np.ones(n))
        self._q_min = np.asarray(context.q_min, dtype=float)
        self._q_max = np.asarray(context.q_max, dtype=float)
        self._mid = 0.5 * (self._q_min + self._q_max)
        self._half = 0.5 * (self._q_max - self._q_min)

    def options(self) -> dict[str, Any]:
        """The layer's options as set."""
        kp = None if self._kp_given is None else self._kp_given.tolist()
        kd = None if self._kd_given is None else self._kd_given.tolist()
        return {
            **super().options(),
            "max_speed": self.max_speed,
            "frequency": self.frequency,
            "kp": kp,
            "kd": kd,
            "inertia": self.inertia,
        }

    def _gains(self, inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(kp, kd)``: the given gains, else the default ones for the joint inertias [kg m^2]."""
        w = self.frequency
        kp = w * w * inertia if self._kp_given is None else self._kp_given
        kd = 2.0 * w * inertia if self._kd_given is None else self._kd_given
        return kp, kd

    def labels(self) -> list[str]:
        """One label per action entry."""
        return [f"q_target_{j + 1} step / (max_speed * policy period)" for j in range(self.context.n_joints)]

    def _rest(self) -> np.ndarray:
        return self._mid.copy()

    def start(self, q: np.ndarray, mass_matrix: np.ndarray) -> None:
        """Start the target at the reset posture ``q`` [rad]; default gains from ``M(q)``."""
        self.kp, self.kd = self._gains(joint_inertias(mass_matrix, self.inertia))
        q0 = np.clip(np.asarray(q, dtype=float), self._q_min, self._q_max)
        self._from, self._to, self._command = q0.copy(), q0.copy(), q0.copy()

    def command(self, action: Any, time: float) -> bool:
        """Take the step's action: clip it to ``[-1, 1]`` and move the target by it."""
        end = self._to
        clipped = super().command(action, time)
        step = self.max_speed * self.context.policy_period
        self._to = np.clip(end + self._to * step, self._q_min, self._q_max)
        return clipped

    @property
    def q_target(self) -> np.ndarray:
        """The joint target [rad] the current step moves to."""
        return self._to.copy()

    def torque(self, time: float, q: np.ndarray, v: np.ndarray, bias: np.ndarray) -> np.ndarray:
        """The PD torque [N m] of the tick at ``time`` [s], clipped to the bounds."""
        target = self._ramp(time)
        tau = self.kp * (target - q) - self.kd * v + bias
        return np.clip(tau, -self._tau_max, self._tau_max)

    def get_state(self) -> dict[str, Any]:
        """The layer's part of the env's state (copies), the episode's gains included."""
        return {**super().get_state(), "kp": self.kp.copy(), "kd": self.kd.copy()}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`get_state` returned."""
        super().set_state(state)
        n = self.context.n_joints
        self.kp = _per_joint("state['action']['kp']", state["kp"], n, "N m/rad")
        self.kd = _per_joint("state['action']['kd']", state["kd"], n, "N m s/rad")

    def observation_entries(self) -> list[ObsEntry]:
        """The layer's entries of the observation."""
        n = self.context.n_joints
        return [ObsEntry("q_target", n, -1.0, 1.0, "joint target, scaled to the position range", "")]

    def observation_values(self) -> list[np.ndarray]:
        """The values of :meth:`observation_entries`, in order."""
        return [(self._command - self._mid) / self._half]


class TaskTargetLayer(_RampLayer):
    """``action="task_target"``: move one task's target, GHC running a fixed hierarchy.

    The target of task ``task`` (default ``"ee"``, a 3-D position task) is its env target plus
    ``a * max_offset`` [m] for each axis; the controller runs the fixed ``hierarchy`` (default: that
    task on top, the other tasks below it in their order). The reward and the observation's task
    errors measure the env's own target, not the moved one. Keeps every limit the controller keeps
    (torque, velocity and position bounds as hard rows of the QP).

    Options: ``transition_time`` [s], ``task``, ``hierarchy``, ``max_offset`` [m] (default 0.15).
    """

    name = "task_target"
    moves_targets = True
    option_defaults: ClassVar[dict[str, Any]] = {
        "transition_time": DEFAULT_TRANSITION_TIME,
        "task": "ee",
        "hierarchy": None,
        "max_offset": DEFAULT_MAX_OFFSET,
    }

    def __init__(self, context: ActionContext, **options: Any) -> None:
        super().__init__(context, 3, **options)
        opts = {**self.option_defaults, **options}
        self.task = check_choice("task", opts["task"], list(context.task_names))
        self._index = context.task_names.index(self.task)
        sizes = context.target_sizes
        if sizes is not None and sizes[self._index] != 3:
            raise ValueError(f"task must be a task with a 3-D position target; {self.task!r} has none")
        self.max_offset = check_real("max_offset", opts["max_offset"], low=0.0, unit="m")
        others = [str(k + 1) for k in range(context.n_tasks) if k != self._index]
        default = ">".join([str(self._index + 1), *others])
        self.hierarchy = check_string(
            "hierarchy", default if opts["hierarchy"] is None else opts["hierarchy"], "a hierarchy string"
        )
        try:
            self._fixed = parse_hierarchy(self.hierarchy, context.n_tasks)
        except ValueError as exc:
            raise ValueError(f"hierarchy must be a hierarchy of tasks 1..{context.n_tasks}: {exc}") from None
        kept = [
            context.task_names[k]
            for k in range(context.n_tasks)
            if self._fixed[k, k] and not context.deletable[k]
        ]
        if kept:
            raise ValueError(f"hierarchy {self.hierarchy!r} deletes {kept}, which the action cannot delete")

    def options(self) -> dict[str, Any]:
        """The layer's options as set."""
        return {
            **super().options(),
            "task": self.task,
            "hierarchy": self.hierarchy,
            "max_offset": self.max_offset,
        }

    def labels(self) -> list[str]:
        """One label per action entry."""
        return [f"{self.task} target offset {axis} / max_offset" for axis in "xyz"]

    def reset(self, alpha: np.ndarray) -> None:
        """Start an episode at the priorities ``alpha``."""
        super().reset(self._fixed)

    def priorities(self, time: float) -> np.ndarray:
        """The fixed hierarchy's priority matrix."""
        return self._alpha

    def task_offsets(self, time: float) -> dict[int, np.ndarray]:
        """The offset [m] of each moved task's target at the tick at ``time`` (by task index)."""
        return {self._index: self._ramp(time) * self.max_offset}

    def observation_entries(self) -> list[ObsEntry]:
        """The layer's entries of the observation."""
        return [ObsEntry("target_offset", 3, -1.0, 1.0, f"{self.task} target offset / max_offset", "")]

    def observation_values(self) -> list[np.ndarray]:
        """The values of :meth:`observation_entries`, in order."""
        return [self._command]
