"""Reference-engine parts against plain formulas, and the controller API around both engines.

The model against Pinocchio's ``computeAllTerms``, the velocity bounds against the general
braking-distance formula, priority-matrix checks, pickling and solver options.
"""

import copy
import pickle

import numpy as np
import pinocchio as pin
import pytest
from helpers import SPEC, controller, three_tasks
from hypothesis import given
from hypothesis import strategies as st

from ghc_gym.controller import (
    JointLimits,
    QPSolveError,
    make_controller,
    next_velocity_bounds,
    parse_hierarchy,
    validate_alpha,
)
from ghc_gym.controller.limits import VelocityBounds
from ghc_gym.robots import ROBOTS, get_robot

seeds = st.integers(0, 2**32 - 1)


def reference_model_compute(model, q, v):
    """RobotModel.compute as it was: computeAllTerms, then kinematics at zero acceleration."""
    m, d = model.model, model.data
    pin.computeAllTerms(m, d, q, v)
    mass = np.triu(d.M)
    mass = mass + np.triu(mass, 1).T
    bias = np.array(d.nle)
    pin.forwardKinematics(m, d, q, v, np.zeros(model.nv))
    pin.updateFramePlacements(m, d)
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    frames = {}
    for name, fid in model._frame_ids.items():
        placement = d.oMf[fid]
        acc = pin.getFrameClassicalAcceleration(m, d, fid, lwa)
        vel = pin.getFrameVelocity(m, d, fid, lwa)
        frames[name] = dict(
            position=np.array(placement.translation),
            rotation=np.array(placement.rotation),
            jacobian=np.array(pin.getFrameJacobian(m, d, fid, lwa)),
            jdot_v=np.concatenate([acc.linear, acc.angular]),
            velocity=np.concatenate([vel.linear, vel.angular]),
        )
    return mass, bias, frames


def reference_bounds(limits, q, v):
    n = limits.n
    inf = np.full(n, np.inf)
    upper_v = limits.v_max if limits.velocity else inf
    lower_v = -limits.v_max if limits.velocity else -inf
    if limits.position:
        a = limits.braking_acceleration
        upper_p = np.sqrt(2.0 * a * np.maximum(limits.q_max - q, 0.0))
        lower_p = -np.sqrt(2.0 * a * np.maximum(q - limits.q_min, 0.0))
    else:
        upper_p, lower_p = inf, -inf
    return VelocityBounds(
        lower=np.maximum(lower_v, lower_p),
        upper=np.minimum(upper_v, upper_p),
        upper_is_position=upper_p < upper_v,
        lower_is_position=lower_p > lower_v,
    )


def random_state(rng, ctrl, q_scale=0.95, v_scale=0.9):
    """Near the limits: positions over most of the range, velocities up to ``v_scale v_max``."""
    q = rng.uniform(-q_scale, q_scale, 7) * SPEC.q_limit
    v_max = (ctrl.limits if ctrl.limits is not None else SPEC.limits("paper")).v_max
    v = rng.uniform(-v_scale, v_scale, 7) * v_max
    return q, v


def random_limits(rng, n=7):
    q_max = rng.uniform(0.5, 3.0, n)
    return JointLimits(
        q_min=-rng.uniform(0.5, 3.0, n),
        q_max=q_max,
        v_max=rng.uniform(0.5, 3.0, n),
        tau_max=rng.uniform(1.0, 50.0, n),
        braking_acceleration=rng.uniform(1.0, 20.0, n),
        position=bool(rng.random() < 0.8),
        velocity=bool(rng.random() < 0.8),
        torque=bool(rng.random() < 0.8),
    )


# ---------------------------------------------------------------------- model
@pytest.mark.parametrize("fresh", [True, False], ids=["bindings-results", "data-copies"])
@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_model_equals_compute_all_terms(robot, fresh, rng):
    spec = get_robot(robot)
    model = spec.robot_model("real", frames=("ee", "elbow", "flange"))
    if not fresh:  # the path for Pinocchio bindings that return views or half-filled matrices
        model._fresh_results = False
    for _ in range(30):
        q = rng.uniform(-spec.q_limit, spec.q_limit)
        v = rng.normal(scale=1.5, size=spec.n_joints)
        state = model.compute(q, v)
        mass, bias, frames = reference_model_compute(model, q, v)
        np.testing.assert_allclose(state.mass_matrix, mass, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(state.mass_matrix, state.mass_matrix.T)
        np.testing.assert_allclose(state.bias, bias, rtol=0, atol=1e-12)
        for name, ref in frames.items():
            for field, value in ref.items():
                np.testing.assert_allclose(getattr(state.frame(name), field), value, atol=1e-12)
    # Fresh arrays: a later compute() leaves an earlier state alone.
    before = copy.deepcopy(state)
    model.compute(rng.uniform(-spec.q_limit, spec.q_limit), rng.normal(size=spec.n_joints))
    np.testing.assert_array_equal(state.mass_matrix, before.mass_matrix)
    np.testing.assert_array_equal(state.frame("ee").jdot_v, before.frame("ee").jdot_v)
    np.testing.assert_array_equal(state.frame("ee").position, before.frame("ee").position)


# ---------------------------------------------------------------------- limits, alpha
@given(seed=seeds)
def test_velocity_bounds_equal_general_formula(seed):
    rng = np.random.default_rng(seed)
    limits = random_limits(rng)
    for _ in range(5):
        q = rng.uniform(1.2 * limits.q_min, 1.2 * limits.q_max)  # past the limits too
        v = rng.normal(size=7)
        fast, ref = next_velocity_bounds(limits, q, v), reference_bounds(limits, q, v)
        for name in ("lower", "upper", "upper_is_position", "lower_is_position"):
            np.testing.assert_array_equal(getattr(fast, name), getattr(ref, name), err_msg=name)


def test_validate_alpha_fast_check_keeps_errors():
    a = parse_hierarchy("1>2>3", 3)
    out = validate_alpha(a, 3)
    np.testing.assert_array_equal(out, a)
    assert out is not a
    for bad, match in [
        (np.full((3, 3), np.nan), "NaN"),
        (np.full((3, 3), np.inf), "NaN or infinite"),
        (-a - 0.1, r"\[0, 1\]"),
        (a + 1.0, r"\[0, 1\]"),
    ]:
        with pytest.raises(ValueError, match=match):
            validate_alpha(bad, 3)
    assert validate_alpha(np.zeros((0, 0))).shape == (0, 0)


# ---------------------------------------------------------------------- controllers
@pytest.mark.parametrize(
    "name, engine",
    [("ghc", "compiled"), ("ghc", "reference"), ("hqp", "reference"), ("weighted", "reference")],
)
def test_controller_pickles_and_copies(name, engine, rng):
    ctrl = controller(name, engine=engine)
    assert ctrl.engine == engine
    q, v = random_state(rng, ctrl)
    alpha = parse_hierarchy("1>2>3", 3)
    ref = ctrl.compute(q, v, alpha).tau
    for other in (pickle.loads(pickle.dumps(ctrl)), copy.deepcopy(ctrl)):
        assert other.engine == engine
        np.testing.assert_allclose(other.compute(q, v, alpha).tau, ref, atol=1e-12)


def test_changed_solver_options_take_effect(rng):
    ctrl = controller("ghc", engine="reference")
    q, v = random_state(rng, ctrl)
    alpha = parse_hierarchy("1>2>3", 3)
    ctrl.compute(q, v, alpha)
    ctrl.solver_options["max_iter"] = 1  # piqp cannot converge in one iteration
    with pytest.raises(QPSolveError):
        ctrl.compute(q, v, alpha)
    del ctrl.solver_options["max_iter"]
    ctrl.compute(q, v, alpha)


@pytest.mark.parametrize(
    "solver, options, match",
    [
        ("piqp", {"no_such_setting": 1}, "no_such_setting"),
        ("piqp", {"max_iter": -1}, "max_iter"),
        ("piqp", {"eps_abs": -1e-6}, "eps_abs"),
        ("piqp", {"eps_abs": float("nan")}, "eps_abs"),
        ("daqp", {"iter_limit": 0}, "iter_limit"),
        ("daqp", {"max_iter": 10}, "max_iter"),  # a piqp setting, not daqp's
        ("quadprog", {"max_iter": 10}, "max_iter"),
        ("proxqp", {"eps_rel": 0.0}, "eps_rel"),
    ],
)
def test_solver_options_are_checked_at_construction(solver, options, match):
    with pytest.raises(ValueError, match=match):
        controller("ghc", engine="reference", solver=solver, solver_options=options)
    with pytest.raises(ValueError, match="take no options"):
        controller("ghc", engine="compiled", solver_options=options)


def test_task_with_wrong_jacobian_shape_is_named():
    """A user's task with a wrong Jacobian is named, on both engines."""
    from ghc_gym.controller import Task, TaskTerms

    class Broken(Task):
        def terms(self, state, dt):
            return TaskTerms(np.zeros((2, 6)), np.zeros(2), np.zeros(2), np.zeros(2))

    for engine in ("reference", "compiled"):
        tasks = three_tasks()
        tasks.append(Broken("broken", 2))
        ctrl = controller("ghc", tasks=tasks, engine=engine)
        assert ctrl.engine == engine
        with pytest.raises(ValueError, match="'broken' returned a Jacobian of shape"):
            ctrl.compute(SPEC.home, np.zeros(7), parse_hierarchy("1>2>3>4", 4))


def test_make_controller_rejects_unknown_keywords():
    with pytest.raises(TypeError, match="no_such_option"):
        make_controller("ghc", SPEC.robot_model("paper"), three_tasks(), None, no_such_option=1)
