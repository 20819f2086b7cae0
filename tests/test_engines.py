"""The compiled engine against the reference engine (eq. 13 as it stands, solved by quadprog).

Both solve the same strictly convex QP exactly (two active-set methods, no iteration tolerance),
the compiled engine after eliminating the per-task accelerations in closed form. Their torques
can then differ only by rounding, amplified by the conditioning of the problem: the mass matrix
(condition number ~1e3 on the LWR), the eliminated factor and the active constraints. The bound
below, 1e-7 N m plus 1e-8 relative, is ~1e4 times the largest difference seen over thousands of
draws (~1e-11 N m), so a real difference in formulation (a missing term, a wrong sign, a row
left out) fails it by orders of magnitude.
"""

import pickle

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ghc_gym.controller import (
    DEFAULT_EPS,
    ForceTask,
    FrameOrientationTask,
    FramePositionTask,
    PostureTask,
    QPSolveError,
    Task,
    TaskTerms,
    _engine,
    generalized_projector,
    make_controller,
    parse_hierarchy,
)
from ghc_gym.controller.contact_tasks import DistanceTask, HybridForcePositionTask
from ghc_gym.robots import get_robot

SPEC = get_robot("kuka_lwr4")
TAU_ATOL = 1e-7
TAU_RTOL = 1e-8

HIERARCHIES = ["1>2>3", "3>2>1", "2>1>3", "1>3", "2>3", "1>2>3>4", "4>1>2>3", "1>4>3"]


def task_set(kind, rng):
    """Tasks of one of the built-in kinds, with random targets."""
    ee = FramePositionTask("ee", "ee", rng.uniform([-0.6, -0.6, 0.2], [0.6, 0.6, 1.0]))
    axes = (0, 1, 2)[: rng.integers(1, 4)]
    elbow = FramePositionTask("elbow", "elbow", rng.uniform([-0.4, -0.4, 0.3], [0.4, 0.4, 0.8]), axes=axes)
    posture = PostureTask("posture", rng.uniform(-1, 1, 7))
    if kind == "position":
        return [ee, elbow, posture]
    if kind == "orientation":
        angle = rng.uniform(-np.pi, np.pi)
        rot = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
        orient = FrameOrientationTask("orient", "ee", rot @ np.diag([1.0, -1.0, -1.0]))
        orient.set_target(orient.target, rng.normal(size=3) * 0.1, rng.normal(size=3) * 0.1)
        ee.set_target(ee.target, rng.normal(size=3) * 0.1, rng.normal(size=3) * 0.1)
        return [ee, orient, elbow, posture]
    if kind == "force":
        force = ForceTask("force", "ee", [0, 0, -1], desired_force=rng.uniform(0, 10))
        force.set_measured_force(rng.uniform(0, 10))
        force.integral = rng.uniform(-0.5, 0.5)
        return [force, ee, elbow, posture]
    if kind == "hybrid":
        hybrid = HybridForcePositionTask(
            "hybrid", "ee", rng.uniform([0.3, -0.2, 0.3], [0.6, 0.2, 0.5]), [0, 0, -1], rng.uniform(1, 10)
        )
        hybrid.set_measured_force(rng.uniform(0, 10))
        hybrid.force.integral = rng.uniform(-0.5, 0.5)
        return [hybrid, elbow, posture]
    distance = DistanceTask("avoid", "elbow", safe_distance=0.2)
    distance.set_obstacle(rng.uniform([-0.4, -0.4, 0.3], [0.4, 0.4, 0.8]), rng.normal(size=3) * 0.2)
    return [distance, ee, posture]


def random_alpha(rng, nt, style):
    if style == "strict":
        text = rng.choice([h for h in HIERARCHIES if max(int(c) for c in h if c.isdigit()) <= nt])
        alpha = parse_hierarchy(str(text), nt)
        if alpha[nt - 1, nt - 1] == 1.0:  # keep the last (posture) task
            alpha[nt - 1, nt - 1] = 0.0
        return alpha
    alpha = rng.uniform(0, 1, (nt, nt))
    if style == "binary":  # values at the ends: deletion and strict pairs, not a hierarchy
        alpha = np.round(alpha)
    np.fill_diagonal(alpha, 0.0)
    if rng.random() < 0.4:  # delete a task (not the posture)
        i = rng.integers(0, nt - 1)
        alpha[i, i] = rng.choice([1.0, rng.uniform(0.5, 1.0)])
    return alpha


def pair(tasks_for, preset, limits, compiled_solver=None, **kwargs):
    """The same description on both engines (separate task objects, equal targets)."""
    model = SPEC.robot_model(preset)
    lim = SPEC.limits(preset) if limits else None
    if limits == "no_torque":
        lim = lim.replace(torque=False)
    compiled = make_controller(
        "ghc", model, tasks_for(), lim, engine="compiled", solver=compiled_solver, **kwargs
    )
    reference = make_controller(
        "ghc", SPEC.robot_model(preset), tasks_for(), lim, engine="reference", solver="quadprog", **kwargs
    )
    return compiled, reference


def assert_same(out_c, out_r, tau_max=None):
    dc, dr = out_c.diagnostics, out_r.diagnostics
    assert dc.engine == "compiled" and dr.engine == "reference"
    scale = np.abs(out_r.tau).max()
    np.testing.assert_allclose(out_c.tau, out_r.tau, rtol=0, atol=TAU_ATOL + TAU_RTOL * scale)
    np.testing.assert_allclose(dc.qdd, dr.qdd, rtol=1e-6, atol=1e-5)
    np.testing.assert_allclose(dc.slack, dr.slack, rtol=0, atol=1e-9)
    assert dc.active_limits == dr.active_limits
    np.testing.assert_allclose(dc.projectors, dr.projectors, atol=1e-9)
    np.testing.assert_allclose(dc.task_errors, dr.task_errors, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(dc.acceleration_errors, dr.acceleration_errors, rtol=1e-5, atol=1e-6)


#: The random problems' dimensions (the hypothesis strategies and the coverage check draw from them).
DRAWS = {
    "kind": ["position", "orientation", "force", "hybrid", "distance"],
    "preset": ["paper", "real"],
    "limits": [True, True, True, "no_torque", False],
    "style": ["strict", "nonstrict", "binary"],
    "v_scale": [0.0, 0.5, 1.0, 1.3],
    "contact": [False, True],
    "far": [False, False, False, True],
}


def problem(seed, kind, preset, limits, style, v_scale, contact, far, compiled_solver=None):
    """The controllers (both engines) and the inputs of one random problem."""
    rng = np.random.default_rng(seed)
    state = rng.bit_generator.state

    def tasks():
        out = task_set(kind, _rng(state))
        if far:  # a target 1 km away: the task's desired acceleration is saturated
            position = next(t for t in out if isinstance(t, FramePositionTask))
            position.set_target(position.target * 1e3)
        return out

    compiled, reference = pair(tasks, preset, limits, compiled_solver)
    nt = compiled.n_tasks
    q = rng.uniform(-0.9, 0.9, 7) * SPEC.q_limit
    v = rng.uniform(-1, 1, 7) * v_scale * SPEC.limits(preset).v_max  # up to 30 % past the bounds
    alpha = random_alpha(rng, nt, style)
    args = ()
    if contact:
        args = (rng.normal(size=(3, 7)) * 0.3, rng.normal(size=3) * 5.0)
    return compiled, reference, (q, v, alpha, *args)


@settings(max_examples=520, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), **{name: st.sampled_from(values) for name, values in DRAWS.items()})
def test_compiled_equals_reference_on_random_problems(
    seed, kind, preset, limits, style, v_scale, contact, far
):
    compiled, reference, inputs = problem(seed, kind, preset, limits, style, v_scale, contact, far)
    try:
        out_r = reference.compute(*inputs)
    except QPSolveError:
        # Infeasible: no task has P_i = I, so qdd is confined to a subspace where the torque
        # bounds cannot be met (or only at accelerations of numerically unbounded size, which
        # the compiled engine's torque check rejects). The compiled engine must fail too.
        with pytest.raises(QPSolveError):
            compiled.compute(*inputs)
        return
    out_c = compiled.compute(*inputs)
    assert_same(out_c, out_r)
    # The force integrators advanced alike.
    for tc, tr in zip(compiled.tasks, reference.tasks, strict=True):
        for a, b in ((tc, tr), (getattr(tc, "force", None), getattr(tr, "force", None))):
            if a is not None and hasattr(a, "integral"):
                assert a.integral == pytest.approx(b.integral, abs=1e-12)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), **{name: st.sampled_from(values) for name, values in DRAWS.items()})
def test_compiled_engine_with_daqp_equals_reference_on_random_problems(
    seed, kind, preset, limits, style, v_scale, contact, far
):
    """The tick with DAQP as its solver: the same optimum as the reference engine, at the same
    bound (both exact active-set methods; the largest difference seen over 400 draws: 8e-10 N m)."""
    compiled, reference, inputs = problem(seed, kind, preset, limits, style, v_scale, contact, far, "daqp")
    assert compiled.solver == "daqp" and compiled.engine == "compiled"
    try:
        out_r = reference.compute(*inputs)
    except QPSolveError:
        with pytest.raises(QPSolveError, match="daqp"):
            compiled.compute(*inputs)
        return
    out_c = compiled.compute(*inputs)
    assert out_c.diagnostics.solver == "daqp"
    assert_same(out_c, out_r)


def _rng(state):
    rng = np.random.default_rng()
    rng.bit_generator.state = state
    return rng


def test_random_problems_cover_the_cases():
    """The random problems are not vacuous: limits active, deletion, non-strict alphas, contact.

    Draws 200 problems from the same dimensions as the equivalence test (uniformly, as hypothesis's
    ``sampled_from`` draws before it shrinks) and counts them on the reference engine.
    """
    pick = np.random.default_rng(12345)
    counts = dict(total=0, active=0, deleted=0, nonstrict=0, contact=0, infeasible=0)
    for _ in range(200):
        draw = {name: values[pick.integers(len(values))] for name, values in DRAWS.items()}
        _, reference, inputs = problem(int(pick.integers(2**32)), **draw)
        alpha = inputs[2]
        counts["total"] += 1
        try:
            out = reference.compute(*inputs)
        except QPSolveError:
            counts["infeasible"] += 1
            continue
        counts["active"] += bool(out.diagnostics.active_limits)
        counts["deleted"] += bool(np.any(np.diag(alpha) > 0))
        counts["nonstrict"] += bool(np.any((alpha > 0) & (alpha < 1)))
        counts["contact"] += len(inputs) > 3
    n = counts["total"]
    assert counts["active"] > 0.3 * n, counts
    assert counts["deleted"] > 0.1 * n, counts
    assert counts["nonstrict"] > 0.3 * n, counts
    assert counts["contact"] > 0.3 * n, counts
    assert counts["infeasible"] < 0.2 * n, counts


def test_rank_deficient_stacks():
    """Stretched arm (q = 0): the ee and elbow Jacobians lose rank; a redundant ee copy."""

    def tasks():
        return [
            FramePositionTask("ee", "ee", [0.1, 0.1, 1.0]),
            FramePositionTask("ee2", "ee", [0.1, 0.1, 1.0]),  # the same rows again: dependent
            FramePositionTask("elbow", "elbow", [0.1, 0.0, 0.7]),
            PostureTask("posture", np.zeros(7)),
        ]

    compiled, reference = pair(tasks, "paper", True)
    rng = np.random.default_rng(3)
    for q in (np.zeros(7), np.array([0, 1e-7, 0, 0, 0, 0, 0.0]), SPEC.home):
        for text in ("1>2>3>4", "3>1>2>4", "1>3>4"):
            alpha = parse_hierarchy(text, 4)
            for _ in range(5):
                v = rng.normal(size=7) * 0.2
                assert_same(compiled.compute(q, v, alpha), reference.compute(q, v, alpha))
            alpha = rng.uniform(0, 1, (4, 4))
            np.fill_diagonal(alpha, 0)
            assert_same(compiled.compute(q, v, alpha), reference.compute(q, v, alpha))


def _remainders(J, alpha_rows):
    """Algorithm 1's remainder norms in the order it takes the rows (plain Gram-Schmidt)."""
    order = np.argsort(-alpha_rows, kind="stable")
    basis, norms = [], []
    for k in order:
        if alpha_rows[k] <= 0 or len(basis) >= J.shape[1]:
            break
        w = J[k].copy()
        for b in basis:
            w -= (w @ b) * b
        norm = np.linalg.norm(w)
        norms.append(norm)
        if norm > DEFAULT_EPS:
            basis.append(w / norm)
    return np.array(norms)


@settings(max_examples=300, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    size=st.floats(1e-4, 0.5),
    sign=st.sampled_from([-1.0, 1.0]),
    nonstrict=st.booleans(),
)
def test_projectors_with_singular_values_near_eps(seed, size, sign, nonstrict):
    """Stacks drawn with a remainder at eps (1 + offset): both engines take the same rank decision.

    Task 2 is task 1's rows rotated plus ``eps (1 + offset)`` times a direction orthogonal to
    them, so Algorithm 1's remainder for it is that size: above or below eps by 0.01 % to 50 %, far
    more than the two implementations' rounding (~1e-16), so they must agree exactly on the rank.
    Where a remainder lies within 1e-12 of eps the decisions could differ; the draw never lands
    there (checked), so the comparison is never skipped.
    """
    rng = np.random.default_rng(seed)
    offset = sign * size
    n = 7
    A = rng.normal(size=(3, n))
    Q, _ = np.linalg.qr(np.concatenate([A.T, rng.normal(size=(n, 1))], axis=1))
    extra = Q[:, 3]  # orthogonal to A's rows
    row = rng.normal(size=3) @ A
    B = np.vstack([row + DEFAULT_EPS * (1 + offset) * extra, rng.normal(size=(1, n))])
    J = np.vstack([A, B, np.eye(n)])
    dims = [3, 2, n]
    alpha = random_alpha(rng, 3, "nonstrict" if nonstrict else "strict")
    compiled = _engine.generalized_projectors(J, alpha, dims, DEFAULT_EPS)
    task_of_row = np.repeat(np.arange(3), dims)
    for i in range(3):
        rows = alpha[i][task_of_row]
        margin = np.min(np.abs(_remainders(J, rows) - DEFAULT_EPS), initial=np.inf)
        assert margin > 1e-12
        expected = generalized_projector(J, rows)
        # The same rank decisions: trace(P) = n - sum of the kept rows' weights.
        assert np.trace(compiled[i]) == pytest.approx(np.trace(expected), abs=1e-9)
        # A basis row made from a remainder of size ~eps carries the row's rounding
        # (1e-16 |row|, rows of norm up to ~5 here) divided by eps: ~1e-9 per entry, so 1e-7.
        np.testing.assert_allclose(compiled[i], expected, atol=1e-7)


def test_auto_engine_and_reasons():
    model = SPEC.robot_model("paper")
    lim = SPEC.limits("paper")

    def tasks():
        return [FramePositionTask("ee", "ee", [0.4, 0.2, 0.7]), PostureTask("posture", np.zeros(7))]

    assert make_controller("ghc", model, tasks(), lim).engine == "compiled"
    assert make_controller("ghc", model, tasks(), lim, solver="piqp").engine == "reference"
    hqp = make_controller("hqp", model, tasks(), lim)
    assert hqp.engine == "reference" and "GHC only" in hqp.engine_reason

    class MyTask(Task):
        def __init__(self):
            super().__init__("mine", 1)

        def terms(self, state, dt):
            return TaskTerms(np.ones((1, 7)), np.zeros(1), np.zeros(1), np.zeros(1))

    custom = make_controller("ghc", model, [MyTask(), PostureTask("posture", np.zeros(7))], lim)
    assert custom.engine == "compiled" and custom.engine_reason == ""  # its terms run in Python
    with pytest.raises(ValueError, match="engine='compiled'.*'piqp'"):
        make_controller("ghc", model, tasks(), lim, engine="compiled", solver="piqp")
    with pytest.raises(ValueError, match="take no options.*max_iter"):
        make_controller("ghc", model, tasks(), lim, engine="compiled", solver_options={"max_iter": 3})
    with pytest.raises(ValueError, match="engine must be one of"):
        make_controller("ghc", model, tasks(), lim, engine="fast")


def test_compiled_controller_pickles_and_continues_identically():
    ctrl = make_controller(
        "ghc",
        SPEC.robot_model("real"),
        task_set("force", np.random.default_rng(0)),
        SPEC.limits("real"),
        engine="compiled",
    )
    q, v = SPEC.home, np.full(7, 0.1)
    alpha = parse_hierarchy("1>2>3>4", 4)
    ctrl.compute(q, v, alpha)
    clone = pickle.loads(pickle.dumps(ctrl))
    assert clone.engine == "compiled"
    for _ in range(3):
        a, b = ctrl.compute(q, v, alpha), clone.compute(q, v, alpha)
        np.testing.assert_array_equal(a.tau, b.tau)
        assert ctrl.tasks[0].integral == clone.tasks[0].integral != 0.0


def test_compiled_solvers_are_the_engines_and_pickle():
    from ghc_gym.controller import COMPILED_SOLVER, COMPILED_SOLVERS

    assert COMPILED_SOLVERS == ("dual_active_set", "daqp") and COMPILED_SOLVERS[0] == COMPILED_SOLVER
    model, lim = SPEC.robot_model("real"), SPEC.limits("real")
    tasks = task_set("position", np.random.default_rng(3))
    ctrl = make_controller("ghc", model, tasks, lim, solver="daqp")  # auto: the compiled engine runs daqp
    assert (ctrl.engine, ctrl.solver) == ("compiled", "daqp")
    q, v, alpha = SPEC.home, np.full(7, 0.2), parse_hierarchy("1>2>3", 3)
    first = ctrl.compute(q, v, alpha)
    clone = pickle.loads(pickle.dumps(ctrl))
    assert (clone.engine, clone.solver) == ("compiled", "daqp")
    np.testing.assert_array_equal(clone.compute(q, v, alpha).tau, first.tau)
    with pytest.raises(ValueError, match="solvers are"):
        make_controller(
            "ghc",
            model,
            task_set("position", np.random.default_rng(3)),
            lim,
            engine="compiled",
            solver="osqp",
        )
    with pytest.raises(ValueError, match="solver must be"):
        _engine.GHCTick(
            model.model.saveToString().encode(),
            [0],
            [],
            False,
            *(np.zeros(0),) * 5,
            (True,) * 3,
            [0.0] * 11,
            "osqp",
        )


def joint_positions(env_id, steps, seed, **make_kwargs):
    """``(steps, n)`` joint positions of a seeded random-action run (shorter if it ends), no fallback."""
    import gymnasium as gym

    import ghc_gym  # noqa: F401 - registers the envs

    env = gym.make(env_id, **make_kwargs).unwrapped
    assert make_kwargs.get("solver") in (None, env.controller.solver)
    assert (
        make_kwargs.get("controller_options", {}).get("engine", env.controller.engine)
        == env.controller.engine
    )
    env.reset(seed=seed)
    env.action_space.seed(seed)
    qs = []
    for _ in range(steps):
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        assert not info["fallback"]
        qs.append(env.sim.q.copy())
        if terminated or truncated:
            break
    return np.array(qs)


ENV_IDS = [
    "ghc_gym/KukaPrioritySwitch-v1",
    "ghc_gym/KukaLemniscate-v1",
    "ghc_gym/KukaForce-v1",
    "ghc_gym/KukaObstacle-v1",
]


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_closed_loop_runs_agree_between_engines(env_id):
    """10 s of every env (500 policy steps, 10,000 ticks) under both engines: q within 1e-6 rad.

    The actions are seeded random priorities (non-strict, with deletions), changing every step.
    """
    compiled, reference = (
        joint_positions(env_id, 500, 1, controller_options=options, solver=solver)
        for options, solver in (({"engine": "compiled"}, None), ({"engine": "reference"}, "quadprog"))
    )
    assert compiled.shape == reference.shape and len(compiled) == 500
    np.testing.assert_allclose(compiled, reference, rtol=0, atol=1e-6)


@pytest.mark.parametrize("env_id", ["ghc_gym/KukaObstacle-v2", "ghc_gym/KukaCrossing-v1"])
def test_closed_loop_runs_agree_between_the_compiled_solvers(env_id):
    """200 steps of a learning env (0.1 s decisions, 250 Hz ticks) with each compiled solver, the
    same seeded random actions: q within 1e-6 rad (the solvers' optima agree to ~1e-12)."""
    own, daqp = (joint_positions(env_id, 200, 2, solver=solver) for solver in ("dual_active_set", "daqp"))
    assert own.shape == daqp.shape and len(own) > 50
    np.testing.assert_allclose(daqp, own, rtol=0, atol=1e-6)


def test_changed_gains_reach_the_compiled_engine():
    """Gains and geometry set after the build are picked up (the engine rebuilds its copy)."""
    rng = np.random.default_rng(5)
    compiled, reference = pair(lambda: task_set("hybrid", np.random.default_rng(9)), "real", True)
    q, v = SPEC.home, rng.normal(size=7) * 0.2
    alpha = parse_hierarchy("1>2>3", 3)
    assert_same(compiled.compute(q, v, alpha), reference.compute(q, v, alpha))
    for ctrl in (compiled, reference):
        ctrl.tasks[0].kp = 5.0
        ctrl.tasks[0].force.ki = 3.0
        ctrl.tasks[2].kd = 2.0
    assert_same(compiled.compute(q, v, alpha), reference.compute(q, v, alpha))
