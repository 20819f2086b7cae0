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
    Controller,
    QPSolveError,
    Task,
    make_controller,
    parse_hierarchy,
    validate_alpha,
)
from ghc_gym.controller.priorities import transition_alpha
from ghc_gym.envs.actions import PriorityParametrization
from ghc_gym.envs.simulation import SceneBuilder, Simulation
from ghc_gym.robots import ROBOTS, get_preset, get_robot

__all__ = ["ACTION_MODES", "GHCEnv"]

ACTION_MODES = ("alpha", "alpha_rate")

#: Joint damping of the safe torque applied when a QP fails, as a multiple of diag(M) [1/s].
SAFE_DAMPING = 10.0
#: An episode terminates when a joint exceeds its position limit by this much [rad] ...
UNSAFE_POSITION_MARGIN = 0.05
#: ... or its velocity bound by this factor.
UNSAFE_VELOCITY_FACTOR = 2.0
#: Bound of unbounded observation entries (errors [m, rad], targets [m], forces [N]).
OBS_BOUND = 1e3
#: Upper bound of the observation's last entry, the time since the reset [s].
OBS_TIME_BOUND = 1e6


class GHCEnv(gym.Env, EzPickle):
    """Base class of the ghc_gym environments (see the subclasses for tasks and rewards).

    Keyword Args:
        robot: ``"kuka_lwr4"`` (default) or ``"kuka_iiwa14"``.
        preset: ``"paper"`` (gravity off, 1.2 rad/s, 1.5 N m) or ``"real"`` (gravity, datasheet).
        controller: ``"ghc"``, ``"hqp"`` or ``"weighted"``. The baselines take the same action:
            HQP rounds the priorities to a strict order at 0.5 (non-strict values and partial
            deletion are lost); the weighted QP turns them into task weights.
        solver: qpsolvers backend name.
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
        width: frame width [px] for ``"rgb_array"``.
        height: frame height [px].
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}

    def __init__(
        self,
        *,
        robot: str = "kuka_lwr4",
        preset: str = "paper",
        controller: str = "ghc",
        solver: str = "piqp",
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
        **kwargs: Any,
    ) -> None:
        if kwargs:  # subclasses pass their own keyword arguments on; anything left is unknown
            raise TypeError(f"{type(self).__name__} got unknown keyword arguments: {sorted(kwargs)}")
        if robot not in ROBOTS:
            raise ValueError(f"robot must be one of {sorted(ROBOTS)}, got {robot!r}")
        get_preset(preset)  # validates
        if not isinstance(control_substeps, (int, np.integer)) or control_substeps < 1:
            raise ValueError(f"control_substeps must be a positive integer, got {control_substeps!r}")
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {action_mode!r}")
        if not np.isfinite(transition_time) or transition_time < 0:
            raise ValueError(f"transition_time must be >= 0 [s], got {transition_time!r}")
        if not np.isfinite(max_rate) or max_rate <= 0:
            raise ValueError(f"max_rate must be positive [1/s], got {max_rate!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}")
        self.robot = get_robot(robot)
        self.preset = preset
        self.control_substeps = int(control_substeps)
        self.action_mode = action_mode
        self.transition_time = float(transition_time)
        self.max_rate = float(max_rate)
        self.render_mode = render_mode
        self.report_timing = bool(report_timing)
        self.last_timing: dict[str, float] = {"solve_time": 0.0, "controller_time": 0.0}
        self.width, self.height = int(width), int(height)

        self.sim = Simulation(self.robot, preset, scene=self._scene_builder(), timestep=timestep)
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
            **(controller_options or {}),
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
        hierarchy = options.pop("hierarchy", default)
        if options:
            raise ValueError(
                f"unknown reset options {sorted(options)}; known: {', '.join((*known, 'hierarchy'))}"
            )
        return parse_hierarchy(hierarchy, len(self.tasks))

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
        """Reset the episode (see :class:`gymnasium.Env`). ``options`` are env-specific."""
        super().reset(seed=seed)
        options = dict(options or {})
        self.controller.reset()
        q0, alpha0 = self._reset_episode(self.np_random, options)
        self.sim.reset(q0)
        self._alpha = validate_alpha(alpha0, len(self.tasks))
        self._alpha_from = self._alpha.copy()
        self._alpha_to = self._alpha.copy()
        self._transition_start = 0.0
        self._params = self._params_of(self._alpha)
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
                slack_max = max(slack_max, float(d.slack.max()))
            except QPSolveError as exc:
                tau = self._safe_torque()
                fallback_ticks += 1
                status = f"failed: {exc}"
            tau_ratio = max(tau_ratio, float(np.max(np.abs(tau) / self.sim.limits.tau_max)))
            self.sim.step(tau)
            self._after_tick()
        # Targets and measurements at the time of the state returned (the last tick set them for
        # its own start): observation, reward and info all describe the same instant.
        self._refresh()
        obs = self._observation()
        reward, terms = self._reward()
        terminated, reason = self._unsafe()
        if not terminated:
            terminated, reason = self._terminate()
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
        return obs, float(reward), terminated, False, info

    def render(self):
        """``"rgb_array"``: an ``(height, width, 3)`` uint8 frame; ``"human"``: a viewer window."""
        if self.render_mode == "rgb_array":
            return self.sim.render(self.width, self.height)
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
    def _params_of(self, alpha: np.ndarray) -> np.ndarray:
        """Parameters of ``alpha`` (``"alpha_rate"`` mode integrates them; it needs them exact)."""
        if self.action_mode == "alpha_rate":
            return self.parametrization.encode(alpha)
        return np.zeros(self.parametrization.size)

    def _command_alpha(self, target: np.ndarray) -> None:
        """Start an eq. 15 transition to ``target`` unless it is already the target."""
        if float(np.abs(target - self._alpha_to).max()) <= 1e-9:  # cheaper than np.allclose per tick
            return
        self._alpha_from = self._alpha.copy()
        self._alpha_to = target
        self._transition_start = self.sim.time

    def _advance_alpha(self, rate: np.ndarray | None) -> None:
        if rate is not None:
            self._params = np.clip(self._params + rate * self.sim.dt, 0.0, 1.0)
            self._alpha = self.parametrization.decode(self._params)
            return
        t1 = self._transition_start
        self._alpha = transition_alpha(
            self._alpha_from, self._alpha_to, self.sim.time, t1, t1 + self.transition_time
        )

    def _safe_torque(self) -> np.ndarray:
        """Gravity and Coriolis compensation with joint damping, saturated (QP failure fallback)."""
        diag_m = np.diag(self.controller.model.compute(self.sim.q, self.sim.v).mass_matrix)
        tau = self.sim.bias - SAFE_DAMPING * diag_m * self.sim.v
        tau = np.nan_to_num(tau, nan=0.0, posinf=0.0, neginf=0.0)
        return np.clip(tau, -self.sim.limits.tau_max, self.sim.limits.tau_max)

    def _unsafe(self) -> tuple[bool, str]:
        q, v = self.sim.q, self.sim.v
        lim = self.sim.limits
        # One reduction per check (this runs every tick); numpy's max propagates NaN.
        over_q = max(float((q - lim.q_max).max()), float((lim.q_min - q).max()))
        over_v = float((np.abs(v) - UNSAFE_VELOCITY_FACTOR * lim.v_max).max())
        if not (np.isfinite(over_q) and np.isfinite(over_v)):
            return True, "non-finite state"
        if over_q > UNSAFE_POSITION_MARGIN:
            return True, "joint position limit exceeded"
        if over_v > 0.0:
            return True, "joint velocity far beyond its bound"
        return False, ""

    def _refresh(self) -> None:
        """Run :meth:`_before_tick` once per simulated state.

        The end of a step and the first tick of the next see the same state; measurements that
        count (the force task's release hysteresis) must see it once.
        """
        key = (self._episode, self.sim.data.time)
        if key != self._refreshed_key:
            self._refreshed_key = key
            self._before_tick()

    def _task_errors(self) -> list[np.ndarray]:
        """Error vector of each task at the current state (computed once per state).

        The observation, the reward and ``info`` all need them after a step: the dynamics are
        evaluated once, and again only after the simulation has moved (or been reset).
        """
        key = (self._episode, self.sim.data.time)
        if self._errors_key != key:
            state = self.controller.model.compute(self.sim.q, self.sim.v)
            # dt = 0: integrating tasks (force) do not advance their integrators here.
            self._errors = [t.terms(state, 0.0).error for t in self.tasks]
            self._errors_key = key
        return self._errors

    def _named_errors(self) -> dict[str, float]:
        return {
            t.name: float(np.linalg.norm(e)) for t, e in zip(self.tasks, self._task_errors(), strict=True)
        }

    def _observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Generous finite bounds for the observation.

        Joints +-2 pi rad, velocities +-100 rad/s, errors and env-specific entries +-OBS_BOUND,
        priorities [0, 1], time [0, OBS_TIME_BOUND].
        """
        n = self.robot.n_joints
        nt = len(self.tasks)
        extra_low, extra_high = self._extra_observation_bounds()
        low = np.concatenate(
            [
                np.full(n, -2 * np.pi),
                np.full(n, -100.0),
                np.full(sum(t.dim for t in self.tasks), -OBS_BOUND),
                np.zeros(nt * nt),
                extra_low,
                [0.0],
            ]
        )
        high = np.concatenate(
            [
                np.full(n, 2 * np.pi),
                np.full(n, 100.0),
                np.full(sum(t.dim for t in self.tasks), OBS_BOUND),
                np.ones(nt * nt),
                extra_high,
                [OBS_TIME_BOUND],
            ]
        )
        return low, high

    def _extra_observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of :meth:`_extra_observation` (default: +-OBS_BOUND)."""
        size = self._extra_observation().size
        return np.full(size, -OBS_BOUND), np.full(size, OBS_BOUND)

    def _observation(self) -> np.ndarray:
        return np.concatenate(
            [
                self.sim.q,
                self.sim.v,
                *self._task_errors(),
                self._alpha.ravel(),
                self._extra_observation(),
                [self.sim.time],
            ]
        )
