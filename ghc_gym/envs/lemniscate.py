"""``ghc_gym/KukaLemniscate-v1``: the end effector tracks a lemniscate; elbow and posture compete."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ghc_gym.controller import TRACKING_GAINS, FramePositionTask, Task
from ghc_gym.envs.priority_switch import KukaPrioritySwitchEnv
from ghc_gym.envs.simulation import Marker
from ghc_gym.envs.validation import check_real, check_vector

__all__ = ["KukaLemniscateEnv", "lemniscate"]

#: Largest half-width of the lemniscate [m] (the arm reaches about 1.2 m).
MAX_SIZE = 1.0
#: Fewest control ticks per orbit (a faster figure is aliased by the control rate).
MIN_TICKS_PER_ORBIT = 100


def _unit_lemniscate(s: float) -> tuple[float, float, float, float, float, float]:
    """``(y, z, dy, dz, ddy, ddz)`` of the unit lemniscate at ``s`` (derivatives in ``s``)."""
    sn, cs = math.sin(s), math.cos(s)  # floats: a tenth of numpy scalars' cost, the same values
    den = 1.0 + sn * sn
    y, z = cs / den, sn * cs / den
    # Derivatives with respect to s (closed form).
    dden = 2 * sn * cs
    dy = (-sn * den - cs * dden) / den**2
    dz = ((cs * cs - sn * sn) * den - sn * cs * dden) / den**2
    ddden = 2 * (cs * cs - sn * sn)
    ddy = (
        (-cs * den - sn * dden - (-sn * dden + cs * ddden)) * den - (-sn * den - cs * dden) * 2 * dden
    ) / den**3
    num_z = (cs * cs - sn * sn) * den - sn * cs * dden
    dnum_z = -4 * sn * cs * den + (cs * cs - sn * sn) * dden - (cs * cs - sn * sn) * dden - sn * cs * ddden
    ddz = (dnum_z * den - num_z * 2 * dden) / den**3
    return y, z, dy, dz, ddy, ddz


def lemniscate(
    t: float, center: np.ndarray, size: float, period: float = 2 * np.pi
) -> tuple[np.ndarray, ...]:
    """Lemniscate of Bernoulli in the vertical y-z plane through ``center``.

    ``p(s) = center + size * (0, cos s, sin s cos s) / (1 + sin^2 s)`` with ``s = 2 pi t / period``.

    Returns:
        Position [m], velocity [m/s] and acceleration [m/s^2], each ``(3,)``.
    """
    pos, vel, acc = np.empty(3), np.empty(3), np.empty(3)
    _lemniscate_into(t, np.asarray(center, dtype=float), size, period, pos, vel, acc)
    return pos, vel, acc


def _lemniscate_into(
    t: float,
    center: np.ndarray,
    size: float,
    period: float,
    pos: np.ndarray,
    vel: np.ndarray,
    acc: np.ndarray,
) -> None:
    """Write :func:`lemniscate`'s position, velocity and acceleration into ``pos``, ``vel``, ``acc``."""
    w = 2 * np.pi / period
    y, z, dy, dz, ddy, ddz = _unit_lemniscate(w * t)
    cx, cy, cz = center.tolist()
    sv, sa = size * w, size * w * w  # the chain rule
    pos[0], pos[1], pos[2] = cx, cy + size * y, cz + size * z
    vel[0], vel[1], vel[2] = 0.0, sv * dy, sv * dz
    acc[0], acc[1], acc[2] = 0.0, sa * ddy, sa * ddz


class KukaLemniscateEnv(KukaPrioritySwitchEnv):
    """The end effector tracks a lemniscate of orbital period 2 pi s (paper, section 6.1, Fig. 6).

    **Tasks.** As in :class:`~ghc_gym.envs.priority_switch.KukaPrioritySwitchEnv`, but task 1
    ``ee`` tracks ``lemniscate(t)`` (feed-forward velocity and acceleration, kp = 100, kd = 20):
    a lemniscate of Bernoulli in the vertical plane x = 0.45 m, centred at (0.45, 0, 0.6) m,
    half-width ``size`` = 0.2 m. The elbow target and the posture target are static and compete
    with it (``targets="paper"``: as in the priority-switching env; ``"random"``: drawn the same way).
    Under the default ``preset="paper"`` (|v| <= 1.2 rad/s, |tau| <= 1.5 N m, no gravity) the limits
    bind.

    **Reward and phases.** As in the priority-switching env (phase weights from the paper's
    schedule by default), with the end-effector error scale 0.02 m. The observation's end-effector
    target is the current point of the lemniscate.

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

    **Episode end.** Truncated after 2500 steps (50 s, eight orbits; ``-v2``: 500 steps of 0.1 s);
    unsafe states terminate, failures truncate early; an early end pays ``failure_penalty`` = -10 x
    the episode's step limit (:attr:`episode_limit`; -25000 with the defaults).

    **Arguments.** Those of the priority-switching env (``error_scales`` default
    (0.02, 0.1, 1.0)), plus ``center`` [m], ``size`` [m] (in (0, 1]) and ``period`` [s] (at
    least 100 control ticks). Reset targets: ``elbow`` and ``posture`` (the end effector's
    follows the lemniscate).

    **Version history.** ``-v2`` (current): the learning set-up of every ``-v2`` id
    (:class:`~ghc_gym.envs.base.GHCEnv`, **Versions**); 500 steps (50 s, as before). ``-v1``: the
    class defaults. ``-v0``: first release (see **Versions**).
    """

    def __init__(
        self,
        *,
        center: tuple[float, float, float] = (0.45, 0.0, 0.6),
        size: float = 0.2,
        period: float = 2 * np.pi,
        error_scales: tuple[float, float, float] = (0.02, 0.1, 1.0),
        **kwargs: Any,
    ) -> None:
        self.center = check_vector("center", center, 3, unit="m")
        self.size = check_real("size", size, low=0.0, low_open=True, high=MAX_SIZE, unit="m")
        self.period = check_real("period", period, low=0.0, low_open=True, unit="s")
        super().__init__(error_scales=error_scales, **kwargs)
        if self.period < MIN_TICKS_PER_ORBIT * self.sim.dt:
            raise ValueError(
                f"period must span at least {MIN_TICKS_PER_ORBIT} control ticks "
                f"({MIN_TICKS_PER_ORBIT * self.sim.dt:g} s at timestep {self.sim.dt:g} s), got {period!r}"
            )

    def _settable_targets(self) -> dict[str, int]:
        """The end-effector target follows the lemniscate: only elbow and posture may be set."""
        targets = super()._settable_targets()
        del targets["ee"]
        return targets

    def _make_tasks(self) -> list[Task]:
        tasks = super()._make_tasks()
        kp, kd = TRACKING_GAINS
        self._ee_task = FramePositionTask("ee", self.robot.ee_site, self.center, kp=kp, kd=kd)
        return [self._ee_task, *tasks[1:]]

    def _render_markers(self) -> list[Marker]:
        ts = np.linspace(0.0, self.period, 121)
        path = np.array([lemniscate(t, self.center, self.size, self.period)[0] for t in ts])
        return [Marker(path, 0.004, (0.2, 0.4, 0.9, 0.8)), *super()._render_markers()]

    def _before_tick(self) -> None:
        # In place into the task's own target arrays (set_target's copies and checks cost ~8 us per
        # tick): finite by construction, as the time, center, size and period are.
        task = self._ee_task
        _lemniscate_into(
            self.time,
            self.center,
            self.size,
            self.period,
            task.target,
            task.target_velocity,
            task.target_acceleration,
        )
