"""Action layers: how an env's action becomes the command of each control tick.

An env is a scene, its tasks, a reward, an observation layout and one action layer, chosen by the
env's ``action=`` argument. A layer supplies the action space, turns an action into what every
control tick of the step applies, adds its entries to the observation, saves and restores its part
of the env's state, and describes its action in a table (see :meth:`ActionLayer.table`).

======================  ===================================================================
``action=``             the action
======================  ===================================================================
``"priorities"``        the priorities ``alpha`` in ``Box(-1, 1)`` (pairwise or full
                        parametrization, :mod:`ghc_gym.envs.actions`); a new command starts an
                        eq. 15 transition of ``transition_time`` seconds (0: at once)
``"priority_rates"``    the priorities' rates: an action of +-1 moves a parameter by
                        ``max_rate`` per second, integrated every tick and clipped to [0, 1]
``"hierarchies"``       ``Discrete(k)``: one of ``k`` named hierarchies, reached along eq. 15
                        over ``transition_time`` seconds (default: every strict order)
======================  ===================================================================

Every priority layer leaves the joint limits to the controller's QP (torque, velocity and
position bounds are hard rows, kept whenever they can be met) and the top task exact. A layer
that commands torques directly (``drives_controller = False``) bypasses the QP: its
:meth:`ActionLayer.torque` is applied as it is, clipped by the simulator's actuator bounds only.

**Adding a layer.** Subclass :class:`ActionLayer`, set ``name``, implement ``action_space``,
``command``, ``priorities`` (or ``torque``) and, if it keeps state across ticks, ``get_state`` and
``set_state``; then pass the class as ``action=`` (or add it to :data:`ghc_gym.envs.layers.ACTION_LAYERS`).
"""

from __future__ import annotations

import itertools
import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from ghc_gym.controller.priorities import parse_hierarchy, transition_alpha, validate_alpha
from ghc_gym.envs.actions import PARAMETRIZATIONS, PriorityParametrization
from ghc_gym.envs.observation import ObsEntry, rst_table
from ghc_gym.envs.validation import check_choice, check_real, check_string

__all__ = [
    "ActionContext",
    "ActionLayer",
    "HierarchyLayer",
    "PriorityLayer",
    "PriorityRateLayer",
    "check_transition",
    "strict_orders",
]

#: Default ``transition_time`` [s] and ``max_rate`` [1/s] of the layers that use them.
DEFAULT_TRANSITION_TIME = 0.0
DEFAULT_MAX_RATE = 2.0


@dataclass(frozen=True)
class ActionContext:
    """What a layer knows of its env.

    Attributes:
        task_names: the controller's tasks, in priority-matrix order.
        deletable: for each task, whether the action may delete it.
        control_period: the control tick [s].
        policy_period: the env step [s].
        n_joints: the robot's joints.
        tau_max: the torque bounds [N m].
        q_min: the lower position limits [rad] (None: not given).
        q_max: the upper position limits [rad] (None: not given).
        target_sizes: the size of each task's ``target`` (0: the task has none; None: not given).
    """

    task_names: tuple[str, ...]
    deletable: tuple[bool, ...]
    control_period: float
    policy_period: float
    n_joints: int
    tau_max: np.ndarray
    q_min: np.ndarray | None = None
    q_max: np.ndarray | None = None
    target_sizes: tuple[int, ...] | None = None

    @property
    def n_tasks(self) -> int:
        """Number of tasks."""
        return len(self.task_names)


def check_transition(context: ActionContext, transition_time: float) -> float:
    """``transition_time`` of a layer whose every action restarts its ramp, checked.

    A step's first tick applies the command at the start of its ramp (the previous one), so with
    one control tick per step (``control_substeps=1``) a layer that restarts its ramp at every
    action, even a repeated one (the direct layers), would never apply a new command.

    Raises:
        ValueError: ``transition_time`` > 0 with one control tick per step.
    """
    if transition_time > 0.0 and context.policy_period < 1.5 * context.control_period:
        raise ValueError(
            f"transition_time must be 0 with one control tick per step (control_substeps=1), got "
            f"{transition_time!r}: each step's only tick would apply the start of the transition, so "
            "no new command would take effect"
        )
    return transition_time


def strict_orders(context: ActionContext) -> list[str]:
    """Every strict order of all tasks (``"1>2>3"``, ...), in lexicographic order."""
    return [">".join(str(k + 1) for k in p) for p in itertools.permutations(range(context.n_tasks))]


class ActionLayer(ABC):
    """Base class of the action layers (see the module docstring).

    Args:
        context: the env's tasks and periods.
        options: the layer's own options, by name (each layer documents its own; unknown names
            raise).
    """

    #: The name ``action=`` selects the layer by.
    name: ClassVar[str] = ""
    #: Whether the tick's torque comes from the controller (priorities) or from :meth:`torque`.
    drives_controller: ClassVar[bool] = True
    #: Whether the layer moves task targets at every tick (:meth:`task_offsets`).
    moves_targets: ClassVar[bool] = False
    #: The options the layer takes, with defaults.
    option_defaults: ClassVar[dict[str, Any]] = {}
    #: Whether the last :meth:`command` switched to another hierarchy (the hierarchy layer sets it
    #: per step; False for the others).
    switched: bool = False
    #: Which limits the layer keeps, and how (for its docstring and the env's).
    keeps_limits: ClassVar[str] = (
        "the controller's QP keeps the torque, velocity and position bounds as hard rows "
        "(whenever they can be met); the top task is exact"
    )

    def __init__(self, context: ActionContext, **options: Any) -> None:
        unknown = sorted(set(options) - set(self.option_defaults))
        if unknown:
            known = sorted(self.option_defaults) or "none"
            raise TypeError(
                f"options {unknown} must be options of action={self.name!r}, which takes {known} "
                f"(give {unknown[0]}=None to drop a value the env id registers)"
            )
        self.context = context
        nt = context.n_tasks
        self._alpha = np.zeros((nt, nt))

    # ------------------------------------------------------------------ what a layer supplies
    @property
    @abstractmethod
    def action_space(self) -> spaces.Space:
        """The env's action space."""

    @abstractmethod
    def labels(self) -> list[str]:
        """One label per action entry (continuous) or per choice (discrete)."""

    @abstractmethod
    def command(self, action: Any, time: float) -> bool:
        """Take the action of a step that starts at ``time`` [s]; return whether it was clipped.

        Raises:
            ValueError: the action has the wrong shape or is not finite.
        """

    def priorities(self, time: float) -> np.ndarray:
        """The priority matrix of the control tick at ``time`` [s] (priority layers)."""
        return self._alpha

    def torque(self, time: float, q: np.ndarray, v: np.ndarray, bias: np.ndarray) -> np.ndarray:
        """The torque [N m] of the tick at ``time`` [s] (layers with ``drives_controller = False``).

        ``q`` and ``v`` are the measured state, ``bias`` h(q, v) of the controller's nominal model.
        """
        raise NotImplementedError(f"action={self.name!r} drives the controller; it commands no torque")

    def task_offsets(self, time: float) -> dict[int, np.ndarray]:
        """Offsets added to task targets (by task index) at the tick at ``time`` [s] (default none)."""
        return {}

    @property
    def max_step_cost(self) -> float:
        """The largest :meth:`step_cost` of a step (0: the layer charges nothing)."""
        return 0.0

    def step_cost(self) -> float:
        """What the last :meth:`command` costs (>= 0, reward units), charged as the ``switch`` term."""
        return 0.0

    def start(self, q: np.ndarray, mass_matrix: np.ndarray) -> None:
        """Called after each reset with the start posture ``q`` [rad] and the nominal ``M(q)``."""
        del q, mass_matrix

    def encode(self, hierarchy: str | np.ndarray) -> Any:
        """The action that commands ``hierarchy`` (a string such as ``"1>2>3"`` or a matrix).

        Raises:
            ValueError: the layer cannot command it.
        """
        raise ValueError(f"action={self.name!r} cannot command a hierarchy")

    def reset(self, alpha: np.ndarray) -> None:
        """Start an episode at the priorities ``alpha``."""
        self._alpha = validate_alpha(alpha, self.context.n_tasks)

    @property
    def alpha(self) -> np.ndarray:
        """The priorities applied at the last tick (not a copy)."""
        return self._alpha

    def observation_entries(self) -> list[ObsEntry]:
        """The layer's entries of the observation (default: the priority matrix, row-major)."""
        nt = self.context.n_tasks
        return [ObsEntry("alpha", nt * nt, 0.0, 1.0, "priority matrix alpha, row-major", "")]

    def observation_values(self) -> list[np.ndarray]:
        """The values of :meth:`observation_entries`, in order."""
        return [self._alpha.ravel()]

    def get_state(self) -> dict[str, Any]:
        """The layer's part of the env's state (copies)."""
        return {"alpha": self._alpha.copy()}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`get_state` returned."""
        self._alpha = validate_alpha(state["alpha"], self.context.n_tasks, "state['action']['alpha']")

    def options(self) -> dict[str, Any]:
        """The layer's options as set (for ``env.action_options``)."""
        return {}

    def table(self) -> str:
        """The action as a reStructuredText table: index, meaning and range."""
        space = self.action_space
        if isinstance(space, spaces.Discrete):
            rows = [(str(k), f"command {label}", "") for k, label in enumerate(self.labels())]
            header = ("action", "hierarchy commanded", "")
        else:
            rows = [(str(k), label, "[-1, 1]") for k, label in enumerate(self.labels())]
            header = ("index", "entry", "range")
        return rst_table(header, rows)


class _TransitionLayer(ActionLayer):
    """A layer whose commands are priority matrices reached along eq. 15."""

    def __init__(self, context: ActionContext, **options: Any) -> None:
        super().__init__(context, **options)
        opts = {**self.option_defaults, **options}
        self._transition_time = check_real("transition_time", opts["transition_time"], low=0.0, unit="s")
        self._alpha_from = self._alpha.copy()
        self._alpha_to = self._alpha.copy()
        self._start = 0.0
        #: ``(alpha_from, alpha_to, t1, alpha)`` once a transition has ended (see priorities).
        self._settled: tuple | None = None

    @property
    def transition_time(self) -> float:
        """Duration [s] of the eq. 15 transition to a new command (checked when set)."""
        return self._transition_time

    @transition_time.setter
    def transition_time(self, value: float) -> None:
        self._transition_time = check_real("transition_time", value, low=0.0, unit="s")

    def options(self) -> dict[str, Any]:
        return {"transition_time": self._transition_time}

    def reset(self, alpha: np.ndarray) -> None:
        super().reset(alpha)
        self._alpha_from = self._alpha.copy()
        self._alpha_to = self._alpha.copy()
        self._start = 0.0
        self._settled = None

    def _target(self, target: np.ndarray, time: float) -> None:
        """Start an eq. 15 transition to ``target`` unless it is already the target."""
        if float(np.abs(target - self._alpha_to).max()) <= 1e-9:  # cheaper than np.allclose per step
            return
        self._alpha_from = self._alpha.copy()
        self._alpha_to = target
        self._start = time

    def priorities(self, time: float) -> np.ndarray:
        t1 = self._start
        t2 = t1 + self._transition_time
        settled = self._settled
        # After the transition the priorities stay put: reuse them (no per-tick re-validation).
        if (
            settled is not None
            and time >= t2
            and settled[0] is self._alpha_from
            and settled[1] is self._alpha_to
            and settled[2] == t1
        ):
            self._alpha = settled[3]
            return self._alpha
        self._alpha = transition_alpha(self._alpha_from, self._alpha_to, time, t1, t2)
        self._settled = (self._alpha_from, self._alpha_to, t1, self._alpha) if time >= t2 else None
        return self._alpha

    def get_state(self) -> dict[str, Any]:
        return {
            **super().get_state(),
            "alpha_from": self._alpha_from.copy(),
            "alpha_to": self._alpha_to.copy(),
            "transition_start": self._start,
            "transition_time": self._transition_time,
        }

    def set_state(self, state: dict[str, Any]) -> None:
        super().set_state(state)
        self._alpha_from = np.array(state["alpha_from"], dtype=float)
        self._alpha_to = np.array(state["alpha_to"], dtype=float)
        self._start = float(state["transition_start"])
        self.transition_time = state["transition_time"]
        self._settled = None


class _ParametrizedLayer(ActionLayer):
    """A continuous layer over the priority parameters of :mod:`ghc_gym.envs.actions`."""

    def _setup_parametrization(self, kind: str) -> None:
        check_choice("parametrization", kind, PARAMETRIZATIONS)
        ctx = self.context
        self.parametrization = PriorityParametrization(ctx.task_names, kind, ctx.deletable)
        self._space = spaces.Box(-1.0, 1.0, shape=(self.parametrization.size,), dtype=np.float32)

    @property
    def action_space(self) -> spaces.Box:
        return self._space

    def labels(self) -> list[str]:
        return self.parametrization.labels()

    def _checked(self, action: Any) -> tuple[np.ndarray, bool]:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self._space.shape:
            raise ValueError(f"action must have shape {self._space.shape}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action contains NaN or infinite values: {action!r}")
        clipped = bool(np.any(np.abs(a) > 1.0))
        return np.clip(a, -1.0, 1.0), clipped

    def encode(self, hierarchy: str | np.ndarray) -> np.ndarray:
        alpha = parse_hierarchy(hierarchy, self.context.n_tasks) if isinstance(hierarchy, str) else hierarchy
        return (2.0 * self.parametrization.encode(alpha) - 1.0).astype(np.float32)


class PriorityLayer(_ParametrizedLayer, _TransitionLayer):
    """``action="priorities"``: the action sets the priorities.

    The action ``a`` in ``Box(-1, 1)^k`` maps to parameters ``(a + 1) / 2`` in [0, 1], decoded to
    ``alpha`` by the parametrization; a new command starts an eq. 15 transition of
    ``transition_time`` seconds from the current priorities, evaluated at every control tick; a
    repeated command continues the transition. A step's first tick applies the transition's
    start, so with ``control_substeps=1`` a transition advances only while the action is held (a
    schedule's phases): a policy whose action changes every step wants ``transition_time=0``.

    Options: ``parametrization`` (``"pairwise"`` or ``"full"``), ``transition_time`` [s].
    """

    name = "priorities"
    option_defaults: ClassVar[dict[str, Any]] = {
        "parametrization": "pairwise",
        "transition_time": DEFAULT_TRANSITION_TIME,
    }

    def __init__(self, context: ActionContext, **options: Any) -> None:
        super().__init__(context, **options)
        self._setup_parametrization(options.get("parametrization", "pairwise"))

    def options(self) -> dict[str, Any]:
        """The layer's options as set."""
        return {"parametrization": self.parametrization.kind, "transition_time": self._transition_time}

    def command(self, action: Any, time: float) -> bool:
        """Take the step's action (see :meth:`ActionLayer.command`)."""
        a, clipped = self._checked(action)
        self._target(self.parametrization.decode(0.5 * (a + 1.0)), time)
        return clipped


class PriorityRateLayer(_ParametrizedLayer):
    """``action="priority_rates"``: the action sets the rate of change of the priorities.

    An action of +-1 moves a parameter by ``max_rate`` per second; the parameters are integrated
    at every control tick and clipped to [0, 1], then decoded to ``alpha``.

    Options: ``parametrization`` (``"pairwise"`` or ``"full"``), ``max_rate`` [1/s].
    """

    name = "priority_rates"
    option_defaults: ClassVar[dict[str, Any]] = {"parametrization": "pairwise", "max_rate": DEFAULT_MAX_RATE}

    def __init__(self, context: ActionContext, **options: Any) -> None:
        super().__init__(context, **options)
        self._setup_parametrization(options.get("parametrization", "pairwise"))
        dt = context.control_period
        self.max_rate = check_real(
            "max_rate",
            options.get("max_rate", DEFAULT_MAX_RATE),
            low=0.0,
            low_open=True,
            high=1.0 / dt,
            unit="1/s",
        )
        self._params = np.zeros(self.parametrization.size)
        self._rate = np.zeros(self.parametrization.size)

    def options(self) -> dict[str, Any]:
        """The layer's options as set."""
        return {"parametrization": self.parametrization.kind, "max_rate": self.max_rate}

    def reset(self, alpha: np.ndarray) -> None:
        """Start an episode at the priorities ``alpha``."""
        super().reset(alpha)
        self._params = self.parametrization.encode(self._alpha)  # integrated: it must be exact
        self._rate = np.zeros(self.parametrization.size)

    def command(self, action: Any, time: float) -> bool:
        """Take the step's action (see :meth:`ActionLayer.command`)."""
        a, clipped = self._checked(action)
        self._rate = a * self.max_rate
        return clipped

    def priorities(self, time: float) -> np.ndarray:
        """The priority matrix of the tick at ``time`` [s]."""
        self._params = np.clip(self._params + self._rate * self.context.control_period, 0.0, 1.0)
        self._alpha = self.parametrization.decode(self._params)
        return self._alpha

    def get_state(self) -> dict[str, Any]:
        """The layer's part of the env's state (copies)."""
        return {**super().get_state(), "params": self._params.copy(), "rate": self._rate.copy()}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`get_state` returned."""
        super().set_state(state)
        self._params = np.array(state["params"], dtype=float)
        self._rate = np.array(state["rate"], dtype=float)


class HierarchyLayer(_TransitionLayer):
    """``action="hierarchies"``: a discrete choice among named hierarchies (usable by DQN).

    Action ``k`` commands ``hierarchies[k]``; the priorities move to it along eq. 15 over
    ``transition_time`` seconds, evaluated at every control tick.

    Options: ``hierarchies`` (hierarchy strings; default every strict order of the tasks),
    ``transition_time`` [s], ``dwell_time`` [s] (default 0: off): a choice that differs from the
    hierarchy commanded less than ``dwell_time`` ago is held back (the commanded one stays, and
    the step's ``info["action_clipped"]`` says so), which bounds how often the hierarchy can switch;
    ``switch_cost`` (default 0: off), the reward a switch costs: a step whose action commands another
    hierarchy than the one commanded pays ``-switch_cost`` as the reward term ``switch`` (a choice
    held back by the dwell time is no switch and pays nothing). ``info["switched"]`` says whether
    the step switched, with or without a cost. The cost charges every switch alike, whatever it
    moves; a term on the jerk itself (the env's ``jerk_weight``) charges by the motion.
    """

    name = "hierarchies"
    option_defaults: ClassVar[dict[str, Any]] = {
        "hierarchies": None,
        "transition_time": DEFAULT_TRANSITION_TIME,
        "dwell_time": 0.0,
        "switch_cost": 0.0,
    }

    def __init__(self, context: ActionContext, **options: Any) -> None:
        super().__init__(context, **options)
        names = options.get("hierarchies")
        names = strict_orders(context) if names is None else names
        if isinstance(names, str) or not isinstance(names, Sequence) or not names:
            raise TypeError(f"hierarchies must be a non-empty list of hierarchy strings, got {names!r}")
        self.hierarchies = [
            check_string("hierarchies", h, "a hierarchy string such as '1>2>3'") for h in names
        ]
        self._matrices = []
        for h in self.hierarchies:
            try:
                alpha = parse_hierarchy(h, context.n_tasks)
            except ValueError as exc:
                raise ValueError(
                    f"hierarchies must hold hierarchies of tasks 1..{context.n_tasks}: {h!r}: {exc}"
                ) from None
            kept = [
                context.task_names[k]
                for k in range(context.n_tasks)
                if alpha[k, k] and not context.deletable[k]
            ]
            if kept:
                raise ValueError(
                    f"hierarchies must keep the tasks the action cannot delete; {h!r} deletes {kept}"
                )
            self._matrices.append(alpha)
        self._space = spaces.Discrete(len(self.hierarchies))
        self.dwell_time = check_real("dwell_time", options.get("dwell_time", 0.0), low=0.0, unit="s")
        self.switch_cost = check_real("switch_cost", options.get("switch_cost", 0.0), low=0.0)
        #: Time [s] of the last change of the commanded hierarchy (-inf: none since the reset).
        self._changed_at = -math.inf

    def reset(self, alpha: np.ndarray) -> None:
        """Start an episode at the priorities ``alpha``."""
        super().reset(alpha)
        self._changed_at = -math.inf
        self.switched = False

    @property
    def max_step_cost(self) -> float:
        """``switch_cost``: a step switches at most once."""
        return self.switch_cost

    def step_cost(self) -> float:
        """``switch_cost`` if the last command switched, else 0."""
        return self.switch_cost if self.switched else 0.0

    @property
    def action_space(self) -> spaces.Discrete:
        """The env's action space."""
        return self._space

    def labels(self) -> list[str]:
        """One label per action entry or choice."""
        return list(self.hierarchies)

    def options(self) -> dict[str, Any]:
        """The layer's options as set."""
        return {
            "hierarchies": list(self.hierarchies),
            "transition_time": self._transition_time,
            "dwell_time": self.dwell_time,
            "switch_cost": self.switch_cost,
        }

    def command(self, action: Any, time: float) -> bool:
        """Take the step's action (see :meth:`ActionLayer.command`)."""
        a = np.asarray(action)
        if a.size != 1 or not np.issubdtype(a.dtype, np.number) or a.reshape(()) != int(a.reshape(())):
            raise ValueError(f"action must be an integer in [0, {self._space.n}), got {action!r}")
        k = int(a.reshape(()))
        if not 0 <= k < self._space.n:
            raise ValueError(f"action must be an integer in [0, {self._space.n}), got {action!r}")
        target = self._matrices[k]
        self.switched = False
        if float(np.abs(target - self._alpha_to).max()) <= 1e-9:
            return False
        if time - self._changed_at < self.dwell_time - 1e-9:
            return True  # held back: the commanded hierarchy stays until the dwell time is over
        self._changed_at = time
        self.switched = True
        self._target(target, time)
        return False

    def get_state(self) -> dict[str, Any]:
        """The layer's part of the env's state (copies)."""
        return {**super().get_state(), "changed_at": self._changed_at}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`get_state` returned."""
        super().set_state(state)
        self._changed_at = float(state["changed_at"])

    def encode(self, hierarchy: str | np.ndarray) -> int:
        """The action that commands ``hierarchy``."""
        alpha = parse_hierarchy(hierarchy, self.context.n_tasks) if isinstance(hierarchy, str) else hierarchy
        for k, m in enumerate(self._matrices):
            if np.allclose(m, alpha, atol=1e-9):
                return k
        raise ValueError(f"{hierarchy!r} is not one of the hierarchies of this action: {self.hierarchies}")
