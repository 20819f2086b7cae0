"""``ghc_gym/KukaCrossing-v1``: two obstacles on independent paths cross the end effector's target."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from ghc_gym.controller import FramePositionTask, PostureTask, Task
from ghc_gym.controller.contact_tasks import DistanceTask
from ghc_gym.envs.base import GHCEnv
from ghc_gym.envs.observation import OBS_BOUND, ObsEntry
from ghc_gym.envs.simulation import Marker
from ghc_gym.envs.validation import check_real, check_string, check_weights

__all__ = ["CROSSING_HIERARCHIES", "OBSTACLE_NAMES", "KukaCrossingEnv", "Sweep"]

#: The two obstacles, in task order (``avoid_a`` is task 1, ``avoid_b`` task 2).
OBSTACLE_NAMES = ("a", "b")
OBSTACLE_RADIUS = 0.07
#: Clearance [m] up to which the observation reports the arm's distance to each sphere.
MAX_CLEARANCE = 0.5
MIN_TICKS_PER_PERIOD = 100
#: The hierarchy layer's choices on ``KukaCrossing-v1``: the 24 strict orders, then the
#: end effector alone above the posture and each avoidance alone above them (the rule's
#: hierarchies with deletions).
CROSSING_HIERARCHIES = (
    *(">".join(map(str, p)) for p in itertools.permutations((1, 2, 3, 4))),
    "3>4",
    "1>3>4",
    "2>3>4",
)
#: Where the target is drawn [m] (the obstacle env's box).
TARGET_LOW, TARGET_HIGH = (0.35, -0.2, 0.45), (0.55, 0.2, 0.65)


@dataclass
class Sweep:
    """One obstacle's path: ``centre + amplitude sin(2 pi t / period + phase) axis``.

    Attributes:
        centre: ``(3,)`` middle of the path [m].
        axis: ``(3,)`` unit direction.
        amplitude: [m].
        period: [s].
        phase: [rad].
    """

    centre: np.ndarray
    axis: np.ndarray
    amplitude: float
    period: float
    phase: float

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position [m] and velocity [m/s] at time ``t``."""
        w = 2.0 * math.pi / self.period
        s = w * t + self.phase
        return (
            self.centre + (self.amplitude * math.sin(s)) * self.axis,
            (self.amplitude * w * math.cos(s)) * self.axis,
        )

    def state(self) -> dict[str, Any]:
        """The sweep as plain values (for ``get_state``)."""
        return {
            "centre": self.centre.copy(),
            "axis": self.axis.copy(),
            "amplitude": self.amplitude,
            "period": self.period,
            "phase": self.phase,
        }

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> Sweep:
        """The inverse of :meth:`state`."""
        return cls(
            np.array(state["centre"], dtype=float),
            np.array(state["axis"], dtype=float),
            float(state["amplitude"]),
            float(state["period"]),
            float(state["phase"]),
        )


class KukaCrossingEnv(GHCEnv):
    """Reach and hold a target while two spheres on independent paths sweep through it.

    **Scene.** Two spheres of radius 0.07 m (mocap bodies) move back and forth along straight
    paths through points near the end-effector target ``c``, each across the arm's vertical
    plane (base to target) within 30 degrees of its normal: sphere ``a`` horizontally through
    ``c``, amplitude 0.4 m, period drawn in ``periods[0]``; sphere ``b`` through a point within
    5 cm of ``c`` on a path climbing or falling at 20-50 degrees, amplitude 0.35 m, period drawn
    in ``periods[1]``; both phases random. They meet the arm at different times and sometimes
    together, from directions that change every episode.

    **Tasks.** 1 ``avoid_a`` and 2 ``avoid_b``: keep the end effector at least
    ``safe_distance`` (0.2 m) from each sphere's centre
    (:class:`~ghc_gym.controller.contact_tasks.DistanceTask`, kp = 100, kd = 20); 3 ``ee``:
    end-effector position; 4 ``posture``. All but ``posture`` can be deleted: 24 strict orders,
    and the deletions.

    **Collisions count against every link**: a step pays ``collision_penalty`` for each sphere
    that touches any of the arm's geoms (links 1-7 and the tool, MuJoCo's
    ``mj_geomDistance``) at any tick of the step; ``info["collisions"]`` has the spheres hit.

    **Reward.** ``-(w_ee e_ee / 0.1 m + w_posture e_posture / 1 rad) - collision_penalty *
    (spheres hit)`` plus the torque-rate term (:mod:`~ghc_gym.envs.smoothness`), weights
    (1, 0.05), penalty 10 per sphere and step. Terms in ``info["reward_terms"]``.

    **A good schedule.** No fixed order is good: an avoidance task on top damps the end
    effector even when its sphere is far, the end effector on top is hit by both. The right
    order depends on which sphere is near and where both are going. :meth:`scripted_hierarchy`
    is a threshold rule: the nearer sphere's avoidance on top within ``near`` [m] (tool tip to
    centre), the other next if it is within ``near`` too, the far ones deleted.

    **Observation** (:attr:`observation_layout`, 62 values on the default robot):

    =====  =================  =======================================  =====
    index  name               entry                                    unit
    =====  =================  =======================================  =====
    0-6    ``q``              joint positions                          rad
    7-13   ``v``              joint velocities                         rad/s
    14     ``error_avoid_a``  error of ``avoid_a``                     m
    15     ``error_avoid_b``  error of ``avoid_b``                     m
    16-18  ``error_ee``       error of ``ee``                          m
    19-25  ``error_posture``  error of ``posture``                     rad
    26-41  ``alpha``          priority matrix alpha, row-major
    42-44  ``ee_target``      end-effector target                      m
    45-47  ``position_a``     sphere a's centre                        m
    48-50  ``velocity_a``     sphere a's velocity                      m/s
    51     ``distance_a``     tool tip to sphere a's centre            m
    52     ``clearance_a``    arm to sphere a's surface (at most 0.5)  m
    53-55  ``position_b``     sphere b's centre                        m
    56-58  ``velocity_b``     sphere b's velocity                      m/s
    59     ``distance_b``     tool tip to sphere b's centre            m
    60     ``clearance_b``    arm to sphere b's surface (at most 0.5)  m
    61     ``time``           time since the reset                     s
    =====  =================  =======================================  =====

    **Action** (``action="priorities"``, pairwise; ``"full"`` has 15 entries, and
    :mod:`~ghc_gym.envs.action_layers` lists the other layers): ``(a + 1) / 2`` is the parameter.

    =====  ======================  =======
    index  entry                   range
    =====  ======================  =======
    0      alpha[avoid_a,avoid_b]  [-1, 1]
    1      alpha[avoid_a,ee]       [-1, 1]
    2      alpha[avoid_a,posture]  [-1, 1]
    3      alpha[avoid_b,ee]       [-1, 1]
    4      alpha[avoid_b,posture]  [-1, 1]
    5      alpha[ee,posture]       [-1, 1]
    6      active[avoid_a]         [-1, 1]
    7      active[avoid_b]         [-1, 1]
    8      active[ee]              [-1, 1]
    =====  ======================  =======

    **Episode end.** Truncated after 1000 steps of 20 ms (20 s; ``KukaCrossing-v1`` registers the
    learning set-up, 200 steps of 0.1 s); unsafe joint states terminate, failures truncate
    early; an early end pays ``failure_penalty`` = the lowest reward of a step x the episode's
    step limit (:attr:`episode_limit`).

    **Arguments.** Those of :class:`~ghc_gym.envs.base.GHCEnv`, plus ``periods`` (the ranges
    [s] the two periods are drawn from), ``safe_distance`` [m], ``collision_penalty``,
    ``reward_weights`` and ``initial_hierarchy``. Each period at least 100 control ticks,
    ``safe_distance`` in (0.08, 1] m, ``collision_penalty`` >= 0, ``reward_weights``
    non-negative, not all 0.

    **Version history.** ``-v1`` (current): first release, registered with the learning set-up of
    the ``-v2`` ids (:data:`~ghc_gym.envs.registration.LEARNING_SETUP`: 250 Hz control, a decision
    every 0.1 s, the reward's ``torque_rate`` term, rewards per 0.1 s of simulated time) and
    ``action="hierarchies"`` over :data:`CROSSING_HIERARCHIES` (the 24 strict orders, ``3>4``,
    ``1>3>4``, ``2>3>4``) with an eq. 15 transition of 0.1 s; 200 steps (20 s).
    """

    default_episode_steps = 1000
    hierarchy_choices = CROSSING_HIERARCHIES

    def __init__(
        self,
        *,
        periods: tuple[tuple[float, float], tuple[float, float]] = ((5.0, 7.0), (3.5, 5.5)),
        safe_distance: float = 0.2,
        collision_penalty: float = 10.0,
        reward_weights: tuple[float, float] = (1.0, 0.05),
        initial_hierarchy: str = "3>1>2>4",
        **kwargs: Any,
    ) -> None:
        ranges = []
        for k, name in enumerate(OBSTACLE_NAMES):
            try:
                low, high = periods[k]
            except (TypeError, ValueError, IndexError):
                raise TypeError(f"periods must be two (low, high) ranges [s], got {periods!r}") from None
            low = check_real(f"periods[{k}] low (sphere {name})", low, low=0.0, low_open=True, unit="s")
            high = check_real(f"periods[{k}] high (sphere {name})", high, low=low, unit="s")
            ranges.append((low, high))
        if len(periods) != 2:
            raise TypeError(f"periods must be two (low, high) ranges [s], got {periods!r}")
        self.periods = tuple(ranges)
        self.safe_distance = check_real(
            "safe_distance",
            safe_distance,
            low=OBSTACLE_RADIUS + 0.01,
            low_open=True,
            high=1.0,
            unit="m (more than the sphere's and the tool's radii)",
        )
        self.collision_penalty = check_real("collision_penalty", collision_penalty, low=0.0)
        self.reward_weights = check_weights("reward_weights", reward_weights, 2)
        check_string("initial_hierarchy", initial_hierarchy, "a hierarchy string such as '3>1>2>4'")
        self.initial_hierarchy = initial_hierarchy
        self._target = np.array([0.45, 0.0, 0.55])
        self._sweeps = [
            Sweep(self._target.copy(), np.array([0.0, 1.0, 0.0]), 0.4, 6.0, 0.0),
            Sweep(self._target.copy(), np.array([1.0, 0.0, 0.0]), 0.35, 4.5, 0.0),
        ]
        self._hits = np.zeros(2, dtype=bool)  # spheres that touched the arm during the current step
        self._draw = 0
        self._motion: tuple | None = None
        super().__init__(**kwargs)
        model = self.sim.model
        self._mocap = [model.body(f"obstacle_{n}").mocapid[0] for n in OBSTACLE_NAMES]
        self._sphere_geoms = [model.geom(f"obstacle_{n}").id for n in OBSTACLE_NAMES]
        arm_bodies = {model.body(f"link{j + 1}").id for j in range(self.robot.n_joints)}
        self._arm_geoms = np.array([g for g in range(model.ngeom) if model.geom_bodyid[g] in arm_bodies])
        self._arm_reach = model.geom_rbound[self._arm_geoms] + OBSTACLE_RADIUS
        self._check_hierarchy("initial_hierarchy", initial_hierarchy)
        shortest = min(low for low, _ in self.periods)
        if shortest < MIN_TICKS_PER_PERIOD * self.sim.dt:
            raise ValueError(
                f"periods must span at least {MIN_TICKS_PER_PERIOD} control ticks "
                f"({MIN_TICKS_PER_PERIOD * self.sim.dt:g} s at timestep {self.sim.dt:g} s), got {periods!r}"
            )

    # ------------------------------------------------------------------ scene and tasks
    def _scene_builder(self):
        colours = ([0.15, 0.35, 0.9, 0.6], [0.85, 0.25, 0.6, 0.6])

        def build(spec: mujoco.MjSpec) -> None:
            for name, rgba in zip(OBSTACLE_NAMES, colours, strict=True):
                body = spec.worldbody.add_body(name=f"obstacle_{name}", pos=[0.45, 0.0, 2.0], mocap=True)
                body.add_geom(
                    name=f"obstacle_{name}",
                    type=mujoco.mjtGeom.mjGEOM_SPHERE,
                    size=[OBSTACLE_RADIUS, 0.0, 0.0],
                    rgba=rgba,
                    contype=0,
                    conaffinity=0,
                )

        return build

    def _make_tasks(self) -> list[Task]:
        spec = self.robot
        self._avoid_tasks = [
            DistanceTask(f"avoid_{n}", spec.ee_site, self.safe_distance) for n in OBSTACLE_NAMES
        ]
        self._ee_task = FramePositionTask("ee", spec.ee_site, self._target)
        self._posture_task = PostureTask("posture", spec.home)
        return [*self._avoid_tasks, self._ee_task, self._posture_task]

    def _worst_step_reward(self) -> float:
        return -10.0 * float(self.reward_weights.sum()) - len(OBSTACLE_NAMES) * self.collision_penalty

    def _extra_state(self) -> dict[str, Any]:
        return {
            "target": self._target.copy(),
            "sweeps": [s.state() for s in self._sweeps],
            "hits": self._hits.copy(),
        }

    def _set_extra_state(self, state: dict[str, Any]) -> None:
        self._target = np.array(state["target"], dtype=float)
        self._sweeps = [Sweep.from_state(s) for s in state["sweeps"]]
        self._hits = np.array(state["hits"], dtype=bool)
        self._draw += 1

    # ------------------------------------------------------------------ motion
    def obstacle_states(self, t: float | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
        """Centre [m] and velocity [m/s] of each sphere at time ``t`` (now by default)."""
        t = self.time if t is None else t
        return [s.at(t) for s in self._sweeps]

    def _obstacles_now(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """:meth:`obstacle_states` now, computed once per simulated instant (not to be modified)."""
        key = (self.sim.data.time, self._draw)
        if self._motion is None or self._motion[0] != key:
            self._motion = (key, self.obstacle_states(key[0]))
        return self._motion[1]

    def _distances(self) -> list[float]:
        """Tool tip to each sphere's centre [m]."""
        tip = self.sim.data.site(self.robot.ee_site).xpos
        out = []
        for p, _ in self._obstacles_now():
            d = tip - p
            out.append(math.sqrt(float(d.dot(d))))
        return out

    def clearances(self, distmax: float = MAX_CLEARANCE) -> np.ndarray:
        """Smallest distance [m] from each sphere's surface to the arm's geoms (capped at ``distmax``).

        Negative when a sphere penetrates the arm. Reads the simulator's current geometry.
        """
        model, data = self.sim.model, self.sim.data
        out = np.full(len(OBSTACLE_NAMES), distmax)
        for k, sphere in enumerate(self._sphere_geoms):
            centre = data.geom_xpos[sphere]
            gap = np.linalg.norm(data.geom_xpos[self._arm_geoms] - centre, axis=1) - self._arm_reach
            for g in self._arm_geoms[gap < distmax]:
                out[k] = min(out[k], mujoco.mj_geomDistance(model, data, sphere, int(g), distmax, None))
        return out

    def scripted_hierarchy(self, observation: np.ndarray | None = None, near: float = 0.25) -> str:
        """The threshold rule: the nearer sphere's avoidance on top within ``near`` [m], the other next.

        Args:
            observation: an observation of this env (unnormalized); its distance entries are
                used. None reads the simulator (the current state).
            near: distance [m] from the tool tip to a sphere's centre below which its avoidance
                task is active (and ranked by distance); farther ones are deleted.
        """
        if observation is None:
            d = self._distances()
        else:
            d = [float(self.observation_layout.read(observation, f"distance_{n}")[0]) for n in OBSTACLE_NAMES]
        close = sorted((dk, k) for k, dk in enumerate(d) if dk < near)
        return ">".join([*(str(k + 1) for _, k in close), "3", "4"])

    def _reset_episode(self, rng: np.random.Generator, options: dict[str, Any]):
        alpha0 = self._reset_hierarchy(options, self.initial_hierarchy)
        self._draw += 1
        self._target = rng.uniform(TARGET_LOW, TARGET_HIGH)
        # Both paths cross the vertical plane of the arm (base to target) within 30 degrees of
        # its normal, so that they meet the tool and the wrist rather than run along the forearm;
        # b's path also climbs at 20 to 50 degrees.
        normal = math.atan2(self._target[1], self._target[0]) + math.pi / 2
        angle_a = normal + rng.uniform(-math.pi / 6, math.pi / 6)
        angle_b = normal + rng.uniform(-math.pi / 6, math.pi / 6)
        climb = rng.uniform(math.radians(20), math.radians(50)) * rng.choice([-1.0, 1.0])
        offset_b = rng.uniform(-0.05, 0.05, 3)
        self._sweeps = [
            Sweep(
                self._target.copy(),
                np.array([math.cos(angle_a), math.sin(angle_a), 0.0]),
                0.4,
                float(rng.uniform(*self.periods[0])),
                float(rng.uniform(0.0, 2 * math.pi)),
            ),
            Sweep(
                self._target + offset_b,
                np.array(
                    [
                        math.cos(angle_b) * math.cos(climb),
                        math.sin(angle_b) * math.cos(climb),
                        math.sin(climb),
                    ]
                ),
                0.35,
                float(rng.uniform(*self.periods[1])),
                float(rng.uniform(0.0, 2 * math.pi)),
            ),
        ]
        self._ee_task.set_target(self._target)
        self._hits[:] = False
        q0 = self.robot.home + rng.uniform(-0.05, 0.05, self.robot.n_joints)
        return q0, alpha0

    def _after_reset(self) -> None:
        self._place_spheres()
        self.sim.forward()

    def _place_spheres(self) -> None:
        for task, mocap, (p, v) in zip(self._avoid_tasks, self._mocap, self._obstacles_now(), strict=True):
            self.sim.data.mocap_pos[mocap] = p
            task.set_obstacle(p, v)

    def _before_tick(self) -> None:
        self._place_spheres()

    def _start_step(self) -> None:
        self._hits[:] = False

    def _after_tick(self) -> None:
        # MuJoCo's geom poses after mj_step are those of the tick's start, for the arm and the
        # spheres (placed before it) alike: each tick checks the instant it started from.
        self._hits |= self.clearances(0.0) < 0.0

    # ------------------------------------------------------------------ observation, reward
    def _extra_info(self) -> dict[str, Any]:
        return {
            "collision": bool(self._hits.any()),
            "collisions": tuple(n for n, hit in zip(OBSTACLE_NAMES, self._hits, strict=True) if hit),
            "obstacle_distances": tuple(self._distances()),
        }

    def _render_markers(self) -> list[Marker]:
        markers = [Marker(self._ee_task.target, 0.025, (0.9, 0.1, 0.1, 1.0))]
        for p, _ in self.obstacle_states():
            markers.append(Marker(p, self.safe_distance, (0.95, 0.6, 0.1, 0.15)))
        return markers

    def _observation_entries(self) -> list[ObsEntry]:
        entries = [ObsEntry("ee_target", 3, -OBS_BOUND, OBS_BOUND, "end-effector target", "m")]
        for n in OBSTACLE_NAMES:
            entries += [
                ObsEntry(f"position_{n}", 3, -OBS_BOUND, OBS_BOUND, f"sphere {n}'s centre", "m"),
                ObsEntry(f"velocity_{n}", 3, -OBS_BOUND, OBS_BOUND, f"sphere {n}'s velocity", "m/s"),
                ObsEntry(f"distance_{n}", 1, -OBS_BOUND, OBS_BOUND, f"tool tip to sphere {n}'s centre", "m"),
                ObsEntry(
                    f"clearance_{n}",
                    1,
                    -OBS_BOUND,
                    OBS_BOUND,
                    f"arm to sphere {n}'s surface (at most {MAX_CLEARANCE:g})",
                    "m",
                ),
            ]
        return entries

    def _observation_values(self) -> list[np.ndarray]:
        values: list[np.ndarray] = [self._ee_task.target]
        self._place_spheres()
        mujoco.mj_kinematics(self.sim.model, self.sim.data)  # the geoms at the observed instant
        distances = self._distances()
        clearances = self.clearances()
        for k, (p, v) in enumerate(self.obstacle_states()):
            values += [p, v, np.array([distances[k]]), np.array([clearances[k]])]
        return values

    def _reward(self) -> tuple[float, dict[str, float]]:
        errors = self._task_errors()
        w = self.reward_weights
        terms = {
            "error_ee": -w[0] * min(float(np.linalg.norm(errors[2])) / 0.1, 10.0),
            "error_posture": -w[1] * min(float(np.linalg.norm(errors[3])), 10.0),
            "collision": -self.collision_penalty * float(self._hits.sum()),
        }
        return sum(terms.values()), terms
