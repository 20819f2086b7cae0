"""Rigid-body model of the robot on Pinocchio: arrays in, arrays out.

The model is built from the same MJCF file that MuJoCo simulates, so both agree on kinematics and
inertia. Conventions:

* Equation of motion: ``M(q) qdd + h(q, v) = tau + J_c(q)^T w`` with ``h`` the Coriolis,
  centrifugal and gravity torques [N m] and ``w`` the wrench the environment applies to the robot.
* Frame Jacobians are ``(6, n)`` in the ``LOCAL_WORLD_ALIGNED`` convention: rows 0-2 map joint
  velocities to the linear velocity of the frame origin in world axes [m/s], rows 3-5 to its angular
  velocity in world axes [rad/s].
* ``jdot_v`` is the frame's *classical* acceleration at zero joint acceleration, i.e. ``Jdot v``
  such that ``xdd = J qdd + Jdot v`` for the frame origin's linear acceleration (not the linear part
  of the spatial acceleration, which lacks the ``omega x v`` term).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

__all__ = ["FrameState", "RobotModel", "RobotState"]


@dataclass(frozen=True)
class FrameState:
    """Kinematics of one frame at a given state.

    Attributes:
        position: ``(3,)`` origin in the world frame [m].
        rotation: ``(3, 3)`` orientation, frame axes in world coordinates.
        jacobian: ``(6, n)`` linear (rows 0-2) and angular (rows 3-5) Jacobian, world axes.
        jdot_v: ``(6,)`` classical acceleration of the frame at zero joint acceleration
            [m/s^2, rad/s^2].
        velocity: ``(6,)`` linear and angular velocity of the frame, world axes [m/s, rad/s].
    """

    position: np.ndarray
    rotation: np.ndarray
    jacobian: np.ndarray
    jdot_v: np.ndarray
    velocity: np.ndarray


@dataclass(frozen=True)
class RobotState:
    """Everything the controller needs about the robot at one instant.

    Attributes:
        q: ``(n,)`` joint positions [rad].
        v: ``(n,)`` joint velocities [rad/s].
        mass_matrix: ``(n, n)`` joint-space inertia M(q) [kg m^2].
        bias: ``(n,)`` h(q, v), Coriolis, centrifugal and gravity torques [N m].
        frames: kinematics of the model's tracked frames, by name.
    """

    q: np.ndarray
    v: np.ndarray
    mass_matrix: np.ndarray
    bias: np.ndarray
    frames: dict[str, FrameState] = field(default_factory=dict)

    def frame(self, name: str) -> FrameState:
        """Return the kinematics of a tracked frame.

        Args:
            name: frame (MJCF site or body) name.

        Raises:
            KeyError: if the frame is not tracked; the message lists the tracked frames.
        """
        try:
            return self.frames[name]
        except KeyError:
            raise KeyError(
                f"frame {name!r} is not tracked by this RobotModel; tracked frames: {sorted(self.frames)}"
            ) from None


class RobotModel:
    """Joint-space dynamics and frame kinematics of a fixed-base robot (Pinocchio).

    Args:
        model: a Pinocchio model.
        frames: names of the frames whose kinematics :meth:`compute` returns (MJCF sites and
            bodies become Pinocchio frames).

    Raises:
        ValueError: if a frame name is unknown (the message lists the available frames).
    """

    def __init__(self, model: pin.Model, frames: Sequence[str] = ()) -> None:
        self.model = model
        self.data = model.createData()
        self.nq = model.nq
        self.nv = model.nv
        if self.nq != self.nv:
            raise ValueError(
                f"RobotModel supports joints with nq == nv only (revolute/prismatic); got "
                f"nq={self.nq}, nv={self.nv}"
            )
        self.joint_names: tuple[str, ...] = tuple(model.names[1:])
        self._frame_ids: dict[str, int] = {}
        available = [f.name for f in model.frames]
        for name in frames:
            if not model.existFrame(name):
                raise ValueError(f"unknown frame {name!r}; available frames: {available}")
            self._frame_ids[name] = model.getFrameId(name)
        self._zero = np.zeros(self.nv)
        # M's entries in row-major order, each taken from the upper triangle (which crba fills)
        # of the column-major (Fortran-order) flattening of ``data.M``.
        rows, cols = np.indices((self.nv, self.nv)).reshape(2, -1)
        self._symmetric = np.maximum(rows, cols) * self.nv + np.minimum(rows, cols)
        self._fresh_results = self._bindings_return_fresh_results()

    def _bindings_return_fresh_results(self) -> bool:
        """Whether ``pin.crba`` returns a new, symmetric M and ``pin.nonLinearEffects`` a new h.

        Then :meth:`compute` keeps those arrays as they are. Checked once on two configurations
        (a binding that filled the upper triangle only would leave the lower one zero, then stale).
        """
        model, data = self.model, self.data
        rng = np.random.default_rng(0)
        for _ in range(2):
            q = rng.uniform(-1.0, 1.0, self.nq)
            mass = pin.crba(model, data, q)
            bias = pin.nonLinearEffects(model, data, q, rng.normal(size=self.nv))
            if not (isinstance(mass, np.ndarray) and isinstance(bias, np.ndarray)):
                return False
            if np.shares_memory(mass, data.M) or np.shares_memory(bias, data.nle):
                return False
            if not np.array_equal(mass, mass.T) or not np.array_equal(
                mass, np.triu(data.M) + np.triu(data.M, 1).T
            ):
                return False
        return True

    @classmethod
    def from_mjcf(
        cls,
        path: str | Path,
        frames: Sequence[str] = (),
        gravity: Sequence[float] | np.ndarray = (0.0, 0.0, -9.81),
    ) -> RobotModel:
        """Build the model from an MJCF file.

        Args:
            path: MJCF file.
            frames: frames to track (see :class:`RobotModel`).
            gravity: ``(3,)`` gravity vector [m/s^2]; ``(0, 0, 0)`` for a gravity-free model.
        """
        model = pin.buildModelFromMJCF(str(path))
        g = np.asarray(gravity, dtype=float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ValueError(f"gravity must be a finite 3-vector, got {gravity!r}")
        model.gravity.linear = g
        return cls(model, frames)

    @property
    def frame_names(self) -> tuple[str, ...]:
        """Names of the tracked frames."""
        return tuple(self._frame_ids)

    @property
    def gravity(self) -> np.ndarray:
        """``(3,)`` gravity vector of the model [m/s^2]."""
        return np.array(self.model.gravity.linear)

    def bias(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``(n,)`` h(q, v), Coriolis, centrifugal and gravity torques [N m] (no kinematics; a copy)."""
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        if q.shape != (self.nq,) or v.shape != (self.nv,):
            raise ValueError(f"q and v must have shape ({self.nq},); got {q.shape} and {v.shape}")
        return np.array(pin.nonLinearEffects(self.model, self.data, q, v))

    def compute(self, q: np.ndarray, v: np.ndarray) -> RobotState:
        """Compute M(q), h(q, v) and the tracked frames' kinematics.

        Args:
            q: ``(n,)`` joint positions [rad].
            v: ``(n,)`` joint velocities [rad/s].

        Returns:
            The robot state; all arrays are fresh copies.
        """
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        if q.shape != (self.nq,) or v.shape != (self.nv,):
            raise ValueError(f"q and v must have shape ({self.nq},); got {q.shape} and {v.shape}")
        model, data = self.model, self.data
        # The minimal set of algorithms (computeAllTerms does more): M, h, then the kinematics
        # with zero joint acceleration, so that the frame accelerations are Jdot v.
        # forwardKinematics runs last so that the placements, velocities and accelerations that
        # the frame queries read are its own.
        mass = pin.crba(model, data, q)
        bias = pin.nonLinearEffects(model, data, q, v)
        if not self._fresh_results:
            mass = data.M.reshape(-1, order="F").take(self._symmetric).reshape(self.nv, self.nv)
            bias = data.nle.copy()
        pin.forwardKinematics(model, data, q, v, self._zero)
        pin.computeJointJacobians(model, data)
        frames: dict[str, FrameState] = {}
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for name, fid in self._frame_ids.items():
            # The tracked frames' placements only (the frame queries below read them).
            pose = pin.updateFramePlacement(model, data, fid).homogeneous  # a new (4, 4) array
            jacobian = pin.getFrameJacobian(model, data, fid, lwa)  # a new array
            # The motion is kept in a variable: ``.vector`` is a view into it, copied here.
            acc = pin.getFrameClassicalAcceleration(model, data, fid, lwa)
            frames[name] = FrameState(
                position=pose[:3, 3],
                rotation=pose[:3, :3],
                jacobian=jacobian,
                jdot_v=acc.vector.copy(),  # [linear; angular]
                velocity=jacobian.dot(v),  # the frame's velocity, as getFrameVelocity
            )
        return RobotState(q=q.copy(), v=v.copy(), mass_matrix=mass, bias=bias, frames=frames)
