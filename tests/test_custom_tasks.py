"""A task of one's own (a plain ``Task`` subclass) runs on the compiled engine's projectors and QP,
from the kinematics the engine computed: its torques equal the reference engine's and, for a copy
of a built-in law, the built-in task's."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ghc_gym.controller import (
    FramePositionTask,
    PostureTask,
    RobotState,
    Task,
    TaskTerms,
    make_controller,
    parse_hierarchy,
)
from ghc_gym.controller.compiled import has_compiled_law
from ghc_gym.robots import get_robot

SPEC = get_robot("kuka_lwr4")
#: As in the engine equivalence tests (tests/test_engines.py): rounding amplified by conditioning.
TAU_ATOL = 1e-7
TAU_RTOL = 1e-8


class MyPositionTask(Task):
    """A user's copy of FramePositionTask's law, written as a plain Task."""

    def __init__(self, name, frame, target, kp=30.0, kd=20.0):
        super().__init__(name, 3)
        self.frame, self.target, self.kp, self.kd = frame, np.asarray(target, dtype=float), kp, kd

    def terms(self, state: RobotState, dt: float) -> TaskTerms:
        f = state.frame(self.frame)
        err = self.target - f.position[:3]
        acc = self.kp * err - self.kd * f.velocity[:3]
        return TaskTerms(f.jacobian[:3], f.jdot_v[:3], acc, err)


class JointSpread(Task):
    """A 1-row task of one's own that reads the mass matrix and the bias too."""

    def __init__(self):
        super().__init__("spread", 1)

    def terms(self, state, dt):
        row = np.zeros((1, state.q.size))
        row[0, 1], row[0, 3] = 1.0, -1.0
        err = np.array([0.3 - (state.q[1] - state.q[3])])
        # The mass matrix and the bias must be the model's: a term that uses them checks it.
        scale = 1.0 + 0.01 * float(np.trace(state.mass_matrix)) + 0.001 * float(state.bias.sum())
        return TaskTerms(row, np.zeros(1), scale * (10.0 * err - 5.0 * (state.v[1] - state.v[3])), err)


def controllers(make_tasks, limits="real", **options):
    model = SPEC.robot_model("paper")
    lim = SPEC.limits(limits)
    compiled = make_controller("ghc", model, make_tasks(), lim, engine="compiled", **options)
    reference = make_controller(
        "ghc", model, make_tasks(), lim, engine="reference", solver="quadprog", **options
    )
    return compiled, reference


def mixed():
    return [
        FramePositionTask("ee", "ee", [0.5, 0.2, 0.5]),
        MyPositionTask("elbow", "elbow", [-0.1, 0.2, 0.6]),
        JointSpread(),
        PostureTask("posture", np.full(7, 0.3)),
    ]


def test_a_task_of_ones_own_runs_on_the_compiled_engine():
    compiled, _ = controllers(mixed)
    assert compiled.engine == "compiled" and compiled.engine_reason == ""


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**31 - 1),
    order=st.sampled_from(["1>2>3>4", "2>1>4", "3>2>1>4", "4>3>2>1", "2>3>4"]),
    v_scale=st.sampled_from([0.0, 0.5, 2.0]),
)
def test_custom_tasks_on_the_compiled_core_equal_the_reference_engine(seed, order, v_scale):
    rng = np.random.default_rng(seed)
    compiled, reference = controllers(mixed)
    q = SPEC.home + rng.uniform(-0.5, 0.5, 7)
    v = rng.uniform(-1, 1, 7) * v_scale
    alpha = parse_hierarchy(order, 4)
    a, b = compiled.compute(q, v, alpha), reference.compute(q, v, alpha)
    np.testing.assert_allclose(a.tau, b.tau, atol=TAU_ATOL, rtol=TAU_RTOL)
    np.testing.assert_allclose(a.diagnostics.task_errors, b.diagnostics.task_errors, atol=1e-12)


def test_a_subclass_that_overrides_terms_runs_its_own_terms():
    class Shifted(FramePositionTask):
        def terms(self, state, dt):
            out = super().terms(state, dt)
            return TaskTerms(out.jacobian, out.drift, out.desired_acceleration + 1.0, out.error)

    assert has_compiled_law(FramePositionTask("ee", "ee", [0.5, 0.2, 0.5]))
    assert not has_compiled_law(Shifted("ee", "ee", [0.5, 0.2, 0.5]))

    def tasks():
        return [Shifted("ee", "ee", [0.5, 0.2, 0.5]), PostureTask("posture", np.zeros(7))]

    compiled, reference = controllers(tasks)
    q, v, alpha = SPEC.home, np.zeros(7), parse_hierarchy("1>2", 2)
    np.testing.assert_allclose(
        compiled.compute(q, v, alpha).tau, reference.compute(q, v, alpha).tau, atol=TAU_ATOL
    )


def test_a_copy_of_a_built_in_law_gives_the_built_in_torques():
    def built_in():
        return [FramePositionTask("ee", "ee", [0.5, 0.2, 0.5]), PostureTask("posture", np.zeros(7))]

    def copied():
        return [MyPositionTask("ee", "ee", [0.5, 0.2, 0.5]), PostureTask("posture", np.zeros(7))]

    model, lim = SPEC.robot_model("paper"), SPEC.limits("paper")
    a = make_controller("ghc", model, built_in(), lim, engine="compiled")
    b = make_controller("ghc", model, copied(), lim, engine="compiled")
    rng = np.random.default_rng(1)
    for _ in range(20):
        q, v = SPEC.home + rng.uniform(-0.4, 0.4, 7), rng.uniform(-1, 1, 7)
        np.testing.assert_allclose(
            a.compute(q, v, parse_hierarchy("1>2", 2)).tau,
            b.compute(q, v, parse_hierarchy("1>2", 2)).tau,
            atol=1e-12,
        )


def test_a_task_of_ones_own_with_a_wrong_jacobian_is_named():
    class Bad(Task):
        def __init__(self):
            super().__init__("bad", 2)

        def terms(self, state, dt):
            return TaskTerms(np.zeros((3, 7)), np.zeros(3), np.zeros(3), np.zeros(3))

    ctrl = make_controller(
        "ghc", SPEC.robot_model("paper"), [Bad(), PostureTask("posture", np.zeros(7))], engine="compiled"
    )
    with pytest.raises(ValueError, match="task 'bad' returned a Jacobian of shape"):
        ctrl.compute(SPEC.home, np.zeros(7), parse_hierarchy("1>2", 2))


def test_a_task_keeps_what_it_was_given():
    kept = []

    class Keeper(MyPositionTask):
        def terms(self, state, dt):
            kept.append(state)
            return super().terms(state, dt)

    ctrl = make_controller(
        "ghc", SPEC.robot_model("paper"), [Keeper("ee", "ee", [0.5, 0.2, 0.5]), PostureTask("p", np.zeros(7))]
    )
    ctrl.compute(SPEC.home, np.zeros(7), parse_hierarchy("1>2", 2))
    first = kept[0].frame("ee").position.copy()
    ctrl.compute(SPEC.home + 0.3, np.zeros(7), parse_hierarchy("1>2", 2))
    np.testing.assert_array_equal(kept[0].frame("ee").position, first)  # not overwritten by the next tick
    assert not np.array_equal(kept[1].frame("ee").position, first)


def test_the_joint_limit_task_keeps_its_margin_where_posture_pulls_past_it():
    """Closed loop on the controller's own model (its accelerations integrated, semi-implicit
    Euler, 1 kHz, 3 s; the datasheet limits): the posture target lies beyond joint 2's upper
    limit. With the joint-limit task on top, joint 2 comes back to the margin (2 mm inside it after
    3 s, still converging: 0.01 rad allowed); with it deleted, only the braking rows stop the joint,
    at the limit itself."""
    from ghc_gym.controller import JointLimitTask

    lim = SPEC.limits("real")
    model = SPEC.robot_model("real")
    target = SPEC.home.copy()
    target[1] = lim.q_max[1] + 0.3

    def run(order):
        tasks = [JointLimitTask("limits", lim, margin=0.2), PostureTask("posture", target)]
        ctrl = make_controller("ghc", model, tasks, lim, engine="compiled")
        q, v = SPEC.home.copy(), np.zeros(7)
        for _ in range(3000):
            qdd = ctrl.compute(q, v, parse_hierarchy(order, 2)).diagnostics.qdd
            v = v + 0.001 * qdd
            q = q + 0.001 * v
        return q[1]

    with_task, without = run("1>2"), run("2")
    assert abs(with_task - (lim.q_max[1] - 0.2)) < 0.01
    assert without > lim.q_max[1] - 0.1  # the margin was not kept without the task


def test_the_joint_limit_task_checks_its_arguments():
    from ghc_gym.controller import JointLimitTask

    lim = SPEC.limits("paper")
    with pytest.raises(ValueError, match="margin must be in"):
        JointLimitTask("limits", lim, margin=5.0)
    with pytest.raises(TypeError, match="limits must be a JointLimits"):
        JointLimitTask("limits", "paper")


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), order=st.sampled_from(["1>2>3", "2>1>3", "3>1>2", "1>3"]))
def test_the_joint_limit_task_equals_on_both_engines(seed, order):
    from ghc_gym.controller import JointLimitTask

    rng = np.random.default_rng(seed)
    lim = SPEC.limits("real")

    def tasks():
        return [
            JointLimitTask("limits", lim, margin=0.3),
            FramePositionTask("ee", "ee", [0.5, 0.2, 0.5]),
            PostureTask("posture", np.zeros(7)),
        ]

    compiled, reference = controllers(tasks)
    assert has_compiled_law(compiled.tasks[0]) and not has_compiled_law(MyPositionTask("x", "ee", [0, 0, 0]))
    q = rng.uniform(0.8, 0.99, 7) * np.where(rng.random(7) < 0.5, lim.q_min, lim.q_max)  # near limits
    v = rng.uniform(-1, 1, 7)
    a, b = (
        compiled.compute(q, v, parse_hierarchy(order, 3)),
        reference.compute(q, v, parse_hierarchy(order, 3)),
    )
    np.testing.assert_allclose(a.tau, b.tau, atol=TAU_ATOL, rtol=TAU_RTOL)
    assert a.diagnostics.task_errors[0] > 0.0
