"""Tasks: errors, local controllers (paper gains), force task through eq. 3."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ghc_gym.controller import (
    STATIC_GAINS,
    TRACKING_GAINS,
    ForceTask,
    FrameOrientationTask,
    FramePositionTask,
    PostureTask,
)
from ghc_gym.robots import get_robot

SPEC = get_robot("kuka_lwr4")
MODEL = SPEC.robot_model("real")


def state_at(seed):
    rng = np.random.default_rng(seed)
    return MODEL.compute(rng.uniform(-0.9, 0.9, 7) * SPEC.q_limit, rng.normal(size=7)), rng


def test_paper_gains():
    assert STATIC_GAINS == (30.0, 20.0)
    assert TRACKING_GAINS == (100.0, 20.0)


@given(st.integers(0, 2**31))
def test_position_task_pd_and_axes(seed):
    state, rng = state_at(seed)
    target = rng.uniform(-0.5, 0.5, 3)
    f = state.frame("ee")
    full = FramePositionTask("ee", "ee", target).terms(state, 0.001)
    np.testing.assert_allclose(full.error, target - f.position)
    np.testing.assert_allclose(full.desired_acceleration, 30 * (target - f.position) - 20 * f.velocity[:3])
    np.testing.assert_allclose(full.jacobian, f.jacobian[:3])
    np.testing.assert_allclose(full.drift, f.jdot_v[:3])
    plane = FramePositionTask("xy", "ee", target, axes=(0, 1), kp=100, kd=20)
    vel, acc = rng.normal(size=3), rng.normal(size=3)
    plane.set_target(target, vel, acc)
    t = plane.terms(state, 0.001)
    assert t.jacobian.shape == (2, 7)
    expected = acc[:2] + 100 * (target - f.position)[:2] + 20 * (vel - f.velocity[:3])[:2]
    np.testing.assert_allclose(t.desired_acceleration, expected)


@given(st.integers(0, 2**31))
def test_orientation_task_error_is_rotation_to_target(seed):
    state, rng = state_at(seed)
    f = state.frame("ee")
    delta = rng.normal(scale=0.3, size=3)
    target = pin.exp3(delta) @ f.rotation  # a rotation of delta (world axes) away
    t = FrameOrientationTask("rot", "ee", target).terms(state, 0.001)
    np.testing.assert_allclose(t.error, delta, atol=1e-9)
    np.testing.assert_allclose(t.jacobian, f.jacobian[3:])
    np.testing.assert_allclose(t.desired_acceleration, 30 * delta - 20 * f.velocity[3:], atol=1e-8)


def test_posture_task():
    state, rng = state_at(1)
    target = rng.uniform(-1, 1, 7)
    t = PostureTask("posture", target).terms(state, 0.001)
    np.testing.assert_array_equal(t.jacobian, np.eye(7))
    np.testing.assert_allclose(t.desired_acceleration, 30 * (target - state.q) - 20 * state.v)


@given(st.integers(0, 2**31), st.floats(0.0, 40.0), st.floats(0.0, 40.0))
def test_force_task_through_inverse_operational_space_inertia(seed, desired, measured):
    state, rng = state_at(seed)
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    f = state.frame("ee")
    J = u @ f.jacobian[:3]
    lam_inv = J @ np.linalg.inv(state.mass_matrix) @ J  # eq. 3: Lambda^-1 = J M^-1 J^T
    xd = u @ f.velocity[:3]
    for in_dynamics in (True, False):
        task = ForceTask(
            "force", "ee", u, desired, kp=0.5, ki=0.0, kd_velocity=20.0, wrench_in_dynamics=in_dynamics
        )
        task.set_measured_force(measured)
        t = task.terms(state, 0.001)
        err = desired - measured
        ff = 0.0 if in_dynamics else desired  # with the wrench in the EoM only the correction
        np.testing.assert_allclose(
            t.desired_acceleration, [lam_inv * (ff + 0.5 * err) - 20 * xd], rtol=1e-9, atol=1e-9
        )
        np.testing.assert_allclose(t.jacobian, J[None, :])
        np.testing.assert_allclose(t.error, [err])


def test_force_task_sign_and_integral_windup():
    state, _ = state_at(2)
    task = ForceTask(
        "force", "ee", [0, 0, -1], desired_force=10.0, kp=0.0, ki=5.0, kd_velocity=0.0, integral_limit=3.0
    )
    task.set_measured_force(4.0)
    # Too little force: the commanded acceleration points along the pushing direction.
    assert task.terms(state, 0.001).desired_acceleration[0] > 0
    for _ in range(10000):
        task.commanded_force(0.001)
    assert np.isclose(task.ki * task.integral, 3.0)  # anti wind-up bound
    task.reset()
    assert task.integral == 0.0


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: FramePositionTask("p", "ee", [0, 0]), "3 entries"),
        (lambda: FramePositionTask("p", "ee", [0, 0, 0], axes=(0, 3)), "axes"),
        (lambda: FramePositionTask("p", "ee", [0, 0, np.nan]), "finite"),
        (lambda: FramePositionTask("p", "ee", [0, 0, 0], kp=-1), "kp"),
        (lambda: FrameOrientationTask("r", "ee", 2 * np.eye(3)), "rotation"),
        (lambda: ForceTask("f", "ee", [0, 0, 0], 1.0), "non-zero"),
        (lambda: PostureTask("", np.zeros(7)), "name"),
    ],
)
def test_task_arguments_are_validated(make, match):
    with pytest.raises(ValueError, match=match):
        make()
