"""The MuJoCo side: load a robot of the suite with a limit preset and step it with torques."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from ghc_gym.robots import Preset, RobotSpec, get_preset, get_robot

__all__ = ["Simulation"]


class Simulation:
    """A MuJoCo simulation of one robot of the suite.

    The preset sets gravity and the actuators' torque range (MuJoCo clips ``ctrl`` to it).

    Args:
        robot: robot name (see :data:`ghc_gym.robots.ROBOTS`) or spec.
        preset: limit preset name (``"paper"`` or ``"real"``) or object.
        xml: MJCF text or path to load instead of the robot's own file (a scene that includes the
            robot's bodies, joints, sites and actuators under the same names).
        timestep: simulation step [s].
    """

    def __init__(
        self,
        robot: str | RobotSpec = "kuka_lwr4",
        preset: str | Preset = "real",
        xml: str | Path | None = None,
        timestep: float = 0.001,
    ) -> None:
        self.spec = get_robot(robot) if isinstance(robot, str) else robot
        self.preset = get_preset(preset) if isinstance(preset, str) else preset
        if xml is None:
            self.model = mujoco.MjModel.from_xml_path(str(self.spec.mjcf_path))
        elif isinstance(xml, Path):
            self.model = mujoco.MjModel.from_xml_path(str(xml))
        else:
            self.model = mujoco.MjModel.from_xml_string(xml)
        if not np.isfinite(timestep) or timestep <= 0:
            raise ValueError(f"timestep must be positive, got {timestep!r}")
        self.model.opt.timestep = float(timestep)
        self.model.opt.gravity[:] = self.preset.gravity
        self.limits = self.spec.limits(self.preset)
        self.n = self.spec.n_joints
        joint_ids = [self.model.joint(f"joint{j + 1}").id for j in range(self.n)]
        self._qpos = np.array([self.model.jnt_qposadr[j] for j in joint_ids])
        self._qvel = np.array([self.model.jnt_dofadr[j] for j in joint_ids])
        self._act = np.array([self.model.actuator(f"joint{j + 1}").id for j in range(self.n)])
        self.model.actuator_ctrlrange[self._act, 0] = -self.limits.tau_max
        self.model.actuator_ctrlrange[self._act, 1] = self.limits.tau_max
        self.data = mujoco.MjData(self.model)

    @property
    def dt(self) -> float:
        """Simulation step [s]."""
        return float(self.model.opt.timestep)

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    @property
    def q(self) -> np.ndarray:
        """``(n,)`` joint positions [rad] (a copy)."""
        return self.data.qpos[self._qpos].copy()

    @property
    def v(self) -> np.ndarray:
        """``(n,)`` joint velocities [rad/s] (a copy)."""
        return self.data.qvel[self._qvel].copy()

    def reset(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        """Reset the robot to ``q`` (and ``v``, zero by default) at time 0."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self._qpos] = q
        self.data.qvel[self._qvel] = 0.0 if v is None else v
        mujoco.mj_forward(self.model, self.data)

    def step(self, tau: np.ndarray) -> None:
        """Apply joint torques ``tau`` [N m] for one step.

        Raises:
            ValueError: ``tau`` has the wrong shape or is not finite (never sent to MuJoCo).
        """
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (self.n,) or not np.all(np.isfinite(tau)):
            raise ValueError(f"tau must be a finite ({self.n},) array, got {tau!r}")
        self.data.ctrl[self._act] = tau
        mujoco.mj_step(self.model, self.data)

    def site_position(self, name: str) -> np.ndarray:
        """World position of a site [m] (a copy)."""
        return self.data.site(name).xpos.copy()
