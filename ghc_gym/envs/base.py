"""The base environment: a KUKA arm in MuJoCo under GHC, acting through an action layer.

An env is built from parts: a scene (:mod:`~ghc_gym.envs.simulation`), its tasks, a reward with
named terms, an observation layout with named slices (:mod:`~ghc_gym.envs.observation`) and an
action layer (:mod:`~ghc_gym.envs.action_layers`). Data path of one :meth:`GHCEnv.step`: the
layer takes the action; then, at every control tick (the simulation step, 1 kHz by default) for
``control_substeps`` ticks: the layer gives the tick's priorities, the env updates the task
targets and measurements, the controller turns ``q, v`` and the priorities into torques (arrays
in, arrays out) and MuJoCo steps; then the observation, the reward's terms, the episode's end and
``info``. The controller never sees MuJoCo and this layer never builds a QP.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium.utils import EzPickle

from ghc_gym.controller import (
    COMPILED_SOLVERS,
    CONTROLLERS,
    Controller,
    Task,
    available_solvers,
    make_controller,
)
from ghc_gym.envs.action_layers import ActionContext, ActionLayer
from ghc_gym.envs.conditions import ConditionModel, Conditions, with_tip_mass
from ghc_gym.envs.failures import MAX_FALLBACK_TICKS, FailureMonitor, StepRecord, controlled_torque
from ghc_gym.envs.hooks import EnvHooks
from ghc_gym.envs.layers import ACTION_MODES, make_action_layer, resolve_action
from ghc_gym.envs.limit_meter import LimitMeter
from ghc_gym.envs.observation import OBS_TIME_BOUND, ObsEntry, ObservationLayout, TaskErrors, state_entries
from ghc_gym.envs.outcome import failure_penalty, reward_scale, step_outcome
from ghc_gym.envs.reset_options import check_hierarchy, reset_hierarchy, start_state
from ghc_gym.envs.simulation import Simulation
from ghc_gym.envs.smoothness import SmoothnessMeter
from ghc_gym.envs.state import capture_state, restore_state
from ghc_gym.envs.step_info import step_info
from ghc_gym.envs.tick_log import TickLog
from ghc_gym.envs.validation import (
    check_bool,
    check_choice,
    check_controller_options,
    check_int,
    check_mapping,
    check_real,
)
from ghc_gym.robots import PRESETS, ROBOTS, get_robot

__all__ = ["ACTION_MODES", "HIERARCHY_CHOICES", "GHCEnv"]


#: Bounds of the simulation and control period [s] ...
MIN_TIMESTEP, MAX_TIMESTEP = 1e-5, 0.01
#: ... and of the policy period ``control_substeps * timestep`` [s].
MAX_POLICY_PERIOD = 1.0
#: Largest rendered frame side [px].
MAX_FRAME_SIZE = 8192
#: The hierarchy layer's default choices (three-task envs): every strict order, 1 or 2 alone above 3.
HIERARCHY_CHOICES = ("1>2>3", "1>3>2", "2>1>3", "2>3>1", "3>1>2", "3>2>1", "1>3", "2>3")


class GHCEnv(EnvHooks, gym.Env, EzPickle):
    """Base class of the ghc_gym environments (see the subclasses for tasks and rewards).

    Keyword Args:
        robot: ``"kuka_lwr4"`` (default) or ``"kuka_iiwa14"``.
        preset: ``"paper"`` (gravity off, 1.2 rad/s, 1.5 N m) or ``"real"`` (gravity, datasheet).
        controller: ``"ghc"``, ``"hqp"`` or ``"weighted"``. The baselines take the same action:
            HQP rounds the priorities to a strict order at 0.5 (non-strict values and partial
            deletion are lost); the weighted QP turns them into task weights.
        solver: the controller's QP solver; None (default) for its engine's own (see
            :class:`~ghc_gym.controller.Controller`): ``"dual_active_set"`` on the compiled engine,
            ``"piqp"`` on the reference engine. ``"daqp"`` runs GHC on the compiled engine with
            DAQP; any other name is a qpsolvers backend and runs the controller on the reference
            engine.
        control_substeps: control ticks per env step (the policy acts every
            ``control_substeps * timestep`` seconds).
        timestep: simulation and control period [s].
        action: the action layer (:mod:`ghc_gym.envs.layers`): ``"priorities"``,
            ``"priority_rates"``, ``"hierarchies"``, the direct ``"torque"``, ``"joint_target"``,
            ``"task_target"``, or an ``ActionLayer`` subclass; ``action_mode`` is the ``-v1``
            name (``"alpha"``, ``"alpha_rate"``).
        parametrization: priority and rate layers' parametrization (None: the layer's default,
            ``"pairwise"``; each layer documents its options).
        transition_time: duration [s] of the eq. 15 transition to each new command (None: the
            layer's default).
        max_rate: rate layer: the rate [1/s] of an action of +-1 (None: its default).
        hierarchies: hierarchy layer: the hierarchies it chooses among (None: the env's
            :attr:`hierarchy_choices`).
        dwell_time: hierarchy layer: the least time [s] between two switches (None: 0, off).
        action_options: further options of the layer (e.g. the joint PD's ``kp`` and ``kd``).
        allow_deletion: whether the action can delete (deactivate) the deletable tasks.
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
        torque_rate_weight: weight of the reward's ``torque_rate`` term (default 0: no term; the
            ``-v2`` ids set it), see :mod:`~ghc_gym.envs.smoothness`.
        jerk_weight: weight of the reward's ``jerk`` term, ``-w min(jerk, 1000)`` per step with
            the step's joint jerk summed over its ticks [rad/s^2] (default 0: no term; no id
            registers it: a shaping term for training smooth policies).
        reward_period: the time [s] one step's reward stands for (None: a step, whatever its
            length); the env's own terms are scaled by ``control_substeps * timestep /
            reward_period`` so that returns compare across decision rates
            (:mod:`~ghc_gym.envs.outcome`). The ``-v2`` ids register 0.1 s, their decision period.
        mass_mismatch: each link's mass and inertia in MuJoCo scaled by a factor from
            ``U[1 - m, 1 + m]`` per episode (default 0: off; :mod:`~ghc_gym.envs.conditions`).
        joint_damping: viscous damping [N m s/rad] added to every joint in MuJoCo.
        joint_friction: dry friction [N m] added to every joint in MuJoCo.
        tip_mass: a point mass [kg] at the tool tip in MuJoCo.
        q_noise: standard deviation [rad] of the noise on the measured joint positions.
        v_noise: standard deviation [rad/s] of the noise on the measured joint velocities.
        delay: time [s] between the controller's command and the torque applied.

    **Checks.** Every argument and reset option is checked (:mod:`ghc_gym.envs.validation`): a
    value of the wrong kind raises ``TypeError``, a value out of range ``ValueError``, each naming
    the argument, the value and what is allowed; an option the chosen action layer does not take
    raises ``TypeError``. ``timestep`` lies in [1e-5, 0.01] s (the controller runs at the
    simulation rate), the policy period ``control_substeps * timestep`` is at most 1 s, and a
    hierarchy (``initial_hierarchy``, ``options["hierarchy"]``) may not delete a task the action
    cannot delete (posture never is).

    **Observation.** Named slices (:attr:`observation_layout`; each env's docstring has the
    table): ``q``, ``v``, one ``error_<task>`` per task, the action layer's entries (``alpha``,
    the priority matrix), the env's own entries, and ``time`` (since the reset [s]).

    **Failures and the penalty** (:mod:`~ghc_gym.envs.failures`): a failure (QP failures beyond
    ``max_fallback_ticks``, an unstable simulation, a non-finite state) ends the episode as
    truncated, an unsafe joint state or an env's own condition terminates it; either way
    ``info["termination_reason"]`` says why and the step pays :attr:`failure_penalty`. A direct
    action layer (no QP) is checked for an unsafe state at every tick; the last observation of an
    ended episode is clipped into the observation space if it left it
    (``info["observation_clipped"]``).

    **Versions**: ``-v2`` registers :data:`~ghc_gym.envs.registration.LEARNING_SETUP`: 250 Hz
    control, a decision every 0.1 s, ``action="hierarchies"`` over :attr:`hierarchy_choices` with
    an eq. 15 transition of 0.1 s, the ``torque_rate`` term (weight 0.03) and rewards per 0.1 s,
    episodes as long in seconds as ``-v1``'s: the class defaults (1 kHz control, 20 ms decisions,
    continuous priorities). Against ``-v0``, ``-v1`` ends the observation with the time, pays
    :attr:`failure_penalty` on an early end, truncates on failures and checks every argument.

    **State** (:mod:`~ghc_gym.envs.state`): :meth:`get_state` and :meth:`set_state` continue
    bit-identically; ``reset(options={"qpos": ..., "qvel": ...})`` chooses the start state.
    Pickling an env re-runs its constructor with the arguments it was built with (EzPickle).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}
    #: Step limit of the env's registered ids (registration reads it) and of direct construction.
    default_episode_steps: ClassVar[int] = 1000
    #: The hierarchy layer's choices when ``hierarchies`` is not given (None: every strict order).
    hierarchy_choices: ClassVar[tuple[str, ...] | None] = None

    def __new__(cls, *args: Any, **kwargs: Any) -> GHCEnv:
        """Record the constructor arguments for pickling."""
        # Every constructor argument, recorded once for pickling (EzPickle re-runs the constructor).
        env = super().__new__(cls)
        env._ezpickle_args, env._ezpickle_kwargs = args, dict(kwargs)
        return env

    def __init__(
        self,
        *,
        robot: str = "kuka_lwr4",
        preset: str = "paper",
        controller: str = "ghc",
        solver: str | None = None,
        control_substeps: int = 20,
        timestep: float = 0.001,
        action: str | type[ActionLayer] = "priorities",
        parametrization: str | None = None,
        transition_time: float | None = None,
        max_rate: float | None = None,
        hierarchies: Sequence[str] | None = None,
        dwell_time: float | None = None,
        action_options: dict[str, Any] | None = None,
        action_mode: str | None = None,
        allow_deletion: bool = True,
        controller_options: dict[str, Any] | None = None,
        report_timing: bool = False,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        max_fallback_ticks: int = MAX_FALLBACK_TICKS,
        strict: bool = False,
        torque_rate_weight: float = 0.0,
        jerk_weight: float = 0.0,
        reward_period: float | None = None,
        mass_mismatch: float = 0.0,
        joint_damping: float = 0.0,
        joint_friction: float = 0.0,
        tip_mass: float = 0.0,
        q_noise: float = 0.0,
        v_noise: float = 0.0,
        delay: float = 0.0,
        **kwargs: Any,
    ) -> None:
        if kwargs:  # subclasses pass their own keyword arguments on; anything left is unknown
            raise TypeError(f"{type(self).__name__} got unknown keyword arguments: {sorted(kwargs)}")
        check_choice("robot", robot, sorted(ROBOTS))
        check_choice("preset", preset, sorted(PRESETS))
        check_choice("controller", controller, sorted(CONTROLLERS))
        if solver is not None:
            check_choice("solver", solver, sorted({*COMPILED_SOLVERS, *available_solvers()}))
        timestep = check_real("timestep", timestep, low=MIN_TIMESTEP, high=MAX_TIMESTEP, unit="s")
        substeps_max = int(MAX_POLICY_PERIOD / timestep + 1e-9)
        control_substeps = check_int("control_substeps", control_substeps, low=1, high=substeps_max)
        action = resolve_action(action, action_mode)
        check_bool("allow_deletion", allow_deletion)
        options = check_controller_options(controller, controller_options)
        check_bool("report_timing", report_timing)
        check_choice("render_mode", render_mode, self.metadata["render_modes"], allow_none=True)
        self.width = check_int("width", width, low=1, high=MAX_FRAME_SIZE)
        self.height = check_int("height", height, low=1, high=MAX_FRAME_SIZE)
        max_fallback_ticks = check_int("max_fallback_ticks", max_fallback_ticks, low=0)
        self.strict = check_bool("strict", strict)
        self.torque_rate_weight = check_real("torque_rate_weight", torque_rate_weight, low=0.0)
        self.jerk_weight = check_real("jerk_weight", jerk_weight, low=0.0)
        if reward_period is not None:
            reward_period = check_real("reward_period", reward_period, low=0.0, low_open=True, unit="s")
        self.reward_period = reward_period
        self.robot = get_robot(robot)
        conditions = Conditions(
            mass_mismatch, joint_damping, joint_friction, tip_mass, q_noise, v_noise, delay
        )
        self.preset = preset
        self.control_substeps = control_substeps
        self.render_mode = render_mode
        self.report_timing = bool(report_timing)
        self.last_timing: dict[str, float] = {"solve_time": 0.0, "controller_time": 0.0}
        self._episode_limit: int | None = None

        # The scene and its tasks.
        scene = self._scene_builder()
        if conditions.tip_mass:
            scene = with_tip_mass(scene, self.robot.ee_site, conditions.tip_mass)
        self.sim = Simulation(self.robot, preset, scene=scene, timestep=timestep)
        model = self.sim.model
        links = [int(model.jnt_bodyid[model.joint(f"joint{j + 1}").id]) for j in range(self.robot.n_joints)]
        self.conditions = ConditionModel(conditions, model, links, self.sim.dt)
        visual = self.sim.model.vis.global_  # the offscreen buffer must hold the requested frame
        visual.offwidth, visual.offheight = (
            max(visual.offwidth, self.width),
            max(visual.offheight, self.height),
        )
        self.tasks: list[Task] = self._make_tasks()
        self.task_names: tuple[str, ...] = tuple(t.name for t in self.tasks)
        self._deletable = tuple(
            allow_deletion and name in self._deletable_tasks() for name in self.task_names
        )
        # The controller.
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
        self.failures = FailureMonitor(
            self.sim, lambda q, v: self.controller.model.compute(q, v).mass_matrix, max_fallback_ticks
        )
        # The action layer.
        context = ActionContext(
            self.task_names,
            self._deletable,
            self.sim.dt,
            self.dt,
            self.robot.n_joints,
            self.sim.limits.tau_max,
            self.sim.limits.q_min,
            self.sim.limits.q_max,
            tuple(int(np.size(getattr(t, "target", ()))) for t in self.tasks),
        )
        self.action_layer: ActionLayer = make_action_layer(
            action,
            context,
            self.hierarchy_choices,
            parametrization=parametrization,
            transition_time=transition_time,
            max_rate=max_rate,
            hierarchies=hierarchies,
            dwell_time=dwell_time,
            action_options=action_options,
        )
        self.action_space = self.action_layer.action_space
        # The observation.
        self.observation_layout = ObservationLayout(self._base_entries())
        self.observation_space = gym.spaces.Box(*self.observation_layout.bounds(), dtype=np.float64)

        self._episode = 0
        self._refreshed_key: tuple[int, float] | None = None
        self._errors = TaskErrors(self.controller.model, self.tasks)
        self._measured_errors = TaskErrors(self.controller.model, self.tasks)
        self._inverse_tau_max = 1.0 / self.sim.limits.tau_max
        self.smoothness = SmoothnessMeter(self.sim.limits.tau_max, self.sim.dt)
        self.limit_meter = LimitMeter(self.sim.limits, self.sim.dt)
        self.tick_log = TickLog(self.sim.n)

    # ------------------------------------------------------------------ public API
    @property
    def alpha(self) -> np.ndarray:
        """The current priority matrix ``(nt, nt)`` (a copy)."""
        return self.action_layer.alpha.copy()

    @property
    def time(self) -> float:
        """Simulated time since the reset [s]."""
        return self.sim.time

    @property
    def action_mode(self) -> str:
        """The ``-v1`` name of the action layer (``"alpha"``, ``"alpha_rate"``), else its name."""
        names = {layer: mode for mode, layer in ACTION_MODES.items()}
        return names.get(self.action_layer.name, self.action_layer.name)

    def _layer_attribute(self, name: str) -> Any:
        """An attribute of the action layer, or AttributeError naming the layer."""
        try:
            return getattr(self.action_layer, name)
        except AttributeError:
            raise AttributeError(f"action={self.action_layer.name!r} has no {name}") from None

    @property
    def parametrization(self):
        """The priority parametrization of a priority or rate layer."""
        return self._layer_attribute("parametrization")

    @property
    def transition_time(self) -> float:
        """Duration [s] of the eq. 15 transition to a new command (priority and hierarchy layers)."""
        return self._layer_attribute("transition_time")

    @transition_time.setter
    def transition_time(self, value: float) -> None:
        self._layer_attribute("transition_time")
        self.action_layer.transition_time = value

    @property
    def max_rate(self) -> float:
        """The rate [1/s] an action of +-1 means (rate layer)."""
        return self._layer_attribute("max_rate")

    @property
    def episode_limit(self) -> int:
        """The episode's step limit: the time limit ``gymnasium.make`` applied, else the default."""
        return self._episode_limit or self.default_episode_steps

    def set_episode_limit(self, steps: int | None) -> None:
        """Tell the env the step limit its time-limit wrapper applies (None: the default)."""
        self._episode_limit = None if steps is None else check_int("steps", steps, low=1)

    @property
    def failure_penalty(self) -> float:
        """Reward of the last step of an episode that ends before its time limit.

        The lowest reward a step can pay times :attr:`episode_limit`: a failed or terminated
        episode never returns more than one that runs to that limit, so ending early cannot pay.
        """
        return failure_penalty(
            self._worst_step_reward(),
            self.episode_limit,
            scale=self.reward_scale,
            torque_rate_weight=self.torque_rate_weight,
            jerk_weight=self.jerk_weight,
            max_step_cost=self.action_layer.max_step_cost,
        )

    @property
    def reward_scale(self) -> float:
        """The factor of the env's own reward terms (:func:`~ghc_gym.envs.outcome.reward_scale`)."""
        return reward_scale(self.control_substeps * self.sim.dt, self.reward_period)

    def encode_action(self, alpha: np.ndarray | str) -> Any:
        """The action that commands the hierarchy ``alpha`` (a string such as ``"1>2>3"`` or a matrix).

        Raises:
            ValueError: the action layer cannot command it.
        """
        return self.action_layer.encode(alpha)

    def get_state(self) -> dict[str, Any]:
        """Everything the next steps depend on (see :func:`~ghc_gym.envs.state.capture_state`)."""
        return capture_state(self)

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore a state from :meth:`get_state` (see :func:`~ghc_gym.envs.state.restore_state`)."""
        restore_state(self, state)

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
        q_start, v_start = start_state(options, self.sim.limits)
        self.controller.reset()
        q0, alpha0 = self._reset_episode(self.np_random, options)
        draws = self.conditions.reset(seed)
        self.sim.reset(q0 if q_start is None else q_start, v_start)
        self._after_reset()
        self.action_layer.reset(alpha0)
        q = self.sim.q
        self.action_layer.start(q, self.controller.model.compute(q, np.zeros_like(q)).mass_matrix)
        self.smoothness.reset()
        self.failures.fallback_run = 0
        self._episode += 1  # the task targets changed: cached task errors are stale
        self._refresh()
        obs = self._observation()
        info = {"task_errors": self._named_errors(), "alpha": self.alpha, "time": self.time}
        if self.conditions.conditions.active:
            info["conditions"] = draws
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action: Any):
        """Apply the action for ``control_substeps`` control ticks (see the module docstring)."""
        layer = self.action_layer
        data = self.sim.data
        clipped = layer.command(action, data.time)
        self._start_step()
        ticks = self.tick_log
        ticks.start_step()
        sim = self.sim
        record = StepRecord()
        failure = ""
        priorities = layer.priorities if layer.drives_controller else None
        checked_step = self.failures.checked_step
        delayed = self.conditions.delayed
        unsafe = None if layer.drives_controller else self.failures.unsafe  # no QP keeps the bounds
        for _ in range(self.control_substeps):
            alpha = priorities(data.time) if priorities is not None else None
            self._refresh()
            tau, failure = self._tick_torque(alpha, record)
            if failure:
                break
            applied = delayed(tau)
            failure = checked_step(applied)
            if failure:  # the tick's command still counts in the step's torque ratio
                record.tau_ratio = float(np.abs(tau * self._inverse_tau_max).max())
                break
            ticks.add(applied, *sim.joint_views(), tau)
            self._after_tick()
            if unsafe is not None and unsafe()[0]:
                break  # the step ends at the first unsafe tick (the outcome terminates it)
        if ticks.count:  # the largest |tau| / tau_max commanded in the step
            ratio = float(np.abs(ticks.commanded * self._inverse_tau_max).max())
            record.tau_ratio = max(record.tau_ratio, ratio)
        smoothness, meter = self.smoothness, self.limit_meter
        smoothness.add_step(ticks.tau, ticks.qacc)
        meter.add_step(ticks.tau, ticks.q, ticks.v)
        # Targets and measurements at the time of the state returned (the last tick set them for
        # its own start): observation, reward and info all describe the same instant.
        self._refresh()
        obs = self._observation()
        reward, terms, terminated, truncated, reason = self._outcome(failure)
        clipped_obs = bool(reason) and not self.observation_space.contains(obs.astype(np.float64))
        if clipped_obs:  # the last state of a failed episode may lie outside the space: say so
            obs = np.clip(obs, self.observation_space.low, self.observation_space.high)
        info = step_info(self, record, terms, clipped)
        self.last_timing = {"solve_time": record.solve_time, "controller_time": record.controller_time}
        if self.report_timing:
            info.update(self.last_timing)
        if reason:
            info["termination_reason"] = reason
            info["observation_clipped"] = clipped_obs
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), terminated, truncated, info

    def render(self):
        """``"rgb_array"``: an ``(height, width, 3)`` uint8 frame; ``"human"``: a viewer window.

        Frames show the task targets as markers (red: end effector, green: elbow) and the env's
        paths and safety zones; the markers are not part of the simulated model.
        """
        if self.render_mode == "rgb_array":
            return self.sim.render(self.width, self.height, markers=self._render_markers())
        if self.render_mode == "human":
            self.sim.show()
        return None

    def close(self) -> None:
        """Release the renderer and the viewer."""
        self.sim.close()

    # ------------------------------------------------------------------ the tick
    def _tick_torque(self, alpha: np.ndarray | None, record: StepRecord) -> tuple[np.ndarray | None, str]:
        """The torque of one control tick, or None and why the episode ends."""
        sim, layer = self.sim, self.action_layer
        time = sim.data.time
        q, v = self.conditions.measure(time, sim.q, sim.v)
        if alpha is None:  # a layer that commands torques itself: checked, never NaN into MuJoCo
            bias = self.controller.model.bias(q, v)  # the nominal model's, as the controller's
            tau = np.asarray(layer.torque(time, q, v, bias), dtype=float)
            if tau.shape != (sim.n,) or not np.all(np.isfinite(tau)):
                raise ValueError(
                    f"action layer {layer.name!r} must return {sim.n} finite torques, got {tau!r}"
                )
            return tau, ""
        moved = []
        if layer.moves_targets:  # the layer's offsets hold for this tick only
            for k, offset in layer.task_offsets(time).items():
                task = self.tasks[k]
                moved.append((task, task.target))
                task.target = task.target + offset
        try:
            return controlled_torque(
                self.controller, self.failures, q, v, alpha, self._contact(), record, self.strict
            )
        finally:
            for task, target in moved:
                task.target = target

    def _outcome(self, failure: str) -> tuple[float, dict[str, float], bool, bool, str]:
        """The step's reward, terms and end (:func:`~ghc_gym.envs.outcome.step_outcome`)."""
        return step_outcome(self, failure)

    # ------------------------------------------------------------------ reset options
    def _reset_hierarchy(
        self, options: dict[str, Any], default: str, known: tuple[str, ...] = ()
    ) -> np.ndarray:
        """The priorities at reset (:func:`~ghc_gym.envs.reset_options.reset_hierarchy`)."""
        return reset_hierarchy(options, default, self.task_names, self._deletable, known)

    def _check_hierarchy(self, name: str, value: Any) -> np.ndarray:
        """A hierarchy an episode may start from (:func:`~ghc_gym.envs.reset_options.check_hierarchy`)."""
        return check_hierarchy(name, value, self.task_names, self._deletable)

    # ------------------------------------------------------------------ observation and errors
    def _base_entries(self) -> list[ObsEntry]:
        """Every observation entry, in order (see the class docstring)."""
        return [
            *state_entries(self.robot.n_joints, self.tasks),
            *self.action_layer.observation_entries(),
            *self._observation_entries(),
            ObsEntry("time", 1, 0.0, OBS_TIME_BOUND, "time since the reset", "s"),
        ]

    def _observation(self) -> np.ndarray:
        key = (self._episode, self.sim.data.time)
        q, v = self.conditions.measure(key[1], self.sim.q, self.sim.v)
        errors = self._measured_errors.at(key, q, v) if self.conditions.noisy else self._task_errors()
        return np.concatenate(
            [
                q,
                v,
                *errors,
                *self.action_layer.observation_values(),
                *self._observation_values(),
                [self.sim.time],
            ]
        )

    def _task_errors(self) -> list[np.ndarray]:
        """Error vector of each task at the current state (computed once per state)."""
        return self._errors.at((self._episode, self.sim.data.time), self.sim.q, self.sim.v)

    def _named_errors(self) -> dict[str, float]:
        return {
            t.name: math.sqrt(float(e.dot(e))) for t, e in zip(self.tasks, self._task_errors(), strict=True)
        }

    def _refresh(self) -> None:
        """Run :meth:`_before_tick` once per simulated state.

        The end of a step and the first tick of the next see the same state; measurements that
        count (the force task's release hysteresis) must see it once.
        """
        key = (self._episode, self.sim.data.time)
        if key != self._refreshed_key:
            self._refreshed_key = key
            self._before_tick()
