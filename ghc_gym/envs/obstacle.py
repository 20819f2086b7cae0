"""``ghc_gym/KukaObstacle-v1``: a moving obstacle crosses the end effector's path."""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np

from ghc_gym.controller import FramePositionTask, PostureTask, Task
from ghc_gym.controller.contact_tasks import DistanceTask
from ghc_gym.envs.base import HIERARCHY_CHOICES, GHCEnv
from ghc_gym.envs.observation import OBS_BOUND, ObsEntry
from ghc_gym.envs.simulation import Marker
from ghc_gym.envs.validation import check_choice, check_real, check_string, check_weights

__all__ = ["KukaObstacleEnv"]

OBSTACLE_RADIUS = 0.08
TOOL_RADIUS = 0.01
#: Largest sweep amplitude [m] and safe distance [m] (the arm reaches about 1.2 m).
MAX_AMPLITUDE = 2.0
MAX_SAFE_DISTANCE = 1.0
#: Fewest control ticks per sweep period.
MIN_TICKS_PER_PERIOD = 100


class KukaObstacleEnv(GHCEnv):
    """Reach and hold a target while a sphere sweeps back and forth through it.

    **Scene.** A sphere of radius 0.08 m (a mocap body, visual only) moves as
    ``c + amplitude * sin(2 pi t / period + phase) * axis`` through the end-effector target ``c``;
    ``axis`` is a random horizontal direction and ``phase`` random per episode
    (``obstacle="fixed"``: along y, phase 0).

    **Tasks.** 1 ``avoid``: keep the end effector at least ``safe_distance`` (0.15 m) from the
    sphere's centre (:class:`~ghc_gym.controller.contact_tasks.DistanceTask`, kp = 100, kd = 20);
    2 ``ee``: end-effector position; 3 ``posture``. ``avoid`` and ``ee`` can be deleted.

    **Reward.** ``-(w_ee e_ee / 0.1 m + w_posture e_posture / 1 rad) - collision_penalty * [hit]``,
    ``hit`` when the tool tip is inside the sphere (distance below 0.09 m) at any tick of the step;
    weights (1, 0.05), penalty 50 per step. Terms in ``info["reward_terms"]``;
    ``info["collision"]`` flags a hit and ``info["obstacle_distance"]`` is the distance [m].

    **A good schedule.** Far from the obstacle, the avoidance task should be deleted or below the
    end-effector task: ranked on top it still damps motion along the line to the obstacle and the
    end effector cannot settle. When the sphere comes near (within ~0.25 m), raise avoidance to the
    top (``1>2>3``) and let the end effector yield; lower it again once it has passed (``2>3`` or
    ``2>1>3``). No fixed strict order does both. :meth:`scripted_hierarchy` implements this rule.

    **Observation** (:attr:`observation_layout`, 45 values on the default robot):

    =====  =====================  ================================  =====
    index  name                   entry                             unit
    =====  =====================  ================================  =====
    0-6    ``q``                  joint positions                   rad
    7-13   ``v``                  joint velocities                  rad/s
    14     ``error_avoid``        error of ``avoid``                m
    15-17  ``error_ee``           error of ``ee``                   m
    18-24  ``error_posture``      error of ``posture``              rad
    25-33  ``alpha``              priority matrix alpha, row-major
    34-36  ``ee_target``          end-effector target               m
    37-39  ``obstacle_position``  obstacle centre                   m
    40-42  ``obstacle_velocity``  obstacle velocity                 m/s
    43     ``obstacle_distance``  tool tip to obstacle centre       m
    44     ``time``               time since the reset              s
    =====  =====================  ================================  =====

    **Action** (``action="priorities"``, pairwise; ``"full"`` has 8 entries, and
    :mod:`~ghc_gym.envs.action_layers` lists the other layers): ``(a + 1) / 2`` is the parameter.

    =====  ====================  =======
    index  entry                 range
    =====  ====================  =======
    0      alpha[avoid,ee]       [-1, 1]
    1      alpha[avoid,posture]  [-1, 1]
    2      alpha[ee,posture]     [-1, 1]
    3      active[avoid]         [-1, 1]
    4      active[ee]            [-1, 1]
    =====  ====================  =======

    **Episode end.** Truncated after 1000 steps (20 s; ``-v2``: 200 steps of 0.1 s); unsafe joint
    states terminate, failures truncate early; an early end pays ``failure_penalty`` = -(10
    sum(reward_weights) + collision_penalty) x the episode's step limit (:attr:`episode_limit`;
    -60500 with the defaults).

    **Arguments.** Those of :class:`~ghc_gym.envs.base.GHCEnv`, plus ``obstacle`` ("random" or
    "fixed"), ``amplitude`` [m], ``period`` [s], ``safe_distance`` [m], ``collision_penalty``,
    ``reward_weights`` and ``initial_hierarchy``. ``amplitude`` in (0, 2] m, ``period`` at least
    100 control ticks, ``safe_distance`` in (0.09, 1] m (above the sphere's plus the tool's
    radius), ``collision_penalty`` >= 0, ``reward_weights`` non-negative, not all 0.

    **Version history.** ``-v2`` (current): the learning set-up of every ``-v2`` id
    (:class:`~ghc_gym.envs.base.GHCEnv`, **Versions**); 200 steps (20 s, as before). ``-v1``: the
    class defaults. ``-v0``: first release (see **Versions**).
    """

    default_episode_steps = 1000
    hierarchy_choices = HIERARCHY_CHOICES

    def __init__(
        self,
        *,
        obstacle: str = "random",
        amplitude: float = 0.45,
        period: float = 6.0,
        safe_distance: float = 0.15,
        collision_penalty: float = 50.0,
        reward_weights: tuple[float, float] = (1.0, 0.05),
        initial_hierarchy: str = "2>1>3",
        **kwargs: Any,
    ) -> None:
        self.obstacle_mode = check_choice("obstacle", obstacle, ("random", "fixed"))
        self.amplitude = check_real(
            "amplitude", amplitude, low=0.0, low_open=True, high=MAX_AMPLITUDE, unit="m"
        )
        self.period = check_real("period", period, low=0.0, low_open=True, unit="s")
        self.safe_distance = check_real(
            "safe_distance",
            safe_distance,
            low=OBSTACLE_RADIUS + TOOL_RADIUS,
            low_open=True,
            high=MAX_SAFE_DISTANCE,
            unit="m (more than the sphere's and the tool's radii: less lets the tool in)",
        )
        self.collision_penalty = check_real("collision_penalty", collision_penalty, low=0.0)
        self.reward_weights = check_weights("reward_weights", reward_weights, 2)
        check_string("initial_hierarchy", initial_hierarchy, "a hierarchy string such as '2>1>3'")
        self.initial_hierarchy = initial_hierarchy
        self._center = np.array([0.45, 0.0, 0.55])
        self._axis = np.array([0.0, 1.0, 0.0])
        self._phase = 0.0
        self._collisions = 0  # control ticks of the current step with the tool inside the sphere
        self._draw = 0  # counts the obstacle motions drawn or restored (keys the motion cache)
        self._motion: tuple | None = None
        super().__init__(**kwargs)
        self._mocap = self.sim.model.body("obstacle").mocapid[0]
        self._check_hierarchy("initial_hierarchy", initial_hierarchy)
        if self.period < MIN_TICKS_PER_PERIOD * self.sim.dt:
            raise ValueError(
                f"period must span at least {MIN_TICKS_PER_PERIOD} control ticks "
                f"({MIN_TICKS_PER_PERIOD * self.sim.dt:g} s at timestep {self.sim.dt:g} s), got {period!r}"
            )

    def _worst_step_reward(self) -> float:
        return -10.0 * float(self.reward_weights.sum()) - self.collision_penalty

    def _extra_state(self) -> dict[str, Any]:
        return {
            "center": self._center,
            "axis": self._axis,
            "phase": self._phase,
            "collisions": self._collisions,
        }

    def _set_extra_state(self, state: dict[str, Any]) -> None:
        self._center = np.array(state["center"], dtype=float)
        self._axis = np.array(state["axis"], dtype=float)
        self._phase = float(state["phase"])
        self._collisions = int(state["collisions"])
        self._draw += 1

    def _scene_builder(self):
        def build(spec: mujoco.MjSpec) -> None:
            body = spec.worldbody.add_body(name="obstacle", pos=[0.45, 0.0, 0.55], mocap=True)
            body.add_geom(
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[OBSTACLE_RADIUS, 0.0, 0.0],
                rgba=[0.15, 0.35, 0.9, 0.6],
                contype=0,
                conaffinity=0,
            )

        return build

    def _make_tasks(self) -> list[Task]:
        spec = self.robot
        self._avoid_task = DistanceTask("avoid", spec.ee_site, self.safe_distance)
        self._ee_task = FramePositionTask("ee", spec.ee_site, self._center)
        self._posture_task = PostureTask("posture", spec.home)
        return [self._avoid_task, self._ee_task, self._posture_task]

    def obstacle_state(self, t: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Obstacle centre [m] and velocity [m/s] at time ``t`` (now by default)."""
        t = self.time if t is None else t
        w = 2 * np.pi / self.period
        s = w * t + self._phase
        return self._center + self.amplitude * math.sin(s) * self._axis, self.amplitude * w * math.cos(
            s
        ) * self._axis

    def _obstacle_now(self) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`obstacle_state` now, computed once per simulated instant (not to be modified)."""
        key = (self.sim.data.time, self._draw)
        if self._motion is None or self._motion[0] != key:
            self._motion = (key, *self.obstacle_state(key[0]))
        return self._motion[1], self._motion[2]

    def scripted_hierarchy(self, observation: np.ndarray | None = None, near: float = 0.25) -> str:
        """The rule of a good schedule: avoidance on top when the obstacle is within ``near`` [m].

        Args:
            observation: an observation of this env (unnormalized); its distance entry is used.
                None reads the simulator (the current state).
            near: distance [m] from the tool to the obstacle's centre below which avoidance leads.
        """
        if observation is None:
            d = self._distance()
        else:
            d = float(self.observation_layout.read(observation, "obstacle_distance")[0])
        return "1>2>3" if d < near else "2>3"

    def _reset_episode(self, rng: np.random.Generator, options: dict[str, Any]):
        alpha0 = self._reset_hierarchy(options, self.initial_hierarchy)
        self._draw += 1
        if self.obstacle_mode == "random":
            self._center = rng.uniform([0.35, -0.2, 0.45], [0.55, 0.2, 0.65])
            angle = rng.uniform(0, np.pi)
            self._axis = np.array([np.cos(angle), np.sin(angle), 0.0])
            self._phase = rng.uniform(0, 2 * np.pi)
        else:
            self._center = np.array([0.45, 0.0, 0.55])
            self._axis = np.array([0.0, 1.0, 0.0])
            self._phase = 0.0
        self._ee_task.set_target(self._center)
        self._collisions = 0
        q0 = self.robot.home + rng.uniform(-0.05, 0.05, self.robot.n_joints)
        return q0, alpha0

    def _before_tick(self) -> None:
        p, v = self._obstacle_now()
        self.sim.data.mocap_pos[self._mocap] = p
        # In place into the task's own arrays (set_obstacle's copies and checks cost ~3 us per tick):
        # finite by construction, as the time and the drawn motion are.
        task = self._avoid_task
        task.obstacle[:] = p
        task.obstacle_velocity[:] = v

    def _distance(self) -> float:
        d = self.sim.site_position(self.robot.ee_site) - self._obstacle_now()[0]
        return math.sqrt(float(d.dot(d)))

    def _start_step(self) -> None:
        self._collisions = 0

    def _after_tick(self) -> None:
        self._collisions += self._distance() < OBSTACLE_RADIUS + TOOL_RADIUS

    def _extra_info(self) -> dict[str, Any]:
        return {"collision": self._collisions > 0, "obstacle_distance": self._distance()}

    def _render_markers(self) -> list[Marker]:
        p, _ = self.obstacle_state()
        return [
            Marker(self._ee_task.target, 0.025, (0.9, 0.1, 0.1, 1.0)),
            Marker(p, self.safe_distance, (0.95, 0.6, 0.1, 0.18)),  # the avoidance task's safe distance
        ]

    def _observation_entries(self) -> list[ObsEntry]:
        return [
            ObsEntry("ee_target", 3, -OBS_BOUND, OBS_BOUND, "end-effector target", "m"),
            ObsEntry("obstacle_position", 3, -OBS_BOUND, OBS_BOUND, "obstacle centre", "m"),
            ObsEntry("obstacle_velocity", 3, -OBS_BOUND, OBS_BOUND, "obstacle velocity", "m/s"),
            ObsEntry("obstacle_distance", 1, -OBS_BOUND, OBS_BOUND, "tool tip to obstacle centre", "m"),
        ]

    def _observation_values(self) -> list[np.ndarray]:
        p, v = self.obstacle_state()
        return [self._ee_task.target, p, v, np.array([self._distance()])]

    def _reward(self) -> tuple[float, dict[str, float]]:
        errors = self._task_errors()
        w = self.reward_weights
        hit = self._collisions > 0
        terms = {
            "error_ee": -w[0] * min(float(np.linalg.norm(errors[1])) / 0.1, 10.0),
            "error_posture": -w[1] * min(float(np.linalg.norm(errors[2])), 10.0),
            "collision": -self.collision_penalty * float(hit),
        }
        return sum(terms.values()), terms
