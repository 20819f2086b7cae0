"""The base environment: a KUKA arm in MuJoCo under GHC, whose action is the task priorities.

Data path of one :meth:`GHCEnv.step`: decode the action into a priority matrix ``alpha``; then, at
every control tick (the simulation step, 1 kHz by default) for ``control_substeps`` ticks: read
``q, v``, update the task targets, compute the torques with the controller (arrays in, arrays out)
and step MuJoCo. The controller never sees MuJoCo and this layer never builds a QP.
"""

from __future__ import annotations

from abc import abstractmethod
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle

from ghc_gym.controller import (
    COMPILED_SOLVER,
    CONTROLLERS,
    Controller,
    QPSolveError,
    Task,
    available_solvers,
    make_controller,
    parse_hierarchy,
    validate_alpha,
)
from ghc_gym.envs.actions import PARAMETRIZATIONS, PriorityParametrization
from ghc_gym.envs.failures import MAX_FALLBACK_TICKS, FailureHandling
from ghc_gym.envs.observation import Observation
from ghc_gym.envs.priority_state import PriorityState
from ghc_gym.envs.simulation import Marker, SceneBuilder, Simulation
from ghc_gym.envs.state import EnvState
from ghc_gym.envs.validation import (
    check_bool,
    check_choice,
    check_controller_options,
    check_int,
    check_mapping,
    check_real,
    check_string,
    check_vector,
)
from ghc_gym.robots import PRESETS, ROBOTS, get_robot

__all__ = ["ACTION_MODES", "GHCEnv"]

ACTION_MODES = ("alpha", "alpha_rate")

#: Bounds of the simulation and control period [s] ...
MIN_TIMESTEP, MAX_TIMESTEP = 1e-5, 0.01
#: ... and of the policy period ``control_substeps * timestep`` [s].
MAX_POLICY_PERIOD = 1.0
#: Largest rendered frame side [px].
MAX_FRAME_SIZE = 8192


def _fmt(values: np.ndarray) -> str:
    """A short printout of a joint vector."""
    return np.array2string(np.asarray(values), precision=3, separator=", ")


class GHCEnv(PriorityState, FailureHandling, Observation, EnvState, gym.Env, EzPickle):
    """Base class of the ghc_gym environments (see the subclasses for tasks and rewards).

    Keyword Args:
        robot: ``"kuka_lwr4"`` (default) or ``"kuka_iiwa14"``.
        preset: ``"paper"`` (gravity off, 1.2 rad/s, 1.5 N m) or ``"real"`` (gravity, datasheet).
        controller: ``"ghc"``, ``"hqp"`` or ``"weighted"``. The baselines take the same action:
            HQP rounds the priorities to a strict order at 0.5 (non-strict values and partial
            deletion are lost); the weighted QP turns them into task weights.
        solver: the controller's QP solver; None (default) for its engine's own (see
            :class:`~ghc_gym.controller.Controller`): ``"dual_active_set"`` on the compiled engine,
            ``"piqp"`` on the reference engine. Any other name is a qpsolvers backend and runs the
            controller on the reference engine.
        control_substeps: control ticks per env step (the policy acts every
            ``control_substeps * timestep`` seconds).
        timestep: simulation and control period [s].
        action_mode: ``"alpha"`` (the action sets the priorities) or ``"alpha_rate"`` (it sets their
            rate of change, integrated every tick and clipped to [0, 1]).
        parametrization: ``"pairwise"`` or ``"full"`` (see :mod:`ghc_gym.envs.actions`).
        allow_deletion: whether the action can delete (deactivate) the deletable tasks.
        transition_time: in ``"alpha"`` mode, duration [s] of the eq. 15 transition from the current
            priorities to a newly commanded set; 0 switches at once.
        max_rate: in ``"alpha_rate"`` mode, the rate [1/s] that an action of +-1 means.
        controller_options: extra keyword arguments of the controller (e.g. ``regularization``).
        report_timing: add ``solve_time`` and ``controller_time`` [s, summed over the step's ticks]
            to ``info``. Off by default because wall times differ between identical runs, and
            Gymnasium's determinism check compares infos; :attr:`last_timing` always has them.
        render_mode: None, ``"human"`` or ``"rgb_array"``.
        width: frame width [px] for ``"rgb_array"`` (1 to 8192).
        height: frame height [px] (1 to 8192).
        max_fallback_ticks: consecutive control ticks on the safe torque (failed QPs) that an
            episode tolerates; one more ends it as truncated (default 50, 0 ends it at the first).
        strict: raise :class:`~ghc_gym.controller.QPSolveError` at the first failed QP instead.

    **Checks.** Every argument and reset option is checked (:mod:`ghc_gym.envs.validation`): a
    value of the wrong kind raises ``TypeError``, a value out of range ``ValueError``, each naming
    the argument, the value and what is allowed. ``timestep`` lies in [1e-5, 0.01] s (the
    controller runs at the simulation rate), the policy period ``control_substeps * timestep`` is
    at most 1 s, and a hierarchy (``initial_hierarchy``, ``options["hierarchy"]``) may not delete
    a task the action cannot delete (posture never is).

    **Failures and the penalty.** An episode ends before its time limit on a failure, truncated
    (``truncated=True``): more than ``max_fallback_ticks`` consecutive QP failures, an unstable
    simulation (MuJoCo's ``mjWARN_BADQACC``/``BADQVEL``/``BADQPOS`` counters, read after every
    tick: MuJoCo then resets its data inside ``mj_step``; the state before that tick is put back
    and returned) or a non-finite state; and terminated (``terminated=True``) on an unsafe joint
    state or an env's own condition. Either way ``info["termination_reason"]`` says why and the
    step's reward is :attr:`failure_penalty`, the lowest reward of one step times the registered
    episode limit: ending early never pays more than carrying on to the limit.

    **Versions.** ``-v1`` (current): the observation ends with the time since the reset [s]; an
    episode that ends before its limit pays :attr:`failure_penalty`; failures (QP failures beyond
    ``max_fallback_ticks``, MuJoCo instabilities, a non-finite state) end it as truncated; the
    arguments are checked (see above); ``solver=None`` runs GHC on the compiled engine.
    ``-v0``: the same dynamics and rewards without the time in the observation, without the
    penalty, a non-finite state terminated, MuJoCo's own recovery went unnoticed.

    **State.** :meth:`get_state` and :meth:`set_state` save and restore everything the next steps
    depend on (bit-identical continuation); ``reset(options={"qpos": ..., "qvel": ...})`` chooses
    the start state (checked for shape, finiteness and joint limits; the velocity may exceed its
    bound). Pickling an env re-runs its constructor (EzPickle): the copy is a new env, not a saved
    state; use ``set_state`` on it to carry a state over.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}

    def __init__(
        self,
        *,
        robot: str = "kuka_lwr4",
        preset: str = "paper",
        controller: str = "ghc",
        solver: str | None = None,
        control_substeps: int = 20,
        timestep: float = 0.001,
        action_mode: str = "alpha",
        parametrization: str = "pairwise",
        allow_deletion: bool = True,
        transition_time: float = 0.0,
        max_rate: float = 2.0,
        controller_options: dict[str, Any] | None = None,
        report_timing: bool = False,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        max_fallback_ticks: int = MAX_FALLBACK_TICKS,
        strict: bool = False,
        **kwargs: Any,
    ) -> None:
        if kwargs:  # subclasses pass their own keyword arguments on; anything left is unknown
            raise TypeError(f"{type(self).__name__} got unknown keyword arguments: {sorted(kwargs)}")
        check_choice("robot", robot, sorted(ROBOTS))
        check_choice("preset", preset, sorted(PRESETS))
        check_choice("controller", controller, sorted(CONTROLLERS))
        if solver is not None:
            check_choice("solver", solver, [COMPILED_SOLVER, *available_solvers()])
        timestep = check_real("timestep", timestep, low=MIN_TIMESTEP, high=MAX_TIMESTEP, unit="s")
        substeps_max = int(MAX_POLICY_PERIOD / timestep + 1e-9)
        control_substeps = check_int("control_substeps", control_substeps, low=1, high=substeps_max)
        check_choice("action_mode", action_mode, ACTION_MODES)
        check_choice("parametrization", parametrization, PARAMETRIZATIONS)
        check_bool("allow_deletion", allow_deletion)
        max_rate = check_real("max_rate", max_rate, low=0.0, low_open=True, high=1.0 / timestep, unit="1/s")
        options = check_controller_options(controller, controller_options)
        check_bool("report_timing", report_timing)
        check_choice("render_mode", render_mode, self.metadata["render_modes"], allow_none=True)
        width = check_int("width", width, low=1, high=MAX_FRAME_SIZE)
        height = check_int("height", height, low=1, high=MAX_FRAME_SIZE)
        self.max_fallback_ticks = check_int("max_fallback_ticks", max_fallback_ticks, low=0)
        self.strict = check_bool("strict", strict)
        self.robot = get_robot(robot)
        self.preset = preset
        self.control_substeps = control_substeps
        self.action_mode = action_mode
        self._transition_time = check_real("transition_time", transition_time, low=0.0, unit="s")
        self.max_rate = max_rate
        self.render_mode = render_mode
        self.report_timing = bool(report_timing)
        self.last_timing: dict[str, float] = {"solve_time": 0.0, "controller_time": 0.0}
        self.width, self.height = width, height

        self.sim = Simulation(self.robot, preset, scene=self._scene_builder(), timestep=timestep)
        visual = self.sim.model.vis.global_  # the offscreen buffer must hold the requested frame
        visual.offwidth, visual.offheight = max(visual.offwidth, width), max(visual.offheight, height)
        self.tasks: list[Task] = self._make_tasks()
        self.task_names: tuple[str, ...] = tuple(t.name for t in self.tasks)
        deletable = [allow_deletion and name in self._deletable_tasks() for name in self.task_names]
        self.parametrization = PriorityParametrization(self.task_names, parametrization, deletable)
        frames = tuple(dict.fromkeys(self._tracked_frames()))
        self.controller: Controller = make_controller(
            controller,
            self.robot.robot_model(preset, frames=frames),
            self.tasks,
            self.sim.limits,
            dt=self.sim.dt,
            solver=solver,
            **options,
        )
        self.dt = self.sim.dt * self.control_substeps
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}

        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.parametrization.size,), dtype=np.float32)
        self._episode = 0
        self._errors_key: tuple[int, float] | None = None
        self._refreshed_key: tuple[int, float] | None = None
        self._errors: list[np.ndarray] = []
        low, high = self._observation_bounds()
        self.observation_space = spaces.Box(low, high, dtype=np.float64)
        self._alpha = np.zeros((len(self.tasks),) * 2)
        self._alpha_from = self._alpha.copy()
        self._alpha_to = self._alpha.copy()
        self._params = np.zeros(self.parametrization.size)
        self._transition_start = 0.0
        #: ``(alpha_from, alpha_to, t1, alpha)`` once a transition has ended (see _advance_alpha).
        self._settled: tuple | None = None
        self._inverse_tau_max = 1.0 / self.sim.limits.tau_max
        self._fallback_run = 0  # consecutive control ticks on the safe torque
        self._pre_step = (np.empty(self.sim.model.nq), np.empty(self.sim.model.nv))
        self._viewer = None
        EzPickle.__init__(
            self,
            robot=robot,
            preset=preset,
            controller=controller,
            solver=solver,
            control_substeps=control_substeps,
            timestep=timestep,
            action_mode=action_mode,
            parametrization=parametrization,
            allow_deletion=allow_deletion,
            transition_time=transition_time,
            max_rate=max_rate,
            controller_options=controller_options,
            report_timing=report_timing,
            render_mode=render_mode,
            width=width,
            height=height,
            max_fallback_ticks=max_fallback_ticks,
            strict=strict,
            **self._pickle_kwargs(),
        )

    # ------------------------------------------------------------------ subclass hooks
    def _scene_builder(self) -> SceneBuilder | None:
        """Function adding the scene's bodies to the robot's MjSpec (default: none)."""
        return None

    @abstractmethod
    def _make_tasks(self) -> list[Task]:
        """The controller's tasks, in priority-matrix order."""

    def _deletable_tasks(self) -> tuple[str, ...]:
        """Names of the tasks the action may delete (default: all but ``"posture"``)."""
        return tuple(t.name for t in self.tasks if t.name != "posture")

    def _tracked_frames(self) -> tuple[str, ...]:
        """Frames the robot model must track."""
        return (self.robot.ee_site, self.robot.elbow_site)

    @abstractmethod
    def _reset_episode(
        self, rng: np.random.Generator, options: dict[str, Any]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Draw targets and return the initial ``(q, alpha)``."""

    def _reset_hierarchy(
        self, options: dict[str, Any], default: str, known: tuple[str, ...] = ()
    ) -> np.ndarray:
        """The priorities at reset: ``options["hierarchy"]`` or ``default``.

        Every other key of ``options`` must have been consumed (popped) by the caller already;
        ``known`` names them for the error message.

        Raises:
            ValueError: unknown reset options remain, or the hierarchy is invalid.
        """
        if options:
            unknown = sorted(k for k in options if k != "hierarchy")
            if unknown:
                names = ", ".join((*known, "hierarchy", "qpos", "qvel"))
                raise ValueError(f"unknown reset options {unknown}; known: {names}")
        if "hierarchy" in options:
            return self._check_hierarchy("options['hierarchy']", options.pop("hierarchy"))
        return self._check_hierarchy("initial_hierarchy", default)

    def _check_hierarchy(self, name: str, value: Any) -> np.ndarray:
        """The priority matrix of a hierarchy string, which must keep every non-deletable task.

        Raises:
            TypeError: ``value`` is not a string.
            ValueError: bad syntax, or it deletes a task that the action cannot delete (posture
                never; with ``allow_deletion=False`` none).
        """
        check_string(name, value, "a hierarchy string such as '1>2>3'")
        try:
            alpha = parse_hierarchy(value, len(self.tasks))
        except ValueError as exc:
            raise ValueError(
                f"{name} must be a hierarchy of tasks 1..{len(self.tasks)}, got {value!r}: {exc}"
            ) from None
        deleted = [
            self.task_names[k]
            for k in range(len(self.tasks))
            if alpha[k, k] > 0.0 and not self.parametrization.deletable[k]
        ]
        if deleted:
            deletable = [self.task_names[k] for k in self.parametrization.deletable_tasks]
            raise ValueError(
                f"{name} must name every task that cannot be deleted (posture never is; deletable "
                f"here: {deletable}), got {value!r}, which deletes {deleted}"
            )
        return alpha

    def _after_reset(self) -> None:
        """Set what depends on the start state (called after the simulation is reset)."""

    def _worst_step_reward(self) -> float:
        """The lowest reward one step can pay (every term at its bound); sets the failure penalty."""
        return -10.0

    def _extra_state(self) -> dict[str, Any]:
        """Env-specific state for :meth:`get_state` (phases, obstacle motion, measurements)."""
        return {}

    def _set_extra_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`_extra_state` returned."""

    def _before_tick(self) -> None:
        """Update time-varying targets and measurements before a control tick."""

    def _contact(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Measured contact ``(jacobian, wrench on the robot)`` for the controller, or None."""
        return None

    def _after_tick(self) -> None:
        """Accumulate per-tick quantities after a simulation step."""

    def _extra_observation(self) -> np.ndarray:
        """Env-specific observation entries (targets, phase, forces, obstacle)."""
        return np.zeros(0)

    @abstractmethod
    def _reward(self) -> tuple[float, dict[str, float]]:
        """Reward of the last env step and its terms."""

    def _extra_info(self) -> dict[str, Any]:
        """Env-specific ``info`` entries of a step."""
        return {}

    def _terminate(self) -> tuple[bool, str]:
        """Whether the episode ends (beyond the common unsafe-state check), and why."""
        return False, ""

    def _pickle_kwargs(self) -> dict[str, Any]:
        """The subclass's own constructor arguments (for EzPickle)."""
        return {}

    # ------------------------------------------------------------------ public API
    @property
    def alpha(self) -> np.ndarray:
        """The current priority matrix ``(nt, nt)`` (a copy)."""
        return self._alpha.copy()

    @property
    def time(self) -> float:
        """Simulated time since the reset [s]."""
        return self.sim.time

    def encode_action(self, alpha: np.ndarray | str) -> np.ndarray:
        """Action (``"alpha"`` mode) that commands the priority matrix ``alpha``.

        Args:
            alpha: ``(nt, nt)`` matrix, or a hierarchy string such as ``"1>2>3"``.
        """
        if isinstance(alpha, str):
            alpha = parse_hierarchy(alpha, len(self.tasks))
        params = self.parametrization.encode(alpha)
        return (2.0 * params - 1.0).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Reset the episode (see :class:`gymnasium.Env`).

        Options of every env: ``"hierarchy"`` (the priorities at reset), ``"qpos"`` and ``"qvel"``
        (the start state, ``(n,)`` each, instead of the env's draw; the draw still happens, so
        the random stream is the same); the envs document theirs. Unknown names raise.
        """
        if seed is not None:
            check_int("seed", seed, low=0)
        options = check_mapping("options", options)
        super().reset(seed=seed)
        n = self.robot.n_joints
        q_start = v_start = None
        if options.get("qpos") is not None:
            lim = self.sim.limits
            q_start = check_vector("options['qpos']", options.pop("qpos"), n, unit="rad")
            outside = np.flatnonzero((q_start < lim.q_min) | (q_start > lim.q_max))
            if outside.size:
                raise ValueError(
                    "options['qpos'] must lie within the joint limits "
                    f"[{_fmt(lim.q_min)}, {_fmt(lim.q_max)}] rad; "
                    f"joints {[int(j) + 1 for j in outside]} are outside: {_fmt(q_start)}"
                )
        if options.get("qvel") is not None:
            v_start = check_vector("options['qvel']", options.pop("qvel"), n, unit="rad/s")
        options.pop("qpos", None), options.pop("qvel", None)
        self.controller.reset()
        q0, alpha0 = self._reset_episode(self.np_random, options)
        self.sim.reset(q0 if q_start is None else q_start, v_start)
        self._after_reset()
        self._alpha = validate_alpha(alpha0, len(self.tasks))
        self._alpha_from = self._alpha.copy()
        self._alpha_to = self._alpha.copy()
        self._transition_start = 0.0
        self._params = self._params_of(self._alpha)
        self._fallback_run = 0
        self._episode += 1  # the task targets changed: cached task errors are stale
        self._refresh()
        obs = self._observation()
        info = {"task_errors": self._named_errors(), "alpha": self.alpha, "time": self.time}
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action: np.ndarray):
        """Apply the priorities for ``control_substeps`` control ticks (see the module docstring)."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action contains NaN or infinite values: {action!r}")
        clipped = bool(np.any(np.abs(a) > 1.0))
        a = np.clip(a, -1.0, 1.0)
        if self.action_mode == "alpha":
            self._command_alpha(self.parametrization.decode(0.5 * (a + 1.0)))
            rate = None
        else:
            rate = a * self.max_rate
        solve_time = controller_time = 0.0
        fallback_ticks = 0
        active: set[str] = set()
        slack_max = 0.0
        status = "optimal"
        tau_ratio = 0.0
        failure = ""
        for _ in range(self.control_substeps):
            self._advance_alpha(rate)
            self._refresh()
            contact = self._contact()
            try:
                out = self.controller.compute(
                    self.sim.q,
                    self.sim.v,
                    self._alpha,
                    *(contact if contact is not None else (None, None)),
                )
                tau = out.tau
                d = out.diagnostics
                if d.status != "optimal" and not status.startswith("failed"):
                    status = d.status
                solve_time += d.solve_time
                controller_time += d.compute_time
                active.update(d.active_limits)
                slack_max = max(slack_max, *d.slack.tolist())
                self._fallback_run = 0
            except QPSolveError as exc:
                if self.strict:
                    raise QPSolveError(
                        f"{exc} (at t = {self.time:.6g} s; strict=True raises at the first QP failure)",
                        exc.problem,
                        exc.solution,
                        exc.solver,
                        exc.level,
                    ) from exc
                status = f"failed: {exc}"
                self._fallback_run += 1
                if self._fallback_run > self.max_fallback_ticks:
                    failure = (
                        f"QP failed on {self._fallback_run} consecutive control ticks "
                        f"(max_fallback_ticks={self.max_fallback_ticks})"
                    )
                    break
                tau = self._safe_torque()
                fallback_ticks += 1
            tau_ratio = max(tau_ratio, *map(abs, (tau * self._inverse_tau_max).tolist()))
            failure = self._checked_step(tau)
            if failure:
                break
            self._after_tick()
        # Targets and measurements at the time of the state returned (the last tick set them for
        # its own start): observation, reward and info all describe the same instant.
        self._refresh()
        obs = self._observation()
        if failure:
            terminated, reason = False, failure
        else:
            reward, terms = self._reward()
            terminated, reason = self._unsafe()
            if reason == "non-finite state":  # a failure, not a state of the task
                terminated, failure = False, reason
            elif not terminated:
                terminated, reason = self._terminate()
        if reason:  # an episode that ends before its limit pays the failure penalty (never profits)
            reward = self.failure_penalty
            terms = {"failure": reward}
        info = {
            "task_errors": self._named_errors(),
            "tau": self.sim.data.ctrl[self.sim._act].copy(),
            "alpha": self.alpha,
            "solver_status": status,
            "active_limits": tuple(sorted(active)),
            "slack_max": slack_max,
            "max_torque_ratio": tau_ratio,
            "reward_terms": terms,
            "fallback": fallback_ticks > 0,
            "fallback_ticks": fallback_ticks,
            "action_clipped": clipped,
            "time": self.time,
        }
        info.update(self._extra_info())
        self.last_timing = {"solve_time": solve_time, "controller_time": controller_time}
        if self.report_timing:
            info.update(self.last_timing)
        if reason:
            info["termination_reason"] = reason
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), terminated, bool(failure), info

    def _render_markers(self) -> list[Marker]:
        """Targets and paths drawn into rendered frames (default: none)."""
        return []

    def render(self):
        """``"rgb_array"``: an ``(height, width, 3)`` uint8 frame; ``"human"``: a viewer window.

        Frames show the task targets as markers (red: end effector, green: elbow) and the env's
        paths and safety zones; the markers are not part of the simulated model.
        """
        if self.render_mode == "rgb_array":
            return self.sim.render(self.width, self.height, markers=self._render_markers())
        if self.render_mode == "human":
            import mujoco.viewer

            if self._viewer is None:
                self._viewer = mujoco.viewer.launch_passive(self.sim.model, self.sim.data)
            self._viewer.sync()
        return None

    def close(self) -> None:
        """Release the renderer and the viewer."""
        self.sim.close()
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    # ------------------------------------------------------------------ internals

    def _refresh(self) -> None:
        """Run :meth:`_before_tick` once per simulated state.

        The end of a step and the first tick of the next see the same state; measurements that
        count (the force task's release hysteresis) must see it once.
        """
        key = (self._episode, self.sim.data.time)
        if key != self._refreshed_key:
            self._refreshed_key = key
            self._before_tick()
