"""RobotModel (Pinocchio) against MuJoCo, Jdot v against finite differences, and the MJCF files."""

import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from ghc_gym.controller import RobotModel
from ghc_gym.robots import ROBOTS, get_robot

ROBOT_NAMES = sorted(ROBOTS)


def random_states(spec, rng, count):
    for _ in range(count):
        yield rng.uniform(-spec.q_limit, spec.q_limit), rng.normal(scale=1.5, size=spec.n_joints)


@pytest.mark.parametrize("robot", ROBOT_NAMES)
@pytest.mark.parametrize("gravity", [(0, 0, -9.81), (0, 0, 0)])
def test_dynamics_and_kinematics_match_mujoco(robot, gravity, rng):
    spec = get_robot(robot)
    m = mujoco.MjModel.from_xml_path(str(spec.mjcf_path))
    m.opt.gravity[:] = gravity
    d = mujoco.MjData(m)
    model = RobotModel.from_mjcf(spec.mjcf_path, ["ee", "elbow", "flange"], gravity=gravity)
    worst = dict(M=0.0, h=0.0, pos=0.0, jac=0.0)
    for q, v in random_states(spec, rng, 50):
        d.qpos[:] = q
        d.qvel[:] = v
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        state = model.compute(q, v)
        worst["M"] = max(worst["M"], np.abs(M - state.mass_matrix).max())
        worst["h"] = max(worst["h"], np.abs(d.qfrc_bias - state.bias).max())
        for site in ("ee", "elbow", "flange"):
            sid = m.site(site).id
            jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
            mujoco.mj_jacSite(m, d, jp, jr, sid)
            f = state.frame(site)
            worst["pos"] = max(worst["pos"], np.abs(d.site_xpos[sid] - f.position).max())
            worst["jac"] = max(worst["jac"], np.abs(np.vstack([jp, jr]) - f.jacobian).max())
            np.testing.assert_allclose(d.site_xmat[sid].reshape(3, 3), f.rotation, atol=1e-9)
    assert max(worst.values()) < 1e-9, worst


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_jdot_v_is_derivative_of_jacobian_along_v(robot, rng):
    """Jdot v = d/dt (J(q) v) at constant v: central differences of J(q +- eps v) v."""
    spec = get_robot(robot)
    model = spec.robot_model("real")
    eps = 1e-6
    for q, v in random_states(spec, rng, 30):
        state = model.compute(q, v)
        for name in ("ee", "elbow"):
            jp = model.compute(q + eps * v, v).frame(name).jacobian
            jm = model.compute(q - eps * v, v).frame(name).jacobian
            fd = (jp - jm) @ v / (2 * eps)
            np.testing.assert_allclose(state.frame(name).jdot_v, fd, atol=2e-6 * (1 + np.abs(fd).max()))


def test_classical_not_spatial_acceleration(rng):
    """The linear part must include omega x v, which the spatial acceleration lacks."""
    spec = get_robot("kuka_lwr4")
    model = spec.robot_model("real")
    q, v = spec.home, np.array([1.0, 0.5, 0, 0.3, 0, 0, 0])
    f = model.compute(q, v).frame("ee")
    omega, vel = f.velocity[3:], f.velocity[:3]
    # With qdd = 0 a point rotating about the base axis has a centripetal acceleration: non-zero
    # and, for J1 alone, pointing towards the axis.
    assert np.linalg.norm(np.cross(omega, vel)) > 0.1
    f1 = model.compute(q, np.array([1.0, 0, 0, 0, 0, 0, 0])).frame("ee")
    radial = f1.position[:2]
    assert f1.jdot_v[:2] @ radial < -0.9 * np.linalg.norm(f1.jdot_v[:2]) * np.linalg.norm(radial)
    np.testing.assert_allclose(np.linalg.norm(f1.jdot_v[:3]), np.linalg.norm(radial), rtol=1e-9)


def test_unknown_frame_lists_available():
    spec = get_robot("kuka_lwr4")
    with pytest.raises(ValueError, match="available frames"):
        spec.robot_model("real", frames=("nope",))
    state = spec.robot_model("real").compute(spec.home, np.zeros(7))
    with pytest.raises(KeyError, match="tracked frames"):
        state.frame("flange")


def _inertia_tensors(path):
    for inertial in ET.parse(path).getroot().iter("inertial"):
        mass = float(inertial.get("mass"))
        if inertial.get("fullinertia"):
            xx, yy, zz, xy, xz, yz = map(float, inertial.get("fullinertia").split())
            tensor = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        else:
            tensor = np.diag(list(map(float, inertial.get("diaginertia").split())))
        yield mass, tensor


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_every_inertia_is_physically_valid(robot):
    spec = get_robot(robot)
    tensors = list(_inertia_tensors(spec.mjcf_path))
    assert len(tensors) == spec.n_joints  # every moving body has an explicit <inertial>
    for mass, tensor in tensors:
        assert mass > 0
        np.testing.assert_allclose(tensor, tensor.T)
        eig = np.linalg.eigvalsh(tensor)
        assert eig.min() > 0, eig
        for k in range(3):
            assert eig[k] <= eig.sum() - eig[k] + 1e-12, eig  # triangle inequality
    # MuJoCo's compiled bodies agree (principal moments) and the masses carry over to Pinocchio.
    m = mujoco.MjModel.from_xml_path(str(spec.mjcf_path))
    pin_model = spec.robot_model("real").model
    np.testing.assert_allclose(sorted(m.body_mass[1:]), sorted(i.mass for i in pin_model.inertias[1:]))


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_mjcf_limits_match_robot_spec(robot):
    spec = get_robot(robot)
    m = mujoco.MjModel.from_xml_path(str(spec.mjcf_path))
    np.testing.assert_allclose(m.jnt_range[:, 1], spec.q_limit, atol=1e-4)
    np.testing.assert_allclose(m.jnt_range[:, 0], -spec.q_limit, atol=1e-4)
    np.testing.assert_allclose(m.actuator_ctrlrange[:, 1], spec.tau_limit)
    assert m.opt.timestep == 0.001
    assert np.all(m.dof_damping == 0) and np.all(m.dof_frictionloss == 0) and np.all(m.dof_armature == 0)
    # Only the tool tip makes contact.
    colliding = [m.geom(g).name for g in range(m.ngeom) if m.geom_contype[g] or m.geom_conaffinity[g]]
    assert colliding == ["tool_tip"]


def test_lwr_kinematics_facts():
    """Published LWR 4+ lengths: J2 0.3105 m above the base, J4 0.40 above J2, J6 0.39 above J4."""
    spec = get_robot("kuka_lwr4")
    m = mujoco.MjModel.from_xml_path(str(spec.mjcf_path))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    z = [d.xanchor[m.joint(f"joint{k}").id][2] for k in (2, 4, 6)]
    np.testing.assert_allclose(z, [0.3105, 0.7105, 1.1005], atol=1e-12)
    np.testing.assert_allclose(d.site("flange").xpos, [0, 0, 1.1005 + 0.078], atol=1e-12)


def test_bias_alone_equals_the_full_computations_bias():
    model = get_robot("kuka_lwr4").robot_model("real")
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, v = rng.uniform(-1.5, 1.5, 7), rng.uniform(-1.0, 1.0, 7)
        np.testing.assert_allclose(model.bias(q, v), model.compute(q, v).bias, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="shape"):
        model.bias(np.zeros(6), np.zeros(7))
