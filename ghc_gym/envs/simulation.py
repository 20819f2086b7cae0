"""The MuJoCo side: a robot of the suite in a scene, stepped with joint torques."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from ghc_gym.robots import Preset, RobotSpec, get_preset, get_robot

__all__ = ["Marker", "Simulation"]

SceneBuilder = Callable[[mujoco.MjSpec], None]


@dataclass(frozen=True)
class Marker:
    """A visual marker drawn into rendered frames only (a renderer scene geom: no physics).

    Attributes:
        pos: sphere centre [m], or ``(n, 3)`` points of a polyline.
        size: sphere radius, or polyline width [m].
        rgba: colour and opacity in [0, 1].
    """

    pos: np.ndarray
    size: float
    rgba: tuple[float, float, float, float]


#: Default view: the arm, its workspace and the scene objects (table, obstacle) in frame.
DEFAULT_VIEW = {"lookat": (-0.05, 0.0, 0.5), "distance": 2.0, "azimuth": 145.0, "elevation": -20.0}


def _add_decor(spec: mujoco.MjSpec) -> None:
    """Light, a visual floor and a default camera (none of them collide)."""
    spec.worldbody.add_light(name="key", pos=[0.5, -1.0, 3.0], dir=[-0.1, 0.3, -1.0], diffuse=[0.8, 0.8, 0.8])
    spec.worldbody.add_light(
        name="fill", pos=[-1.5, 1.5, 2.0], dir=[0.5, -0.5, -0.6], diffuse=[0.3, 0.3, 0.3]
    )
    spec.worldbody.add_geom(
        name="ground",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[2.0, 2.0, 0.05],
        rgba=[0.82, 0.84, 0.86, 1.0],
        contype=0,
        conaffinity=0,
    )
    spec.worldbody.add_camera(name="front", pos=[2.2, -1.6, 1.5], xyaxes=[0.6, 0.8, 0.0, -0.3, 0.22, 0.93])
    # A plain light background for rendered frames (a skybox texture; visual only).
    spec.add_texture(
        name="background",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[1.0, 1.0, 1.0],
        rgb2=[0.9, 0.92, 0.95],
        width=64,
        height=64,
    )


def _selector(indices: list[int]) -> slice | np.ndarray:
    """A slice for consecutive indices (its reads are views, cheaper per tick), else the indices."""
    if indices == list(range(indices[0], indices[0] + len(indices))):
        return slice(int(indices[0]), int(indices[0]) + len(indices))
    return np.array(indices)


class Simulation:
    """A MuJoCo simulation of one robot of the suite.

    The preset sets gravity and the actuators' torque range (MuJoCo clips ``ctrl`` to it).

    Args:
        robot: robot name (see :data:`ghc_gym.robots.ROBOTS`) or spec.
        preset: limit preset name (``"paper"`` or ``"real"``) or object.
        scene: function adding bodies and geoms to the robot's ``mujoco.MjSpec`` (a contact
            plane, an obstacle), or None.
        timestep: simulation step [s].
    """

    def __init__(
        self,
        robot: str | RobotSpec = "kuka_lwr4",
        preset: str | Preset = "real",
        scene: SceneBuilder | None = None,
        timestep: float = 0.001,
    ) -> None:
        self.spec = get_robot(robot) if isinstance(robot, str) else robot
        self.preset = get_preset(preset) if isinstance(preset, str) else preset
        if not np.isfinite(timestep) or timestep <= 0:
            raise ValueError(f"timestep must be positive, got {timestep!r}")
        mjspec = mujoco.MjSpec.from_file(str(self.spec.mjcf_path))
        _add_decor(mjspec)
        if scene is not None:
            scene(mjspec)
        self.model = mjspec.compile()
        self.model.opt.timestep = float(timestep)
        self.model.opt.gravity[:] = self.preset.gravity
        self.limits = self.spec.limits(self.preset)
        self.n = self.spec.n_joints
        joint_ids = [self.model.joint(f"joint{j + 1}").id for j in range(self.n)]
        self._qpos = _selector([self.model.jnt_qposadr[j] for j in joint_ids])
        self._qvel = _selector([self.model.jnt_dofadr[j] for j in joint_ids])
        self._act = _selector([self.model.actuator(f"joint{j + 1}").id for j in range(self.n)])
        self.model.actuator_ctrlrange[self._act, 0] = -self.limits.tau_max
        self.model.actuator_ctrlrange[self._act, 1] = self.limits.tau_max
        self.data = mujoco.MjData(self.model)
        self._renderer: mujoco.Renderer | None = None
        self._viewer = None
        self._force6 = np.zeros(6)
        self._ids: dict[tuple[str, str], int] = {}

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

    def joint_views(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, v, qacc)`` of the robot's joints: views of MuJoCo's data (copies if not contiguous).

        To read at once, never to keep or write.
        """
        d = self.data
        return d.qpos[self._qpos], d.qvel[self._qvel], d.qacc[self._qvel]

    @property
    def qacc(self) -> np.ndarray:
        """``(n,)`` joint accelerations of the last step [rad/s^2] (a copy)."""
        return self.data.qacc[self._qvel].copy()

    @property
    def bias(self) -> np.ndarray:
        """``(n,)`` Coriolis, centrifugal and gravity torques h(q, v) [N m] (a copy)."""
        return self.data.qfrc_bias[self._qvel].copy()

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
        # A finite sum of squares means finite entries (cheaper than np.isfinite per tick).
        if tau.shape != (self.n,) or not math.isfinite(tau.dot(tau)):
            raise ValueError(f"tau must be a finite ({self.n},) array, got {tau!r}")
        self.data.ctrl[self._act] = tau
        mujoco.mj_step(self.model, self.data)

    def forward(self) -> None:
        """Recompute derived quantities after changing the state or mocap bodies by hand."""
        mujoco.mj_forward(self.model, self.data)

    def _id(self, kind: str, name: str) -> int:
        """The id of the ``kind`` (``"site"``, ``"geom"``) named ``name``, looked up once (~1 us)."""
        key = (kind, name)
        found = self._ids.get(key)
        if found is None:
            found = self._ids[key] = getattr(self.model, kind)(name).id
        return found

    def site_position(self, name: str) -> np.ndarray:
        """World position of a site [m] (a copy)."""
        return self.data.site_xpos[self._id("site", name)].copy()

    def site_jacobian(self, name: str) -> np.ndarray:
        """``(3, n)`` translational Jacobian of a site in world axes, for the robot's joints."""
        jacp = np.zeros((3, self.model.nv))
        mujoco.mj_jacSite(self.model, self.data, jacp, None, self._id("site", name))
        return jacp[:, self._qvel]

    def contact_force(self, geom: str) -> np.ndarray:
        """Total force that contacts apply *on* ``geom``, in world axes [N]."""
        gid = self._id("geom", geom)
        total = np.zeros(3)
        data = self.data
        for k in range(data.ncon):
            con = data.contact[k]
            if gid not in (con.geom1, con.geom2):
                continue
            mujoco.mj_contactForce(self.model, data, k, self._force6)
            # The force in the contact frame acts on geom2 (from geom1); rows of frame = axes.
            world = con.frame.reshape(3, 3).T @ self._force6[:3]
            total += world if con.geom2 == gid else -world
        return total

    def render(
        self,
        width: int,
        height: int,
        camera: str | mujoco.MjvCamera | None = None,
        markers: Sequence[Marker] = (),
    ) -> np.ndarray:
        """An RGB frame ``(height, width, 3)`` uint8 (needs an OpenGL backend, e.g. MUJOCO_GL=egl).

        Args:
            width: frame width [px].
            height: frame height [px].
            camera: a camera name or object; None frames the arm (:data:`DEFAULT_VIEW`).
            markers: spheres and polylines added to the rendered scene only.
        """
        if self._renderer is None or (self._renderer.width, self._renderer.height) != (width, height):
            self.close()
            self._renderer = mujoco.Renderer(self.model, height, width)
        if camera is None:
            camera = mujoco.MjvCamera()
            camera.type = mujoco.mjtCamera.mjCAMERA_FREE
            camera.lookat[:] = DEFAULT_VIEW["lookat"]
            camera.distance = DEFAULT_VIEW["distance"]
            camera.azimuth = DEFAULT_VIEW["azimuth"]
            camera.elevation = DEFAULT_VIEW["elevation"]
        self._renderer.update_scene(self.data, camera)
        scene = self._renderer.scene
        for marker in markers:
            pos = np.asarray(marker.pos, dtype=float)
            rgba = np.asarray(marker.rgba, dtype=np.float32)
            if pos.ndim == 1:
                self._add_geom(scene, mujoco.mjtGeom.mjGEOM_SPHERE, [marker.size] * 3, pos, rgba)
                continue
            for a, b in zip(pos[:-1], pos[1:], strict=True):
                geom = self._add_geom(scene, mujoco.mjtGeom.mjGEOM_CAPSULE, [0.0] * 3, a, rgba)
                if geom is not None:
                    mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, marker.size, a, b)
        return self._renderer.render()

    @staticmethod
    def _add_geom(scene: mujoco.MjvScene, kind, size, pos, rgba) -> mujoco.MjvGeom | None:
        """Append a geom to ``scene`` (None when the scene is full)."""
        if scene.ngeom >= scene.maxgeom:
            return None
        geom = scene.geoms[scene.ngeom]
        size, pos = np.asarray(size, float), np.asarray(pos, float)
        mujoco.mjv_initGeom(geom, kind, size, pos, np.eye(3).ravel(), rgba)
        geom.category = mujoco.mjtCatBit.mjCAT_DECOR
        scene.ngeom += 1
        return geom

    def show(self) -> None:
        """Show the current state in MuJoCo's viewer window (opened at the first call; needs a display)."""
        if self._viewer is None:
            import mujoco.viewer

            self._viewer = mujoco.viewer.launch_passive(self.model, self.data)
        self._viewer.sync()

    def close(self) -> None:
        """Release the renderer and the viewer."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
