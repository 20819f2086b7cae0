"""``ghc_gym/KukaForce-v1``: reach a table and push on it with a desired force (paper, section 6.2)."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from ghc_gym.controller import FramePositionTask, PostureTask, Task
from ghc_gym.controller.contact_tasks import HybridForcePositionTask
from ghc_gym.envs.base import HIERARCHY_CHOICES, GHCEnv
from ghc_gym.envs.observation import OBS_BOUND, ObsEntry
from ghc_gym.envs.simulation import Marker
from ghc_gym.envs.validation import check_choice, check_real, check_string, check_vector, check_weights
from ghc_gym.robots import PRESETS, ROBOTS, get_robot

__all__ = ["KukaForceEnv", "max_desired_force"]

#: Table top height [m] and centre of its top face.
TABLE_HEIGHT = 0.25
TABLE_CENTER = np.array([-0.6, 0.0])
TABLE_HALF_SIZE = np.array([0.25, 0.3])
#: Start posture: the end effector above the table target, the tool pointing up.
START_POSTURE = np.array([0.0, 0.3, 0.0, -1.5, 0.0, -0.9, 0.0])
#: Posture target: the tool pointing down onto the table.
DOWN_POSTURE = np.array([0.0, 0.6, 0.0, -1.4, 0.0, 0.8, 0.0])
#: Desired force per preset [N]. Under the paper's 1.5 N m bound 2 N still holds and 3 N saturates
#: joint 2 (the contact point is ~0.6 m from its axis and the other tasks need torque too).
DESIRED_FORCE = {"paper": 1.0, "real": 10.0}


def max_desired_force(robot: str, preset: str, target: np.ndarray) -> float:
    """Largest ``desired_force`` [N]: what joint 2's torque bound can push at the target.

    A vertical force ``f`` at the contact point loads joint 2 (a horizontal axis through the
    base's vertical axis) with ``f r``, ``r`` the horizontal distance of the point from the base
    axis; the bound is ``tau_max_2 / r``. Gravity and the other tasks need torque too, so a force
    near the bound may still saturate (under ``paper``, 1.5 N m at r = 0.6 m: 2.5 N; 3 N saturates).
    """
    tau_max = get_robot(robot).limits(preset).tau_max[1]
    return float(tau_max / max(float(np.linalg.norm(target)), 1e-3))


class KukaForceEnv(GHCEnv):
    """Reach a table, then push on it with a desired vertical force.

    **Scene.** A table whose top is at z = 0.25 m, centred at (-0.6, 0) m (0.5 x 0.6 m). Only the
    tool-tip sphere (radius 0.01 m) collides with it.

    **Tasks.** 1 ``ee``: hybrid end-effector task (:class:`HybridForcePositionTask`): horizontal
    position (task 1a) always; vertically a motion task towards 0.01 m below the table top until
    the measured contact force exceeds ``contact_threshold`` (0.1 N), then a force task (1b)
    through eq. 3 with a PI law on the measured force. 2 ``elbow``: elbow position held
    at its start position. 3 ``posture``: the tool pointing down. The episode starts with the end
    effector above the target, the tool pointing up, and the hierarchy ``2>1>3`` (elbow dominant);
    the paper switches to ``1>2>3``.

    **Contact.** MuJoCo's contact force on the tool tip is measured every tick; its normal
    component is passed to the controller's equation of motion as ``J_c^T w`` (``w`` the force of
    the table on the robot, world axes, ``J_c`` the tool tip's translational Jacobian; the
    friction is left out, as the controller would otherwise cancel it until the tip slides), and
    to the force task as the force the robot exerts downwards (positive = pushing). Desired force:
    ``desired_force`` [N], by default 1 N under ``preset="paper"`` (1.5 N m torques: 2 N still
    holds, 3 N saturates joint 2) and 10 N under ``"real"``. The force row stays active until the
    force has been below the threshold for 50 ticks (hysteresis).

    **Preset.** Unlike the other envs the default is ``preset="real"`` (gravity, datasheet
    limits): a force task is about pushing against gravity-loaded contact. Under ``"paper"`` the
    1 N default is regulated too (within 5 % from 0.2 s after the impact in the paper's schedule),
    with little torque margin left on joint 2.

    **Reward.** ``-(w_xy |e_xy| / 0.01 m + w_f |f - f*| / f* + w_elbow |e_elbow| / 0.1 m)`` with
    ``reward_weights = (1, 1, 0.1)``; terms in ``info["reward_terms"]``; ``info["contact_force"]``
    [N] and ``info["in_contact"]`` (force row active).

    **Observation** (:attr:`observation_layout`, 43 values on the default robot):

    =====  =================  =======================================  =====
    index  name               entry                                    unit
    =====  =================  =======================================  =====
    0-6    ``q``              joint positions                          rad
    7-13   ``v``              joint velocities                         rad/s
    14-16  ``error_ee``       error of ``ee``                          m, N
    17-19  ``error_elbow``    error of ``elbow``                       m
    20-26  ``error_posture``  error of ``posture``                     rad
    27-35  ``alpha``          priority matrix alpha, row-major
    36-38  ``table_target``   end-effector target on the table         m
    39     ``desired_force``  desired contact force                    N
    40     ``contact_force``  measured contact force                   N
    41     ``in_contact``     1 while the force row is active, else 0
    42     ``time``           time since the reset                     s
    =====  =================  =======================================  =====

    **Action** (``action="priorities"``, pairwise; ``"full"`` has 8 entries, and
    :mod:`~ghc_gym.envs.action_layers` lists the other layers): ``(a + 1) / 2`` is the parameter.

    =====  ====================  =======
    index  entry                 range
    =====  ====================  =======
    0      alpha[ee,elbow]       [-1, 1]
    1      alpha[ee,posture]     [-1, 1]
    2      alpha[elbow,posture]  [-1, 1]
    3      active[ee]            [-1, 1]
    4      active[elbow]         [-1, 1]
    =====  ====================  =======

    **Episode end.** Truncated after 500 steps (10 s; ``-v2``: 100 steps of 0.1 s). Terminated on
    unsafe joint states or a contact force above 20 times the desired force; truncated early on a
    failure. An early end pays ``failure_penalty`` = -10 sum(reward_weights) x the episode's step
    limit (:attr:`episode_limit`; -10500 with the defaults).

    **Arguments.** Those of :class:`~ghc_gym.envs.base.GHCEnv`, plus ``desired_force`` [N],
    ``contact_threshold`` [N], ``reward_weights``, ``target`` ((x, y) on the table [m]) and
    ``initial_hierarchy``. ``desired_force`` must be positive and at most
    :func:`max_desired_force` (joint 2's torque bound over the contact point's horizontal
    distance from the base axis: 2.5 N under ``paper`` at the default target);
    ``contact_threshold`` in (0, desired_force); ``reward_weights`` non-negative, not all 0.

    **Version history.** ``-v2`` (current): the learning set-up of every ``-v2`` id
    (:class:`~ghc_gym.envs.base.GHCEnv`, **Versions**); 100 steps (10 s, as before). ``-v1``: the
    class defaults. ``-v0``: first release (see **Versions**).
    """

    default_episode_steps = 500
    hierarchy_choices = HIERARCHY_CHOICES

    def __init__(
        self,
        *,
        desired_force: float | None = None,
        contact_threshold: float = 0.1,
        reward_weights: tuple[float, float, float] = (1.0, 1.0, 0.1),
        target: tuple[float, float] = (-0.6, 0.0),
        initial_hierarchy: str = "2>1>3",
        **kwargs: Any,
    ) -> None:
        # Default preset "real" (see the class docstring): a force task is about contact under gravity.
        kwargs.setdefault("preset", "real")
        preset = check_choice("preset", kwargs["preset"], sorted(PRESETS))
        robot = check_choice("robot", kwargs.get("robot", "kuka_lwr4"), sorted(ROBOTS))
        xy = check_vector("target", target, 2, unit="m")
        if np.any(np.abs(xy - TABLE_CENTER) > TABLE_HALF_SIZE):
            raise ValueError(
                f"target must be (x, y) on the table, {TABLE_CENTER} +- {TABLE_HALF_SIZE} m, got {target!r}"
            )
        self.target_xy = xy
        force = DESIRED_FORCE[preset] if desired_force is None else desired_force
        self.desired_force = check_real("desired_force", force, low=0.0, low_open=True, unit="N")
        f_max = max_desired_force(robot, preset, xy)
        if self.desired_force > f_max:
            raise ValueError(
                f"desired_force must be at most {f_max:.4g} N for robot={robot!r}, preset={preset!r} and "
                f"target={tuple(target)!r} (joint 2's torque bound over the contact point's distance "
                f"from its axis), got {desired_force!r}"
            )
        self.contact_threshold = check_real(
            "contact_threshold", contact_threshold, low=0.0, low_open=True, unit="N"
        )
        if self.contact_threshold >= self.desired_force:
            raise ValueError(
                f"contact_threshold must be below desired_force ({self.desired_force:g} N), "
                f"got {contact_threshold!r}"
            )
        self.reward_weights = check_weights("reward_weights", reward_weights, 3)
        check_string("initial_hierarchy", initial_hierarchy, "a hierarchy string such as '2>1>3'")
        self.initial_hierarchy = initial_hierarchy
        self.measured_force = 0.0
        super().__init__(**kwargs)
        self._check_hierarchy("initial_hierarchy", initial_hierarchy)

    def _worst_step_reward(self) -> float:
        return -10.0 * float(self.reward_weights.sum())

    def _extra_state(self) -> dict[str, Any]:
        return {"measured_force": self.measured_force, "wrench": getattr(self, "_wrench", np.zeros(3))}

    def _set_extra_state(self, state: dict[str, Any]) -> None:
        self.measured_force = float(state["measured_force"])
        self._wrench = np.array(state["wrench"], dtype=float)

    def _scene_builder(self):
        def build(spec: mujoco.MjSpec) -> None:
            spec.worldbody.add_geom(
                name="table",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                pos=[TABLE_CENTER[0], TABLE_CENTER[1], TABLE_HEIGHT - 0.05],
                size=[TABLE_HALF_SIZE[0], TABLE_HALF_SIZE[1], 0.05],
                rgba=[0.55, 0.45, 0.35, 1.0],
                contype=1,
                conaffinity=1,
            )

        return build

    def _make_tasks(self) -> list[Task]:
        spec = self.robot
        target = np.array([*self.target_xy, TABLE_HEIGHT - 0.01])
        self._ee_task = HybridForcePositionTask(
            "ee", spec.ee_site, target, [0.0, 0.0, -1.0], self.desired_force, self.contact_threshold
        )
        self._elbow_task = FramePositionTask("elbow", spec.elbow_site, np.zeros(3))
        self._posture_task = PostureTask("posture", DOWN_POSTURE[: spec.n_joints])
        return [self._ee_task, self._elbow_task, self._posture_task]

    def _reset_episode(self, rng: np.random.Generator, options: dict[str, Any]):
        alpha0 = self._reset_hierarchy(options, self.initial_hierarchy)
        q0 = START_POSTURE[: self.robot.n_joints] + rng.uniform(-0.02, 0.02, self.robot.n_joints)
        self._ee_task.reset()
        self.measured_force = 0.0
        return q0, alpha0

    def _after_reset(self) -> None:
        self._elbow_task.set_target(self.sim.site_position(self.robot.elbow_site))  # held where it starts

    def _before_tick(self) -> None:
        self._wrench = self.sim.contact_force("tool_tip")  # force of the table on the robot
        self.measured_force = float(self._wrench[2])  # pushing down = table pushing up
        self._ee_task.set_measured_force(self.measured_force)

    def _contact(self):
        w = self._wrench
        if w[0] == 0.0 and w[1] == 0.0 and w[2] == 0.0:  # no contact (cheaper than .any() per tick)
            return None
        # Only the normal force enters the controller's equation of motion. With the friction in
        # it too, the controller would cancel the friction every tick, the friction would grow in
        # response until the tip slides (tangential positions are regulated by task 1a instead).
        normal = np.array([0.0, 0.0, self._wrench[2]])
        # MuJoCo's Jacobian of the state just simulated (the controller's model would evaluate
        # the whole dynamics a second time this tick for it).
        return self.sim.site_jacobian(self.robot.ee_site), normal

    def scripted_hierarchy(self, observation: np.ndarray | None = None, switch_time: float = 1.0) -> str:
        """The paper's rule: the elbow on top (``2>1>3``) until ``switch_time`` [s], then ``1>2>3``.

        Args:
            observation: an observation of this env (unnormalized); its time entry is used. None
                reads the simulator's time.
            switch_time: time [s] of the switch.
        """
        t = self.time if observation is None else float(self.observation_layout.read(observation, "time")[0])
        return "2>1>3" if t < switch_time else "1>2>3"

    def _extra_info(self) -> dict[str, Any]:
        return {"contact_force": self.measured_force, "in_contact": bool(self._ee_task.in_contact)}

    def _render_markers(self) -> list[Marker]:
        return [
            Marker(np.array([*self.target_xy, TABLE_HEIGHT + 0.01]), 0.02, (0.9, 0.1, 0.1, 1.0)),
            Marker(self._elbow_task.target, 0.025, (0.1, 0.7, 0.2, 1.0)),
        ]

    def _observation_entries(self) -> list[ObsEntry]:
        return [
            ObsEntry("table_target", 3, -OBS_BOUND, OBS_BOUND, "end-effector target on the table", "m"),
            ObsEntry("desired_force", 1, -OBS_BOUND, OBS_BOUND, "desired contact force", "N"),
            ObsEntry("contact_force", 1, -OBS_BOUND, OBS_BOUND, "measured contact force", "N"),
            ObsEntry("in_contact", 1, -OBS_BOUND, OBS_BOUND, "1 while the force row is active, else 0", ""),
        ]

    def _observation_values(self) -> list[np.ndarray]:
        task = self._ee_task
        return [task.target, np.array([self.desired_force, self.measured_force, float(task.in_contact)])]

    def _reward(self) -> tuple[float, dict[str, float]]:
        errors = self._task_errors()
        e_xy = float(np.linalg.norm(errors[0][:2]))
        e_f = abs(self.measured_force - self.desired_force) / self.desired_force
        e_el = float(np.linalg.norm(errors[1]))
        w = self.reward_weights
        terms = {
            "horizontal_error": -w[0] * min(e_xy / 0.01, 10.0),
            "force_error": -w[1] * min(e_f, 10.0),
            "elbow_error": -w[2] * min(e_el / 0.1, 10.0),
        }
        return sum(terms.values()), terms

    def _terminate(self) -> tuple[bool, str]:
        if self.measured_force > 20.0 * self.desired_force:
            return True, "contact force above 20 times the desired force"
        return False, ""
