"""The robots ghc_gym ships (MJCF files in ``ghc_gym/assets``) and their limit presets.

Presets:

* ``"paper"``: gravity off, ``|v| <= 1.2 rad/s`` and ``|tau| <= 1.5 N m`` on every joint (the
  paper's Fig. 8). These limits cannot hold an LWR against gravity, so the paper's experiments were
  evidently run without it. Braking deceleration near position limits: 1 rad/s^2.
* ``"real"``: gravity on (9.81 m/s^2), the datasheet velocity and torque limits. Braking
  deceleration: 10 rad/s^2.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from ghc_gym.controller.limits import JointLimits
from ghc_gym.controller.model import RobotModel

__all__ = ["PRESETS", "ROBOTS", "Preset", "RobotSpec", "get_preset", "get_robot"]

_DEG = np.pi / 180.0


@dataclass(frozen=True)
class RobotSpec:
    """A robot of the suite.

    Attributes:
        name: identifier (``"kuka_lwr4"``, ``"kuka_iiwa14"``).
        mjcf: file name in ``ghc_gym/assets``.
        ee_site: tool-point site.
        elbow_site: site at joint 4.
        q_limit: ``(n,)`` symmetric position limits [rad] (datasheet).
        v_limit: ``(n,)`` velocity limits [rad/s] (datasheet).
        tau_limit: ``(n,)`` torque limits [N m] (datasheet).
        home: ``(n,)`` a comfortable bent posture [rad], away from singularities.
    """

    name: str
    mjcf: str
    ee_site: str
    elbow_site: str
    q_limit: np.ndarray
    v_limit: np.ndarray
    tau_limit: np.ndarray
    home: np.ndarray

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return self.q_limit.size

    @property
    def mjcf_path(self) -> Path:
        """Absolute path of the MJCF file."""
        return Path(str(resources.files("ghc_gym") / "assets" / self.mjcf))

    def robot_model(self, preset: str | Preset = "real", frames: tuple[str, ...] | None = None) -> RobotModel:
        """Pinocchio model from the MJCF with the preset's gravity.

        Args:
            preset: preset name or object.
            frames: frames to track; the ee and elbow sites by default.
        """
        p = get_preset(preset) if isinstance(preset, str) else preset
        frames = (self.ee_site, self.elbow_site) if frames is None else frames
        return RobotModel.from_mjcf(self.mjcf_path, frames, gravity=p.gravity)

    def limits(self, preset: str | Preset = "real") -> JointLimits:
        """Joint limits of the preset."""
        p = get_preset(preset) if isinstance(preset, str) else preset
        v = self.v_limit if p.v_max is None else np.full(self.n_joints, p.v_max)
        tau = self.tau_limit if p.tau_max is None else np.full(self.n_joints, p.tau_max)
        return JointLimits(
            q_min=-self.q_limit,
            q_max=self.q_limit,
            v_max=v,
            tau_max=tau,
            braking_acceleration=np.full(self.n_joints, p.braking_acceleration),
        )


@dataclass(frozen=True)
class Preset:
    """Gravity and limits used together.

    Attributes:
        name: ``"paper"`` or ``"real"``.
        gravity: ``(3,)`` gravity vector [m/s^2].
        v_max: velocity bound for every joint [rad/s], or None for the datasheet values.
        tau_max: torque bound for every joint [N m], or None for the datasheet values.
        braking_acceleration: deceleration assumed near position limits [rad/s^2].
    """

    name: str
    gravity: tuple[float, float, float]
    v_max: float | None
    tau_max: float | None
    braking_acceleration: float


PRESETS: dict[str, Preset] = {
    "paper": Preset("paper", (0.0, 0.0, 0.0), 1.2, 1.5, 1.0),
    "real": Preset("real", (0.0, 0.0, -9.81), None, None, 10.0),
}

ROBOTS: dict[str, RobotSpec] = {
    "kuka_lwr4": RobotSpec(
        name="kuka_lwr4",
        mjcf="kuka_lwr4.xml",
        ee_site="ee",
        elbow_site="elbow",
        q_limit=np.array([170, 120, 170, 120, 170, 120, 170]) * _DEG,
        v_limit=np.array([110, 110, 128, 128, 204, 184, 184]) * _DEG,
        tau_limit=np.array([176.0, 176.0, 100.0, 100.0, 100.0, 38.0, 38.0]),
        home=np.array([0.0, 0.6, 0.0, -1.4, 0.0, 0.8, 0.0]),
    ),
    "kuka_iiwa14": RobotSpec(
        name="kuka_iiwa14",
        mjcf="kuka_iiwa14.xml",
        ee_site="ee",
        elbow_site="elbow",
        q_limit=np.array([170, 120, 170, 120, 170, 120, 175]) * _DEG,
        v_limit=np.array([85, 85, 100, 75, 130, 135, 135]) * _DEG,
        tau_limit=np.array([320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0]),
        home=np.array([0.0, 0.6, 0.0, -1.4, 0.0, 0.8, 0.0]),
    ),
}


def get_robot(name: str) -> RobotSpec:
    """Look a robot up by name (raises ValueError listing the known robots)."""
    try:
        return ROBOTS[name]
    except KeyError:
        raise ValueError(f"unknown robot {name!r}; choose from {sorted(ROBOTS)}") from None


def get_preset(name: str) -> Preset:
    """Look a preset up by name (raises ValueError listing the known presets)."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown preset {name!r}; choose from {sorted(PRESETS)}") from None
