"""Model mismatch, sensor noise and actuation delay: the conditions a real robot adds.

Every env takes these constructor arguments (all off by default):

==================  ======  ===================================================================
argument            unit    effect (MuJoCo's model only; the controller keeps its nominal model)
==================  ======  ===================================================================
``mass_mismatch``   --      each link's mass and inertia scaled by a factor drawn per episode
                            from ``U[1 - m, 1 + m]`` (``m`` in [0, 0.9])
``joint_damping``   N m s   viscous damping added to every joint
``joint_friction``  N m     dry friction (MuJoCo's ``frictionloss``) added to every joint
``tip_mass``        kg      a point mass at the tool tip, fixed to the last link
``q_noise``         rad     standard deviation of Gaussian noise on the measured positions
``v_noise``         rad/s   ... and on the measured velocities
``delay``           s       time between the controller's command and the torque applied; a
                            delay of ``n + f`` ticks applies ``f`` of a tick the command of
                            ``n + 1`` ticks ago and ``1 - f`` that of ``n`` ticks ago (the
                            average torque of a command switching within the tick)
==================  ======  ===================================================================

The measured ``q`` and ``v`` (one draw per simulated state) go to the controller, to a direct
action layer and to the observation, task errors included; the reward, the termination and the
failure checks read the true state. Before the first delayed command arrives, the first command
is applied (the robot was held by it before the episode).

The draws come from their own generator, seeded from the reset seed (``reset(seed=s)``) apart
from the env's ``np_random``: a seed gives the same targets and obstacles under every condition.
``reset`` returns them in ``info["conditions"]``; the delay queue, the noise generator and the
draws are part of ``get_state``.
"""

from __future__ import annotations

import copy
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from typing import Any

import mujoco
import numpy as np

from ghc_gym.envs.validation import check_real

__all__ = ["CONDITION_STREAM", "ConditionModel", "Conditions", "add_tip_mass", "with_tip_mass"]

#: Mixed with the reset seed to seed the conditions' generator (apart from the scene's draws).
CONDITION_STREAM = 0x636F6E64
#: Largest ``mass_mismatch`` (a factor stays positive) and ``delay`` [s].
MAX_MASS_MISMATCH, MAX_DELAY = 0.9, 1.0
#: Rotational inertia of the tip mass about its centre [kg m^2] (a point mass: tiny, positive).
TIP_INERTIA = 1e-7


@dataclass(frozen=True)
class Conditions:
    """The condition arguments of an env (see the module docstring); all zero means off."""

    mass_mismatch: float = 0.0
    joint_damping: float = 0.0
    joint_friction: float = 0.0
    tip_mass: float = 0.0
    q_noise: float = 0.0
    v_noise: float = 0.0
    delay: float = 0.0

    def __post_init__(self) -> None:
        units = {"joint_damping": "N m s/rad", "joint_friction": "N m", "tip_mass": "kg"}
        units.update(q_noise="rad", v_noise="rad/s", delay="s")
        for f in fields(self):
            high = {"mass_mismatch": MAX_MASS_MISMATCH, "delay": MAX_DELAY}.get(f.name)
            value = check_real(f.name, getattr(self, f.name), low=0.0, high=high, unit=units.get(f.name))
            object.__setattr__(self, f.name, value)

    @property
    def active(self) -> bool:
        """Whether any condition is on."""
        return any(getattr(self, f.name) for f in fields(self))

    def as_dict(self) -> dict[str, float]:
        """The arguments by name."""
        return asdict(self)


def add_tip_mass(spec: mujoco.MjSpec, site: str, mass: float) -> None:
    """Fix a point mass [kg] at ``site`` (the tool tip) to the site's body, in an ``MjSpec``."""
    tip = spec.site(site)
    body = tip.parent.add_body(name="tip_mass", pos=list(tip.pos))
    body.mass = float(mass)
    body.inertia = [TIP_INERTIA] * 3
    body.explicitinertial = True


def with_tip_mass(scene: Callable[[mujoco.MjSpec], None] | None, site: str, mass: float):
    """The scene builder ``scene`` followed by :func:`add_tip_mass`."""

    def build(spec: mujoco.MjSpec) -> None:
        if scene is not None:
            scene(spec)
        add_tip_mass(spec, site, mass)

    return build


class ConditionModel:
    """Applies :class:`Conditions` to a :class:`~ghc_gym.envs.simulation.Simulation`.

    Args:
        conditions: the env's conditions.
        model: the compiled MuJoCo model (changed in place: damping and friction at once, the
            masses at every :meth:`reset`).
        link_bodies: body ids of the robot's links (whose masses the mismatch scales).
        dt: the control tick [s].
    """

    def __init__(
        self, conditions: Conditions, model: mujoco.MjModel, link_bodies: list[int], dt: float
    ) -> None:
        self.conditions = conditions
        self._model = model
        self._links = np.asarray(link_bodies, dtype=int)
        self._mass = model.body_mass[self._links].copy()
        self._inertia = model.body_inertia[self._links].copy()
        dofs = [int(model.body_dofadr[b]) for b in self._links]
        if conditions.joint_damping:
            model.dof_damping[dofs] += conditions.joint_damping
        if conditions.joint_friction:
            model.dof_frictionloss[dofs] += conditions.joint_friction
        #: The delay in control ticks, its whole ticks and the fraction of one.
        self.delay_ticks = conditions.delay / dt
        self._whole = int(np.floor(self.delay_ticks + 1e-9))
        self._fraction = self.delay_ticks - self._whole if self.delay_ticks - self._whole > 1e-9 else 0.0
        self._kept = self._whole + (1 if self._fraction else 0)  # commands the queue holds
        self.noisy = bool(conditions.q_noise or conditions.v_noise)
        self._rng = np.random.default_rng()
        self._queue: deque[np.ndarray] = deque()
        self._measured: tuple[Any, np.ndarray, np.ndarray] | None = None
        self.draws: dict[str, Any] = {}

    def reset(self, seed: int | None) -> dict[str, Any]:
        """Start an episode: reseed (if ``seed``), draw the masses, empty the queue; return the draws."""
        if seed is not None:
            self._rng = np.random.default_rng(np.random.SeedSequence([int(seed), CONDITION_STREAM]))
        c = self.conditions
        draws: dict[str, Any] = {**c.as_dict(), "delay_ticks": self.delay_ticks}
        if c.mass_mismatch:
            factors = self._rng.uniform(1.0 - c.mass_mismatch, 1.0 + c.mass_mismatch, size=self._links.size)
            self._model.body_mass[self._links] = self._mass * factors
            self._model.body_inertia[self._links] = self._inertia * factors[:, None]
            draws["mass_factors"] = factors.tolist()
        self.draws = draws
        self._queue.clear()
        self._measured = None
        return copy.deepcopy(draws)

    def measure(self, key: Any, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The measured ``(q, v)`` of the state ``key`` (one noise draw per state)."""
        if not self.noisy:
            return q, v
        if self._measured is None or self._measured[0] != key:
            c = self.conditions
            self._measured = (
                key,
                q + self._rng.normal(0.0, c.q_noise, q.shape) if c.q_noise else q,
                v + self._rng.normal(0.0, c.v_noise, v.shape) if c.v_noise else v,
            )
        return self._measured[1].copy(), self._measured[2].copy()

    def delayed(self, tau: np.ndarray) -> np.ndarray:
        """The torque applied at this tick when ``tau`` is commanded (see the module docstring)."""
        if not self._kept:
            return tau
        queue = self._queue
        if not queue:
            queue.extend(tau.copy() for _ in range(self._kept))
        queue.append(tau.copy())
        if not self._fraction:
            return queue.popleft()
        older = queue.popleft()
        return self._fraction * older + (1.0 - self._fraction) * queue[0]

    def get_state(self) -> dict[str, Any]:
        """The queue, the generator, the current measurement and the episode's draws (copies)."""
        return {
            "queue": [t.copy() for t in self._queue],
            "rng": copy.deepcopy(self._rng.bit_generator.state),
            "measured": copy.deepcopy(self._measured),
            "draws": copy.deepcopy(self.draws),
            "body_mass": self._model.body_mass[self._links].copy(),
            "body_inertia": self._model.body_inertia[self._links].copy(),
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`get_state` returned."""
        queue = [np.array(t, dtype=float) for t in state["queue"]]
        if len(queue) not in (0, self._kept):
            raise ValueError(
                f"state['conditions']['queue'] holds {len(queue)} torques; "
                f"this env's delay keeps {self._kept}"
            )
        self._queue = deque(queue)
        self._rng.bit_generator.state = copy.deepcopy(state["rng"])
        self._measured = copy.deepcopy(state["measured"])
        self.draws = copy.deepcopy(state["draws"])
        self._model.body_mass[self._links] = state["body_mass"]
        self._model.body_inertia[self._links] = state["body_inertia"]
