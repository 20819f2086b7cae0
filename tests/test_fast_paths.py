"""The controller's fast paths against plain reference implementations, on random inputs.

Each reference is the straightforward code the fast path replaced (kept here, not in the
package): Pinocchio's ``computeAllTerms`` for the model, the general braking-distance formula,
the QP assembly from zero-padded least-squares blocks with ``hstack``/``vstack``, qpsolvers for
the solvers, Algorithms 1 and 2 for the projectors, and eq. 13 solved as it stands for GHC's
reduced QP.
"""

import copy
import pickle

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from scipy.linalg import block_diag as scipy_block_diag

import ghc_gym.controller.ghc as ghc_module
import ghc_gym.controller.projector as projector
from ghc_gym.controller import (
    ForceTask,
    JointLimits,
    QPSolveError,
    QuadraticProblem,
    generalized_projector,
    generalized_projectors,
    next_velocity_bounds,
    orthonormal_basis,
    parse_hierarchy,
    validate_alpha,
)
from ghc_gym.controller.base import _ACTIVE_TOL
from ghc_gym.controller.limits import VelocityBounds
from ghc_gym.controller.qp import QPSolver, solve, solve_generic
from ghc_gym.robots import ROBOTS, get_robot

from .helpers import SPEC, controller, randomize_targets, three_tasks
from .test_projector import random_jacobian, well_separated

seeds = st.integers(0, 2**32 - 1)
ORDERS = ["1>2>3", "1>3>2", "2>1>3", "2>3>1", "3>1>2", "3>2>1"]


# ---------------------------------------------------------------------- references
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


def reference_qp(ctrl, tick, S, cost_blocks, *, offset=None, with_slack, fixed_slack=None, margin=0.0):
    """Controller._qp as it was (hstack/vstack of zero-padded blocks)."""
    state = tick.state
    n = ctrl.model.nv
    k = S.shape[1]
    ns = n if with_slack else 0
    w_r = ctrl.regularization
    M = state.mass_matrix
    MS = M @ S
    q0 = np.zeros(n) if offset is None else offset
    H = np.zeros((k, k))
    g = np.zeros(k)
    for R, y, weight in cost_blocks:
        H += weight * (R.T @ R)
        g -= weight * (R.T @ y)
    if offset is None:
        H += w_r * np.eye(k)
        g += w_r * ctrl.damping * np.tile(state.v, k // n)
    else:
        H += w_r * (S.T @ S)
        g += w_r * (S.T @ (q0 + ctrl.damping * state.v))
    w_t = ctrl.torque_regularization
    H += w_t * (MS.T @ MS)
    g += w_t * (MS.T @ (M @ q0))
    P = np.zeros((k + ns, k + ns))
    P[:k, :k] = 2.0 * H
    q = np.zeros(k + ns)
    q[:k] = 2.0 * g
    if ns:
        P[k:, k:] = 2.0 * np.eye(ns)
        q[k:] = ctrl.slack_weight
    G_rows, h_rows = [], []
    limits = ctrl.limits
    if limits is not None and limits.torque:
        h_bias = state.bias - tick.contact_torque + M @ q0
        G_rows += [np.hstack([MS, np.zeros((n, ns))]), np.hstack([-MS, np.zeros((n, ns))])]
        h_rows += [limits.tau_max - h_bias + margin, limits.tau_max + h_bias + margin]
    b = tick.bounds
    up = np.isfinite(b.upper)
    lo = np.isfinite(b.lower)
    extra = np.zeros(n) if fixed_slack is None else fixed_slack
    if np.any(up) or np.any(lo):
        slack_cols = -np.eye(n) if ns else np.zeros((n, 0))
        rhs_up = (b.upper - state.v) / ctrl.dt - q0 + extra + margin
        rhs_lo = (state.v - b.lower) / ctrl.dt + q0 + extra + margin
        G_rows += [np.hstack([S, slack_cols])[up], np.hstack([-S, slack_cols])[lo]]
        h_rows += [rhs_up[up], rhs_lo[lo]]
    if ns:
        G_rows.append(np.hstack([np.zeros((ns, k)), -np.eye(ns)]))
        h_rows.append(np.zeros(ns))
    G = np.vstack(G_rows) if G_rows else None
    h = np.concatenate(h_rows) if h_rows else None
    return QuadraticProblem(P=P, q=q, G=G, h=h)


def reference_active_limits(ctrl, tick, qdd, tau):
    names = ctrl.model.joint_names
    active = []
    limits = ctrl.limits
    if limits is None:
        return ()
    if limits.torque:
        tol = _ACTIVE_TOL * np.maximum(1.0, limits.tau_max)
        for j in np.flatnonzero(tau >= limits.tau_max - tol):
            active.append(f"tau_max[{names[j]}]")
        for j in np.flatnonzero(tau <= -limits.tau_max + tol):
            active.append(f"tau_min[{names[j]}]")
    v_next = tick.state.v + ctrl.dt * qdd
    b = tick.bounds
    for j in np.flatnonzero(v_next >= b.upper - _ACTIVE_TOL):
        active.append(f"{'q_max' if b.upper_is_position[j] else 'v_max'}[{names[j]}]")
    for j in np.flatnonzero(v_next <= b.lower + _ACTIVE_TOL):
        active.append(f"{'q_min' if b.lower_is_position[j] else 'v_min'}[{names[j]}]")
    return tuple(active)


def ghc_blocks(tick, n):
    """GHC's least-squares blocks, zero-padded to all ``nt n`` variables."""
    nt = len(tick.terms)
    blocks = []
    for i, term in enumerate(tick.terms):
        R = np.zeros((term.jacobian.shape[0], nt * n))
        R[:, i * n : (i + 1) * n] = term.jacobian
        blocks.append((R, term.desired_acceleration - term.drift, 1.0))
    return blocks


def reference_projectors(tick, alpha, dims, eps):
    J = np.vstack([t.jacobian for t in tick.terms])
    rows = np.repeat(np.arange(len(dims)), dims)
    return np.stack([generalized_projector(J, alpha[i, rows], eps) for i in range(len(dims))])


def reference_ghc(ctrl, tick):
    """Eq. 13 as it stands: Algorithm 2, padded blocks, solved exactly. Returns qdd, u, slack.

    The solver is quadprog (an active-set method: exact to rounding), since piqp's solution of
    this problem is only as accurate as its tolerance allows, ~1e-4 relative on the recorded
    ticks (its Hessian's condition number is ~1e3): the reduced QP is more accurate than that.
    """
    n = ctrl.model.nv
    P = reference_projectors(tick, tick.alpha, ctrl.task_dims, ctrl.eps)
    S = np.hstack(list(P))
    problem = reference_qp(ctrl, tick, S, ghc_blocks(tick, n), with_slack=ctrl.limits is not None)
    x = solve_generic(problem, "quadprog").x
    k = S.shape[1]
    slack = x[k:] * ctrl.dt if ctrl.limits is not None else np.zeros(n)
    return S @ x[:k], x[:k].reshape(-1, n), np.maximum(slack, 0.0), problem


# ---------------------------------------------------------------------- helpers
def make_tick(ctrl, q, v, alpha, contact=None):
    return ctrl._build_tick(q, v, alpha, np.zeros(ctrl.model.nv) if contact is None else contact)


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


def assert_same_problem(a, b, rtol=1e-12):
    for name in ("P", "q", "G", "h", "A", "b", "lb", "ub"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            scale = 1.0 + np.abs(y[np.isfinite(y)]).max(initial=0.0)
            np.testing.assert_allclose(x, y, rtol=0, atol=rtol * scale, err_msg=name)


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


# ---------------------------------------------------------------------- projectors
def _with_and_without_lapack(monkeypatch, check):
    check()
    monkeypatch.setattr(projector, "_dgeqrf", None)
    check()


@given(seed=seeds, m=st.integers(1, 16), n=st.integers(1, 9), dep=st.integers(0, 5))
def test_fast_basis_and_null_space_equal_algorithm_1(seed, m, n, dep):
    rng = np.random.default_rng(seed)
    J = random_jacobian(rng, m, n, dep if m > 1 else 0)
    assume(well_separated(J))
    B_ref, origin_ref = orthonormal_basis(J)
    saved = projector._dgeqrf
    try:
        for lapack in (saved, None):
            projector._dgeqrf = lapack
            B, origin = projector._fast_basis(J)
            np.testing.assert_array_equal(origin, origin_ref)
            np.testing.assert_allclose(B, B_ref, atol=1e-10)
            Z = projector._null_space(J)
            assert Z.shape == (n, n - B_ref.shape[0])
            np.testing.assert_allclose(Z.T @ Z, np.eye(Z.shape[1]), atol=1e-10)
            np.testing.assert_allclose(B_ref @ Z, 0.0, atol=1e-10)
    finally:
        projector._dgeqrf = saved


def _check_projectors(J, alpha, dims):
    row_task = np.repeat(np.arange(len(dims)), dims)
    fast = generalized_projectors(J, alpha, dims)
    for i in range(len(dims)):
        np.testing.assert_allclose(fast[i], generalized_projector(J, alpha[i, row_task]), atol=1e-10)


@given(
    seed=seeds,
    dims=st.lists(st.integers(1, 6), min_size=2, max_size=5),
    n=st.integers(2, 9),
    dep=st.integers(0, 5),
)
def test_fast_projectors_with_shared_and_branching_orders(seed, dims, n, dep):
    """Orders that are prefixes of others, orders that branch, dependent rows anywhere."""
    rng = np.random.default_rng(seed)
    nt, m = len(dims), sum(dims)
    J = random_jacobian(rng, m, n, dep)
    # Random chains over random subsets: task i ranks a random subset of tasks in a random order
    # drawn from a few shared "stems", so that orders share prefixes and branch.
    stems = [rng.permutation(nt) for _ in range(2)]
    alpha = np.zeros((nt, nt))
    for i in range(nt):
        stem = stems[rng.integers(2)]
        length = rng.integers(0, nt + 1)
        values = np.sort(rng.choice([1.0, 0.7, 0.4, 0.2], size=length))[::-1]
        alpha[i, stem[:length]] = values
    row_task = np.repeat(np.arange(nt), dims)
    for i in range(nt):
        assume(well_separated(J[np.argsort(-alpha[i, row_task], kind="stable")]))
    _check_projectors(J, alpha, dims)
    saved = projector._dgeqrf
    try:
        projector._dgeqrf = None
        _check_projectors(J, alpha, dims)
    finally:
        projector._dgeqrf = saved


def test_fast_projectors_dependent_row_first_in_a_chain():
    """A dependent row before independent ones forces Householder's redo."""
    rng = np.random.default_rng(7)
    a, b, c = rng.normal(size=(3, 6))
    J = np.vstack([a, b, a + b, c, 2 * c - a, rng.normal(size=6)])  # rows 2 and 4 dependent
    dims = [2, 2, 2]
    for order in ORDERS:
        _check_projectors(J, parse_hierarchy(order, 3), dims)
    B, origin = projector._fast_basis(J)
    assert list(origin) == [0, 1, 3, 5]


# ---------------------------------------------------------------------- QP assembly
def _random_controller(rng, name, preset):
    kwargs = {}
    if rng.random() < 0.3:
        kwargs["torque_regularization"] = float(rng.choice([0.0, 0.1]))
    ctrl = controller(name, preset=preset, limits=bool(rng.random() < 0.85), **kwargs)
    if ctrl.limits is not None and rng.random() < 0.4:
        ctrl.limits = ctrl.limits.replace(
            position=bool(rng.random() < 0.5),
            velocity=bool(rng.random() < 0.5),
            torque=bool(rng.random() < 0.7),
        )
    randomize_targets(ctrl, rng)
    return ctrl


@given(seed=seeds, preset=st.sampled_from(["paper", "real"]))
def test_assembly_equals_reference(seed, preset):
    rng = np.random.default_rng(seed)
    ctrl = _random_controller(rng, "ghc", preset)
    n = 7
    q, v = random_state(rng, ctrl)
    contact = rng.normal(size=7) if rng.random() < 0.3 else None
    alpha = parse_hierarchy(ORDERS[rng.integers(6)], 3)
    tick = make_tick(ctrl, q, v, alpha, contact)
    with_slack = ctrl.limits is not None
    P = generalized_projectors(np.vstack([t.jacobian for t in tick.terms]), alpha, ctrl.task_dims)
    S = np.hstack(list(P))
    blocks = ghc_blocks(tick, n)
    ref = reference_qp(ctrl, tick, S, blocks, with_slack=with_slack)
    assert_same_problem(ctrl._ghc_qp(tick, S), ref)
    assert_same_problem(ctrl._qp(tick, S, blocks, with_slack=with_slack), ref)
    # HQP's lower levels: an offset, fixed slacks, a margin, a null-space basis.
    Z = projector._null_space(tick.terms[0].jacobian)
    offset = rng.normal(size=n)
    fixed = np.abs(rng.normal(size=n)) if rng.random() < 0.5 else None
    low = [(t.jacobian @ Z, rng.normal(size=t.jacobian.shape[0]), 1.0) for t in tick.terms[1:]]
    kwargs = dict(offset=offset, with_slack=False, fixed_slack=fixed, margin=float(rng.choice([0.0, 5e-5])))
    assert_same_problem(ctrl._qp(tick, Z, low, **kwargs), reference_qp(ctrl, tick, Z, low, **kwargs))
    # The weighted QP: S = I, weighted blocks.
    weighted = [
        (t.jacobian, t.desired_acceleration - t.drift, float(w))
        for t, w in zip(tick.terms, [1, 1e-2, 1e-4], strict=True)
    ]
    eye = np.eye(n)
    assert_same_problem(
        ctrl._qp(tick, eye, weighted, with_slack=with_slack),
        reference_qp(ctrl, tick, eye, weighted, with_slack=with_slack),
    )


@given(seed=seeds, preset=st.sampled_from(["paper", "real"]))
def test_reduced_qp_template_path_equals_general_assembly(seed, preset):
    """GHC's reduced QP, written into templates, against Controller._assemble's general path."""
    rng = np.random.default_rng(seed)
    ctrl = _random_controller(rng, "ghc", preset)
    q, v = random_state(rng, ctrl)
    contact = rng.normal(size=7) if rng.random() < 0.3 else None
    alpha = parse_hierarchy(ORDERS[rng.integers(6)], 3)
    tick = make_tick(ctrl, q, v, alpha, contact)
    P = generalized_projectors(tick.jacobian, alpha, ctrl.task_dims)
    S = P.reshape(-1, 7).T
    reduced = ghc_module._Reduced(ctrl, tick, P, S)
    L, x0 = reduced._L, reduced._x0
    M = tick.state.mass_matrix
    ML = M @ L
    H = ctrl.torque_regularization * ML.T @ ML + np.eye(7)
    g = ctrl.torque_regularization * ML.T @ (M @ x0)
    ns = 7 if ctrl.limits is not None else 0
    ref = ctrl._assemble(tick, L, ML, H, g, x0, ns, None, 0.0, slack_bounds=True, velocity_units=True)
    assert_same_problem(reduced.problem, ref)
    # Velocity units: the same rows as in acceleration units, times dt.
    plain = ctrl._assemble(tick, L, ML, H, g, x0, ns, None, 0.0, slack_bounds=True)
    if plain.G is not None:
        rows = np.r_[np.zeros(14 if ctrl.limits.torque else 0), np.ones(tick.n_up + tick.n_lo)].astype(bool)
        np.testing.assert_allclose(ref.G[rows], ctrl.dt * plain.G[rows], rtol=1e-14, atol=0)
        np.testing.assert_allclose(ref.h[rows], ctrl.dt * plain.h[rows], rtol=1e-12, atol=1e-15)
        np.testing.assert_array_equal(ref.G[~rows], plain.G[~rows])
    # The reduction itself: W = S D^-1 S^T = L L^T and qdd_0 = S D^-1 b.
    D = scipy_block_diag(*[t.jacobian.T @ t.jacobian + ctrl.regularization * np.eye(7) for t in tick.terms])
    b = np.concatenate(
        [
            t.jacobian.T @ y - ctrl.regularization * ctrl.damping * v
            for t, y in zip(tick.terms, tick.targets, strict=True)
        ]
    )
    np.testing.assert_allclose(L @ L.T, S @ np.linalg.solve(D, S.T), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(x0, S @ np.linalg.solve(D, b), rtol=1e-9, atol=1e-9 * (1 + np.abs(x0).max()))


@given(seed=seeds)
def test_active_limits_equal_reference(seed):
    rng = np.random.default_rng(seed)
    ctrl = _random_controller(rng, "ghc", "paper")
    q, v = random_state(rng, ctrl, q_scale=1.02, v_scale=1.1)
    tick = make_tick(ctrl, q, v, parse_hierarchy("1>2>3", 3))
    qdd = rng.normal(scale=300.0, size=7)
    tau = rng.normal(scale=1.5, size=7)
    if ctrl.limits is not None and rng.random() < 0.5:  # exactly at the bounds
        tau = np.clip(tau, -ctrl.limits.tau_max, ctrl.limits.tau_max)
        qdd = np.clip(qdd, (tick.bounds.lower - v) / ctrl.dt, (tick.bounds.upper - v) / ctrl.dt)
    assert ctrl._active_limits(tick, qdd, tau) == reference_active_limits(ctrl, tick, qdd, tau)


# ---------------------------------------------------------------------- solvers
def _controller_problems(rng, count, name="ghc"):
    ctrl = controller(name, preset="paper")
    problems = []
    while len(problems) < count:
        randomize_targets(ctrl, rng)
        q, v = random_state(rng, ctrl)
        alpha = parse_hierarchy(ORDERS[rng.integers(6)], 3)
        tick = make_tick(ctrl, q, v, alpha)
        P = reference_projectors(tick, alpha, ctrl.task_dims, ctrl.eps)
        S = np.hstack(list(P))
        problems.append(ctrl._ghc_qp(tick, S))
        problems.append(ghc_module._Reduced(ctrl, tick, P, S).problem)
    return problems


@pytest.mark.parametrize("name", ["piqp", "daqp"])
def test_direct_solver_equals_qpsolvers(name, rng):
    persistent = QPSolver(name)
    assert persistent.direct
    for problem in _controller_problems(rng, 15):
        ref = solve_generic(problem, name).x
        scale = 1.0 + np.abs(ref).max()
        np.testing.assert_allclose(solve(problem, name).x, ref, rtol=0, atol=1e-9 * scale)
        # The kept workspace (dimensions alternate between the full and the reduced problem).
        np.testing.assert_allclose(persistent.solve(problem).x, ref, rtol=0, atol=1e-9 * scale)


@pytest.mark.parametrize("name", ["piqp", "daqp"])
def test_direct_solver_failures_and_options(name):
    infeasible = QuadraticProblem(
        P=np.eye(2), q=np.zeros(2), G=np.array([[1.0, 0.0], [-1.0, 0.0]]), h=np.array([-1.0, -1.0])
    )
    solver = QPSolver(name)
    with pytest.raises(QPSolveError) as info:
        solver.solve(infeasible, level=2)
    assert info.value.problem is infeasible and info.value.solver == name and info.value.level == 2
    assert info.value.solution is not None and info.value.solution.found is False
    # The workspace recovers: a feasible problem of the same dimensions solves.
    feasible = QuadraticProblem(P=infeasible.P, q=np.ones(2), G=infeasible.G, h=np.array([1.0, 1.0]))
    np.testing.assert_allclose(solver.solve(feasible).x, solve_generic(feasible, name).x, atol=1e-8)
    # Options that are no setting of the backend go through qpsolvers.
    assert not QPSolver(name, initvals=np.zeros(2)).direct
    assert QPSolver(name, verbose=False).direct == (name == "piqp")
    # Solver settings reach the backend.
    limit = {"piqp": {"max_iter": 1}, "daqp": {"iter_limit": 1}}[name]
    hard = _controller_problems(np.random.default_rng(3), 1)[0]
    with pytest.raises(QPSolveError):
        QPSolver(name, **limit).solve(hard)
    with pytest.raises(QPSolveError):
        solve_generic(hard, name, **limit)


@pytest.mark.parametrize("name", ["piqp", "daqp"])
def test_direct_solver_general_problems(name):
    """No constraints, bounds only, equalities with bounds and rows: as qpsolvers."""
    P, q = 2.0 * np.eye(3), np.array([1.0, 2.0, 3.0])
    problems = [
        QuadraticProblem(P=P, q=q),
        QuadraticProblem(P=P, q=q, lb=np.zeros(3)),
        QuadraticProblem(P=P, q=q, ub=np.full(3, -1.0)),
        QuadraticProblem(
            P=P,
            q=q,
            G=np.eye(3),
            h=np.ones(3),
            A=np.ones((1, 3)),
            b=np.ones(1),
            lb=-np.ones(3),
            ub=np.full(3, 0.5),
        ),
    ]
    solver = QPSolver(name)
    for problem in problems + problems[::-1]:  # the workspace follows changing dimensions
        ref = solve_generic(problem, name).x
        np.testing.assert_allclose(solver.solve(problem).x, ref, atol=1e-9)
        assert problem.max_violation(ref) < 1e-6


def test_other_backends_use_qpsolvers():
    problem = _controller_problems(np.random.default_rng(5), 1)[0]
    ref = solve_generic(problem, "piqp").x
    for name in ("quadprog", "proxqp"):
        solver = QPSolver(name)
        assert not solver.direct
        np.testing.assert_allclose(solver.solve(problem).x, ref, atol=1e-4 * (1 + np.abs(ref).max()))


# ---------------------------------------------------------------------- GHC's reduced QP
def _compare_ghc(ctrl, rng, count, q_scale=0.95, v_scale=0.9):
    n_active = n_clipped = 0
    for k in range(count):
        randomize_targets(ctrl, rng)
        q, v = random_state(rng, ctrl, q_scale, v_scale)
        alpha = parse_hierarchy(ORDERS[k % 6], 3)
        out = ctrl.compute(q, v, alpha)
        tick = make_tick(ctrl, q, v, alpha)
        qdd, u, slack, problem = reference_ghc(ctrl, tick)
        d = out.diagnostics
        scale = 1.0 + np.abs(qdd).max()
        np.testing.assert_allclose(d.qdd, qdd, rtol=0, atol=1e-6 * scale)
        np.testing.assert_allclose(d.qdd_task, u, rtol=0, atol=1e-6 * (1.0 + np.abs(u).max()))
        np.testing.assert_allclose(d.slack, slack, rtol=0, atol=1e-9 + 1e-6 * slack.max(initial=0.0))
        tau = tick.state.mass_matrix @ qdd + tick.state.bias
        np.testing.assert_allclose(out.tau, tau, rtol=0, atol=1e-6 * (1.0 + np.abs(tau).max()))
        # The torques are within their bounds (clipped if need be) and satisfy the equation of motion.
        residual = tick.state.mass_matrix @ d.qdd + tick.state.bias - out.tau
        np.testing.assert_allclose(residual, 0.0, atol=1e-10 * (1.0 + np.abs(out.tau).max()))
        if ctrl.limits is not None and ctrl.limits.torque:
            assert np.all(np.abs(out.tau) <= ctrl.limits.tau_max)
            n_clipped += bool(np.any(np.abs(out.tau) == ctrl.limits.tau_max))
        np.testing.assert_allclose(
            d.projectors, reference_projectors(tick, alpha, ctrl.task_dims, ctrl.eps), atol=1e-10
        )
        n_active += bool(d.active_limits)
    if ctrl.solver == "daqp" and ctrl.limits is not None and ctrl.limits.tau_max.max() < 2.0:
        assert n_clipped  # daqp's solutions sit on the torque bounds: the clipping path ran
    return n_active


@pytest.mark.parametrize("solver", ["piqp", "daqp"])
@pytest.mark.parametrize("preset", ["paper", "real"])
def test_ghc_tick_equals_eq_13_as_it_stands(solver, preset, rng):
    ctrl = controller("ghc", preset=preset, solver=solver)
    n_active = _compare_ghc(ctrl, rng, 30, q_scale=0.99, v_scale=0.99)
    assert n_active >= (10 if preset == "paper" else 1)  # limits were active in several ticks


def test_ghc_reduced_qp_without_limits_and_torque_term(rng):
    for kwargs in ({"limits": False}, {"torque_regularization": 0.0}, {"regularization": 1e-4}):
        _compare_ghc(controller("ghc", preset="real", **kwargs), rng, 12)


def test_ghc_non_strict_priorities_use_eq_13(rng, monkeypatch):
    ctrl = controller("ghc", preset="paper")
    calls = []
    monkeypatch.setattr(ghc_module, "_Reduced", lambda *a: calls.append(a) or pytest.fail("reduced"))
    a = parse_hierarchy("1>2>3", 3)
    b = parse_hierarchy("2>1>3", 3)
    alpha = 0.5 * (a + b)  # mid-transition: no task has P_i = I
    for _ in range(5):
        randomize_targets(ctrl, rng)
        q, v = random_state(rng, ctrl)
        out = ctrl.compute(q, v, alpha)
        qdd, _, _, _ = reference_ghc(ctrl, make_tick(ctrl, q, v, alpha))
        # piqp on eq. 13 as it stands: accurate to ~1e-4 relative (see reference_ghc).
        np.testing.assert_allclose(out.diagnostics.qdd, qdd, atol=2e-4 * (1 + np.abs(qdd).max()))
    assert not calls


def test_ghc_reduced_failure_falls_back_to_eq_13(monkeypatch):
    """A failed reduced QP is solved again as eq. 13, whose failure (if any) is the one reported."""
    spec = get_robot("kuka_lwr4")
    ctrl = controller("ghc", preset="paper")
    real = ctrl._run
    seen = []

    def failing(problem, level=0, slot=""):
        seen.append(slot)
        if slot == "reduced":
            raise QPSolveError("forced", problem, None, ctrl.solver, level)
        return real(problem, level, slot)

    monkeypatch.setattr(ctrl, "_run", failing)
    alpha = parse_hierarchy("1>2>3", 3)
    out = ctrl.compute(spec.home, np.zeros(7), alpha)
    assert seen == ["reduced", ""]
    qdd, _, _, _ = reference_ghc(ctrl, make_tick(ctrl, spec.home, np.zeros(7), alpha))
    np.testing.assert_allclose(out.diagnostics.qdd, qdd, atol=2e-4 * (1 + np.abs(qdd).max()))
    assert out.diagnostics.status == "optimal (1 QP retried)"  # the second attempt is reported


# ---------------------------------------------------------------------- controllers
@pytest.mark.parametrize("name", ["ghc", "hqp", "weighted"])
def test_controller_pickles_and_copies(name, rng):
    ctrl = controller(name)
    q, v = random_state(rng, ctrl)
    alpha = parse_hierarchy("1>2>3", 3)
    ref = ctrl.compute(q, v, alpha).tau  # a solver workspace exists now
    for other in (pickle.loads(pickle.dumps(ctrl)), copy.deepcopy(ctrl)):
        np.testing.assert_allclose(other.compute(q, v, alpha).tau, ref, atol=1e-12)


def test_changed_solver_options_take_effect(rng):
    ctrl = controller("ghc")
    q, v = random_state(rng, ctrl)
    alpha = parse_hierarchy("1>2>3", 3)
    ctrl.compute(q, v, alpha)
    ctrl.solver_options["max_iter"] = 1  # piqp cannot converge in one iteration
    with pytest.raises(QPSolveError):
        ctrl.compute(q, v, alpha)
    del ctrl.solver_options["max_iter"]
    ctrl.compute(q, v, alpha)


def test_force_task_tick_equals_reference(rng):
    """A 1-D task (ForceTask) among the three: shapes other than 3 and 7 rows."""
    tasks = three_tasks()
    tasks.insert(1, ForceTask("push", "ee", (0, 0, -1), 5.0))
    tasks[1].set_measured_force(2.0)
    ctrl = controller("ghc", preset="real", tasks=tasks)
    for k in range(6):
        q, v = random_state(rng, ctrl)
        order = ["1>2>3>4", "2>1>4>3", "4>3>2>1"][k % 3]
        alpha = parse_hierarchy(order, 4)
        integral = ctrl.tasks[1].integral
        out = ctrl.compute(q, v, alpha)
        ctrl.tasks[1].integral = integral  # the reference tick sees the same integrator state
        qdd, u, _, _ = reference_ghc(ctrl, make_tick(ctrl, q, v, alpha))
        np.testing.assert_allclose(out.diagnostics.qdd, qdd, atol=1e-6 * (1 + np.abs(qdd).max()))
        np.testing.assert_allclose(out.diagnostics.qdd_task, u, atol=1e-6 * (1 + np.abs(u).max()))


def test_linalg_helpers_without_lapack(monkeypatch, rng):
    from ghc_gym.controller import _linalg

    A = rng.normal(size=(9, 9))
    A = A @ A.T + np.eye(9)
    B = rng.normal(size=(9, 4))
    L = np.linalg.cholesky(A)
    b = rng.normal(size=9)
    for lapack in (_linalg.lapack, None):
        monkeypatch.setattr(_linalg, "lapack", lapack)
        np.testing.assert_allclose(_linalg.solve_spd(A.copy(), B.copy()), np.linalg.solve(A, B), atol=1e-12)
        np.testing.assert_allclose(_linalg.cholesky(A.copy()), L, atol=1e-12)
        np.testing.assert_allclose(_linalg.solve_lower_transposed(L, b), np.linalg.solve(L.T, b), atol=1e-12)
        with pytest.raises(np.linalg.LinAlgError):
            _linalg.cholesky(-A)
        with pytest.raises(np.linalg.LinAlgError):
            _linalg.solve_spd(-A, B.copy())
    eye = _linalg.identity(4)
    np.testing.assert_array_equal(eye, np.eye(4))
    assert not eye.flags.writeable


def test_task_with_wrong_jacobian_shape_is_named():
    """The cheap shape check of every tick still names a task whose Jacobian is wrong."""
    from ghc_gym.controller import Task, TaskTerms

    class Broken(Task):
        def terms(self, state, dt):
            return TaskTerms(np.zeros((2, 6)), np.zeros(2), np.zeros(2), np.zeros(2))

    tasks = three_tasks()
    tasks.append(Broken("broken", 2))
    ctrl = controller("ghc", tasks=tasks)
    with pytest.raises(ValueError, match="'broken' returned a Jacobian of shape"):
        ctrl.compute(SPEC.home, np.zeros(7), parse_hierarchy("1>2>3>4", 4))
