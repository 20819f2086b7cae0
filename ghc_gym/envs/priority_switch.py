"""``ghc_gym/KukaPrioritySwitch-v1``: static conflicting targets, the hierarchy decides who wins."""

from __future__ import annotations

from typing import Any

import numpy as np

from ghc_gym.controller import FramePositionTask, PostureTask, Task, parse_hierarchy
from ghc_gym.envs.base import HIERARCHY_CHOICES, GHCEnv
from ghc_gym.envs.observation import OBS_BOUND, ObsEntry
from ghc_gym.envs.simulation import Marker
from ghc_gym.envs.validation import check_choice, check_mapping, check_real, check_string, check_vector
from ghc_gym.scenarios import PAPER_EE_TARGET, PAPER_ELBOW_DIRECTION, elbow_on_sphere
from ghc_gym.schedules import PAPER_SCHEDULE

__all__ = ["KukaPrioritySwitchEnv", "phase_weights"]

#: Reward weight of a task ``k`` levels below the top of a phase's hierarchy: ``LEVEL_DECAY ** k``.
LEVEL_DECAY = 0.1


def phase_weights(hierarchy: str, n_tasks: int = 3) -> np.ndarray:
    """Reward weights of a phase from its hierarchy: 1 for the top task, 0.1 below, 0.01 ..., 0 deleted."""
    alpha = parse_hierarchy(hierarchy, n_tasks)
    active = np.diag(alpha) < 0.5
    above = (alpha * active[None, :]).sum(axis=1) - np.diag(alpha) * active
    return np.where(active, LEVEL_DECAY**above, 0.0)


class KukaPrioritySwitchEnv(GHCEnv):
    """The paper's section 6.1 set-up: three tasks with static targets that conflict.

    **Tasks** (priority-matrix order): 1 ``ee``: end-effector position (3-D), 2 ``elbow``: elbow
    (joint 4) position (3-D), 3 ``posture``: joint posture (7-D); paper gains kp = 30, kd = 20.
    ``posture`` cannot be deleted.

    **Targets.** ``targets="paper"``: ee at (0.45, 0.2, 0.6) m, elbow on its reachable sphere
    (centre joint 2, radius 0.40 m on the LWR) towards (-0.5, 0.3, 0.8), posture straight up.
    ``targets="random"`` (default) draws, per episode: ee uniform in x [0.3, 0.6], y [-0.4, 0.4],
    z [0.3, 0.8] m; the elbow on its sphere in a random upward direction, redrawn until it is
    farther from the ee target than the wrist reaches (so the two conflict); posture uniform in
    [-0.5, 0.5] rad per joint. Each target is reachable on its own.

    **Phases and reward.** The episode is split into ``len(phase_hierarchies)`` phases of
    ``phase_duration`` seconds. Each phase has reward weights ``w`` derived from a hierarchy
    (:func:`phase_weights`: 1 for its top task, 0.1 and 0.01 below, 0 if deleted); by default the
    paper's schedule ``3>2>1 => 1>2>3 => 2>1>3 => 1>3 => 1>2>3``; ``phase_hierarchies="random"``
    draws a random strict order per phase. Reward per step:
    ``-sum_i w_i min(e_i / s_i, 10) / sum_i w_i`` with task error norms ``e_i`` and scales
    ``error_scales`` (0.1 m, 0.1 m, 1 rad), so no constant hierarchy is optimal.

    **Observation** (:attr:`observation_layout`, 54 values on the default robot):

    =====  ==================  ================================  =====
    index  name                entry                             unit
    =====  ==================  ================================  =====
    0-6    ``q``               joint positions                   rad
    7-13   ``v``               joint velocities                  rad/s
    14-16  ``error_ee``        error of ``ee``                   m
    17-19  ``error_elbow``     error of ``elbow``                m
    20-26  ``error_posture``   error of ``posture``              rad
    27-35  ``alpha``           priority matrix alpha, row-major
    36-38  ``ee_target``       end-effector target               m
    39-41  ``elbow_target``    elbow target                      m
    42-48  ``posture_target``  posture target                    rad
    49-51  ``reward_weights``  the phase's reward weights
    52     ``phase_progress``  fraction of the phase elapsed
    53     ``time``            time since the reset              s
    =====  ==================  ================================  =====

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

    **Episode end.** Truncated after 2500 steps (50 s: the paper's five 10 s phases); terminated if
    a joint leaves its range by more than 0.05 rad or exceeds twice its velocity bound; truncated
    early on a failure (see :class:`~ghc_gym.envs.base.GHCEnv`). An early end pays
    ``failure_penalty`` = -10 (the lowest step reward) x the episode's step limit
    (:attr:`episode_limit`; -25000 with the defaults).

    **Arguments.** Those of :class:`~ghc_gym.envs.base.GHCEnv`, plus ``targets``,
    ``phase_duration`` [s], ``phase_hierarchies`` (a ``=>``-separated string, or "random"),
    ``error_scales`` and ``initial_hierarchy`` (the priorities at reset, default ``"1>2>3"``).
    ``reset(options={"targets": {...}})`` may set any of the targets by name (``ee``, ``elbow``,
    ``posture``; other names raise). ``phase_duration`` is at least one env step and
    ``error_scales`` positive.

    **Version history.** ``-v2`` (current): the learning set-up of every ``-v2`` id
    (:class:`~ghc_gym.envs.base.GHCEnv`, **Versions**); 500 steps (50 s, as before).
    ``ghc_gym/KukaPrioritySwitchRandom-v1`` is ``-v2`` with ``phase_hierarchies="random"`` (a
    random strict order rewarded in each phase). ``-v1``: the class defaults. ``-v0``: first
    release (see **Versions**).
    """

    default_episode_steps = 2500
    hierarchy_choices = HIERARCHY_CHOICES

    def __init__(
        self,
        *,
        targets: str = "random",
        phase_duration: float = 10.0,
        phase_hierarchies: str = PAPER_SCHEDULE,
        error_scales: tuple[float, float, float] = (0.1, 0.1, 1.0),
        initial_hierarchy: str = "1>2>3",
        **kwargs: Any,
    ) -> None:
        check_choice("targets", targets, ("random", "paper"))
        phase_duration = check_real("phase_duration", phase_duration, low=0.0, low_open=True, unit="s")
        scales = check_vector("error_scales", error_scales, 3, low=0.0, low_open=True)
        check_string("phase_hierarchies", phase_hierarchies, "'random' or hierarchies joined by '=>'")
        self.targets_mode = targets
        self.phase_duration = phase_duration
        self.phase_hierarchies = phase_hierarchies
        if phase_hierarchies == "random":
            self._phase_list = None
            self._n_phases = 5
        else:
            self._phase_list = [p.strip() for p in phase_hierarchies.split("=>")]
            self._n_phases = len(self._phase_list)
            for p in self._phase_list:
                try:
                    parse_hierarchy(p, 3)
                except ValueError as exc:
                    raise ValueError(
                        f"phase_hierarchies must be 'random' or hierarchies of tasks 1..3 joined by '=>', "
                        f"got {phase_hierarchies!r}: phase {p!r}: {exc}"
                    ) from None
        self.error_scales = scales
        check_string("initial_hierarchy", initial_hierarchy, "a hierarchy string such as '1>2>3'")
        self.initial_hierarchy = initial_hierarchy
        self._weights = np.tile(phase_weights("1>2>3"), (self._n_phases, 1))
        super().__init__(**kwargs)
        self._check_hierarchy("initial_hierarchy", initial_hierarchy)
        if self.phase_duration < self.dt:
            raise ValueError(
                f"phase_duration must be at least one env step (control_substeps * timestep = "
                f"{self.dt:g} s), got {phase_duration!r}"
            )

    # ------------------------------------------------------------------ hooks
    def _settable_targets(self) -> dict[str, int]:
        """Targets that ``reset(options={"targets": ...})`` may set, with their sizes."""
        return {"ee": 3, "elbow": 3, "posture": self.robot.n_joints}

    def _extra_state(self) -> dict[str, Any]:
        return {"weights": self._weights}

    def _set_extra_state(self, state: dict[str, Any]) -> None:
        self._weights = np.array(state["weights"], dtype=float)

    def _make_tasks(self) -> list[Task]:
        spec = self.robot
        self._elbow_center, self._elbow_radius, self._wrist_reach = self._arm_geometry()
        self._ee_task = FramePositionTask("ee", spec.ee_site, PAPER_EE_TARGET)
        self._elbow_task = FramePositionTask(
            "elbow",
            spec.elbow_site,
            elbow_on_sphere(PAPER_ELBOW_DIRECTION, self._elbow_center, self._elbow_radius),
        )
        self._posture_task = PostureTask("posture", np.zeros(spec.n_joints))
        return [self._ee_task, self._elbow_task, self._posture_task]

    def _arm_geometry(self) -> tuple[np.ndarray, float, float]:
        """Joint 2 position, joint 2 to elbow distance, and elbow to ee distance at zero pose."""
        self.sim.reset(np.zeros(self.robot.n_joints))
        center = self.sim.data.xanchor[self.sim.model.joint("joint2").id].copy()
        elbow = self.sim.site_position(self.robot.elbow_site)
        ee = self.sim.site_position(self.robot.ee_site)
        return center, float(np.linalg.norm(elbow - center)), float(np.linalg.norm(ee - elbow))

    def _draw_targets(self, rng: np.random.Generator) -> dict[str, np.ndarray]:
        if self.targets_mode == "paper":
            return {
                "ee": PAPER_EE_TARGET.copy(),
                "elbow": elbow_on_sphere(PAPER_ELBOW_DIRECTION, self._elbow_center, self._elbow_radius),
                "posture": np.zeros(self.robot.n_joints),
            }
        ee = rng.uniform([0.3, -0.4, 0.3], [0.6, 0.4, 0.8])
        for _ in range(1000):
            direction = rng.normal(size=3)
            direction[2] = abs(direction[2]) + 0.3
            elbow = elbow_on_sphere(direction, self._elbow_center, self._elbow_radius)
            if np.linalg.norm(elbow - ee) > self._wrist_reach + 0.05:
                break
        posture = rng.uniform(-0.5, 0.5, self.robot.n_joints)
        return {"ee": ee, "elbow": elbow, "posture": posture}

    def _draw_weights(self, rng: np.random.Generator) -> np.ndarray:
        if self._phase_list is not None:
            return np.array([phase_weights(p) for p in self._phase_list])
        orders = [">".join(str(i + 1) for i in rng.permutation(3)) for _ in range(self._n_phases)]
        return np.array([phase_weights(p) for p in orders])

    def _reset_episode(
        self, rng: np.random.Generator, options: dict[str, Any]
    ) -> tuple[np.ndarray, np.ndarray]:
        targets = self._draw_targets(rng)
        sizes = self._settable_targets()
        if "targets" in options and options["targets"] is None:
            raise TypeError(
                "options['targets'] must be a dict of targets by name (leave it out for none), got None"
            )
        given = check_mapping("options['targets']", options.pop("targets", None), sizes)
        targets.update({k: check_vector(f"options['targets'][{k!r}]", v, sizes[k]) for k, v in given.items()})
        self._ee_task.set_target(targets["ee"])
        self._elbow_task.set_target(targets["elbow"])
        self._posture_task.set_target(targets["posture"])
        self._weights = self._draw_weights(rng)
        alpha0 = self._reset_hierarchy(options, self.initial_hierarchy, known=("targets",))
        q0 = self.robot.home + rng.uniform(-0.05, 0.05, self.robot.n_joints)
        return q0, alpha0

    def scripted_hierarchy(self, observation: np.ndarray | None = None) -> str:
        """The rule of a good schedule: the tasks in the order of the phase's reward weights.

        The top-weighted task leads; a task of weight 0 is deleted (``1>3`` for weights (1, 0, 0.1)).

        Args:
            observation: an observation of this env (unnormalized); its reward-weight entries
                are used. None reads the current phase.
        """
        w = (
            self.reward_weights
            if observation is None
            else self.observation_layout.read(observation, "reward_weights")
        )
        order = [int(k) for k in np.argsort(-w, kind="stable") if w[k] > 0]
        return ">".join(str(k + 1) for k in order)

    @property
    def phase(self) -> int:
        """Index of the current reward phase."""
        return min(int(self.time / self.phase_duration + 1e-9), self._n_phases - 1)

    @property
    def reward_weights(self) -> np.ndarray:
        """Reward weights of the current phase ``(3,)``."""
        return self._weights[self.phase].copy()

    def _render_markers(self) -> list[Marker]:
        return [
            Marker(self._ee_task.target, 0.025, (0.9, 0.1, 0.1, 1.0)),
            Marker(self._elbow_task.target, 0.025, (0.1, 0.7, 0.2, 1.0)),
        ]

    def _observation_entries(self) -> list[ObsEntry]:
        return [
            ObsEntry("ee_target", 3, -OBS_BOUND, OBS_BOUND, "end-effector target", "m"),
            ObsEntry("elbow_target", 3, -OBS_BOUND, OBS_BOUND, "elbow target", "m"),
            ObsEntry("posture_target", self.robot.n_joints, -OBS_BOUND, OBS_BOUND, "posture target", "rad"),
            ObsEntry("reward_weights", 3, -OBS_BOUND, OBS_BOUND, "the phase's reward weights", ""),
            ObsEntry("phase_progress", 1, -OBS_BOUND, OBS_BOUND, "fraction of the phase elapsed", ""),
        ]

    def _observation_values(self) -> list[np.ndarray]:
        progress = (self.time - self.phase * self.phase_duration) / self.phase_duration
        return [
            self._ee_task.target,
            self._elbow_task.target,
            self._posture_task.target,
            self.reward_weights,
            np.array([min(progress, 1.0)]),
        ]

    def _reward(self) -> tuple[float, dict[str, float]]:
        errors = np.array([np.linalg.norm(e) for e in self._task_errors()])
        w = self._weights[self.phase]
        scaled = np.minimum(errors / self.error_scales, 10.0)
        terms = {f"error_{t.name}": float(-w[i] * scaled[i] / w.sum()) for i, t in enumerate(self.tasks)}
        return sum(terms.values()), terms
