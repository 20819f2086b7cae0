"""The robots ghc_gym ships (MJCF files in ``ghc_gym/assets``) and their limit presets.

Presets:

* ``"paper"``: gravity off, ``|v| <= 1.2 rad/s`` and ``|tau| <= 1.5 N m`` on every joint (the
  paper's Fig. 8). These limits cannot hold an LWR against gravity, so the paper's experiments were
  evidently run without it. Braking deceleration near position limits: 1 rad/s^2.
* ``"real"``: gravity on (9.81 m/s^2), the datasheet velocity and torque limits. Braking
  deceleration: 10 rad/s^2.
"""

from __future__ import annotations

import sysconfig
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from ghc_gym.controller.limits import JointLimits
from ghc_gym.controller.model import RobotModel

__all__ = [
    "ICUB_FRAMES",
    "KUKA_FRAMES",
    "MODEL_ROBOTS",
    "PRESETS",
    "ROBOTS",
    "ModelRobot",
    "Preset",
    "RobotSpec",
    "get_preset",
    "get_robot",
    "icub",
    "icub_urdf",
    "kuka",
]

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


# ------------------------------------------------ robots as Pinocchio models only (no MJCF scene)
#: The KUKA frames the random problems and timings put Cartesian tasks on, in task order.
KUKA_FRAMES = ("ee", "elbow", "link6", "link3")
#: The iCub frames, in task order.
ICUB_FRAMES = ("r_hand", "l_hand", "head", "r_foot", "l_foot", "chest")


@dataclass
class ModelRobot:
    """A robot as a Pinocchio model only (the timing and random problems): model, limits, frames.

    Attributes:
        name: identifier (``"kuka"``, ``"icub"``).
        label: human-readable name.
        pin_model: Pinocchio model (with its gravity), used both by the controller and the simulation.
        limits: joint limits (also used for the ``"all"`` limit case and the fallback torque clipping).
        q0: ``(n,)`` start posture [rad].
        frames: Cartesian task frames, in task (priority) order.
        cartesian_range: half-width [rad] per joint, around ``q0``, of the postures defining the
            Cartesian targets.
        preset: the limit preset (``"paper"``, ``"real"``) for the KUKA, None for the iCub.
    """

    name: str
    label: str
    pin_model: pin.Model
    limits: JointLimits
    q0: np.ndarray
    frames: tuple[str, ...]
    cartesian_range: float
    preset: str | None = None

    def robot_model(self, n_cart: int) -> RobotModel:
        """A RobotModel tracking only the frames of the first ``n_cart`` Cartesian tasks.

        Args:
            n_cart: number of Cartesian tasks.

        Returns:
            The controller's model of the robot.
        """
        return RobotModel(self.pin_model, frames=self.frames[:n_cart])


def kuka(preset: str = "real") -> ModelRobot:
    """The KUKA LWR 4+ (7 DoF) of ``ghc_gym.robots``, starting from its ``home`` posture.

    Args:
        preset: ``"real"`` (gravity, datasheet limits) or ``"paper"`` (no gravity, the paper's
            1.2 rad/s and 1.5 N m bounds).

    Returns:
        The robot, with the frames :data:`KUKA_FRAMES`.
    """
    spec = get_robot("kuka_lwr4")
    model = spec.robot_model(preset, frames=KUKA_FRAMES)
    return ModelRobot(
        name="kuka",
        label="KUKA LWR 4+ (7 DoF)",
        pin_model=model.model,
        limits=spec.limits(preset),
        q0=spec.home.copy(),
        frames=KUKA_FRAMES,
        cartesian_range=0.1,
        preset=preset,
    )


def icub_urdf() -> Path:
    """The iCub URDF of example-robot-data, next to the installed Pinocchio.

    Returns:
        Path of ``icub_description/robots/icub.urdf``.

    Raises:
        FileNotFoundError: example-robot-data is not installed.
    """
    candidates = [Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix"]
    candidates += [p for p in Path(pin.__file__).resolve().parents if p.name == "cmeel.prefix"]
    for prefix in candidates:
        path = prefix / "share" / "example-robot-data" / "robots" / "icub_description" / "robots"
        path = path / "icub.urdf"
        if path.is_file():
            return path
    raise FileNotFoundError("icub.urdf of example-robot-data not found; pip install example-robot-data")


def icub() -> ModelRobot:
    """The fixed-base iCub (32 DoF, gravity -9.81 z) of example-robot-data, from mid-range joints.

    The URDF limits are sanitised: a joint without a finite, non-empty position range gets +-pi, a
    missing (non-finite or zero) velocity limit 5 rad/s, a missing torque limit 50 N m. With
    example-robot-data 6.0 none of these replacements is triggered; note that its velocity limits are
    a uniform 100 rad/s placeholder (kept), so only the torque and braking-distance rows can bind, and
    that its wrist torque limits are small (0.45-0.65 N m). Braking deceleration: 10 rad/s^2.

    Returns:
        The robot, with the frames :data:`ICUB_FRAMES`.

    Raises:
        FileNotFoundError: example-robot-data is not installed.
    """
    model = pin.buildModelFromUrdf(str(icub_urdf()))  # fixed base, nq = nv = 32, gravity -9.81 z
    lo = np.array(model.lowerPositionLimit, dtype=float)
    hi = np.array(model.upperPositionLimit, dtype=float)
    bad = ~(np.isfinite(lo) & np.isfinite(hi) & (hi > lo))
    lo[bad], hi[bad] = -np.pi, np.pi
    v_max = np.array(model.velocityLimit, dtype=float)
    v_max[~np.isfinite(v_max) | (v_max <= 0)] = 5.0
    tau_max = np.array(model.effortLimit, dtype=float)
    tau_max[~np.isfinite(tau_max) | (tau_max <= 0)] = 50.0
    limits = JointLimits(q_min=lo, q_max=hi, v_max=v_max, tau_max=tau_max, braking_acceleration=10.0)
    return ModelRobot(
        name="icub",
        label="iCub fixed base (32 DoF)",
        pin_model=model,
        limits=limits,
        q0=0.5 * (lo + hi),
        frames=ICUB_FRAMES,
        cartesian_range=0.1,
    )


#: The Pinocchio-only robots by name (benchmarks and the paper's timing experiment).
MODEL_ROBOTS: dict[str, Callable[[], ModelRobot]] = {"kuka": lambda: kuka("real"), "icub": lambda: icub()}
