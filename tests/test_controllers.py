"""GHC, HQP and weighted-QP controllers: hierarchy properties, references, constraints."""

import itertools

import numpy as np
import pytest
from helpers import (
    SPEC,
    controller,
    limits_feasible,
    random_state,
    randomize_targets,
    three_tasks,
    well_conditioned,
)

from ghc_gym.controller import (
    CONTROLLERS,
    QPSolveError,
    available_solvers,
    generalized_projector,
    make_controller,
    parse_hierarchy,
    task_weights,
)
from ghc_gym.robots import get_robot

ORDERS = [list(p) for p in itertools.permutations(range(3))]  # 0-based, highest first


def alpha_of(order):
    return parse_hierarchy(">".join(str(i + 1) for i in order), 3)


def states(ctrl, rng, count, **kwargs):
    found = 0
    while found < count:
        q, v = random_state(rng, **kwargs)
        if well_conditioned(ctrl, q):
            randomize_targets(ctrl, rng)
            found += 1
            yield q, v


@pytest.mark.parametrize("order", ORDERS, ids=lambda o: ">".join(str(i + 1) for i in o))
def test_strict_order_projectors(order, rng):
    ctrl = controller("ghc", limits=False)
    alpha = alpha_of(order)
    for q, v in states(ctrl, rng, 5):
        out = ctrl.compute(q, v, alpha)
        P = out.diagnostics.projectors
        J = [t.terms(ctrl.model.compute(q, v), ctrl.dt).jacobian for t in ctrl.tasks]
        for level, i in enumerate(order):
            for k in order[:level]:  # every task above i
                np.testing.assert_allclose(J[k] @ P[i], 0.0, atol=1e-9)
        for hi, lo in zip(order, order[1:], strict=False):
            np.testing.assert_allclose(P[hi] @ P[lo], P[lo], atol=1e-9)
        np.testing.assert_allclose(P[order[0]], np.eye(7), atol=0)


def _task_accelerations(ctrl, q, v, qdd):
    state = ctrl.model.compute(q, v)
    return [t.terms(state, ctrl.dt).jacobian @ qdd for t in ctrl.tasks]


@pytest.mark.parametrize("order", ORDERS, ids=lambda o: ">".join(str(i + 1) for i in o))
def test_lower_target_cannot_change_higher_tasks_without_coupling(order, rng):
    ctrl = controller("ghc", limits=False, torque_regularization=0.0)
    alpha = alpha_of(order)
    # Change one lower task's target at a time; every task above it must not notice.
    for q, v in states(ctrl, rng, 6):
        out0 = ctrl.compute(q, v, alpha)
        base = out0.diagnostics.qdd
        acc0 = _task_accelerations(ctrl, q, v, base)
        for level in range(1, 3):
            task = ctrl.tasks[order[level]]
            saved = task.target.copy()
            task.set_target(saved + rng.normal(scale=0.3, size=saved.size))
            qdd = ctrl.compute(q, v, alpha).diagnostics.qdd
            task.set_target(saved)
            acc = _task_accelerations(ctrl, q, v, qdd)
            if np.abs(out0.diagnostics.projectors[order[level]]).max() > 1e-6:
                assert np.abs(qdd - base).max() > 1e-3  # the change does reach the robot
            for k in order[:level]:
                scale = 1.0 + np.abs(acc0[k]).max()
                np.testing.assert_allclose(acc[k], acc0[k], atol=1e-6 * scale)


def _coupling_bound(ctrl, q, v, alpha, order, level_k, dqdd):
    """||J_k dqdd|| <= w_tau sum_{i at/above k} ||J_k P_i D_i^-1 P_i M^2|| ||dqdd||.

    Derivation: changing a lower task's target changes the gradient in its block only, so for
    every other block i the optimality condition reads D_i du_i + w_tau P_i M^2 dqdd = 0 with
    D_i = J_i^T J_i + w_r I; J_k P_i = 0 for i below k, hence
    J_k dqdd = -w_tau sum_{i at/above k} J_k P_i D_i^-1 P_i M^2 dqdd.
    """
    state = ctrl.model.compute(q, v)
    terms = [t.terms(state, ctrl.dt) for t in ctrl.tasks]
    J = np.vstack([t.jacobian for t in terms])
    rows = np.repeat(np.arange(3), ctrl.task_dims)
    M2 = state.mass_matrix @ state.mass_matrix
    k = order[level_k]
    total = 0.0
    for i in order[: level_k + 1]:
        P = generalized_projector(J, alpha[i, rows])
        D = terms[i].jacobian.T @ terms[i].jacobian + ctrl.regularization * np.eye(7)
        total += np.linalg.norm(terms[k].jacobian @ P @ np.linalg.solve(D, P @ M2), 2)
    return ctrl.torque_regularization * total * np.linalg.norm(dqdd)


@pytest.mark.parametrize("order", ORDERS, ids=lambda o: ">".join(str(i + 1) for i in o))
def test_lower_target_effect_within_derived_bound_with_coupling(order, rng):
    ctrl = controller("ghc", limits=False)  # torque regularization = w_r = 0.01 couples tasks
    alpha = alpha_of(order)
    for q, v in states(ctrl, rng, 4):
        base = ctrl.compute(q, v, alpha).diagnostics.qdd
        acc0 = _task_accelerations(ctrl, q, v, base)
        low = ctrl.tasks[order[2]]
        saved = low.target.copy()
        low.set_target(saved + rng.normal(scale=0.5, size=saved.size))
        qdd = ctrl.compute(q, v, alpha).diagnostics.qdd
        low.set_target(saved)
        acc = _task_accelerations(ctrl, q, v, qdd)
        for level_k in range(2):
            k = order[level_k]
            bound = _coupling_bound(ctrl, q, v, alpha, order, level_k, qdd - base)
            assert np.linalg.norm(acc[k] - acc0[k]) <= bound + 1e-6


def test_top_task_matches_hqp_and_lower_gap_is_reported(rng, record_property):
    ghc = controller("ghc", limits=False, regularization=1e-6)
    hqp = controller("hqp", limits=False, regularization=1e-6, tasks=ghc.tasks)
    gaps = {}
    for order in ORDERS:
        alpha = alpha_of(order)
        rel = []
        for q, v in states(ghc, rng, 5):
            state = ghc.model.compute(q, v)
            terms = [t.terms(state, ghc.dt) for t in ghc.tasks]
            qg = ghc.compute(q, v, alpha).diagnostics.qdd
            qh = hqp.compute(q, v, alpha).diagnostics.qdd
            top = terms[order[0]]
            err_g = top.jacobian @ qg + top.drift - top.desired_acceleration
            err_h = top.jacobian @ qh + top.drift - top.desired_acceleration
            assert np.linalg.norm(err_g - err_h) <= 1e-3 * np.linalg.norm(top.desired_acceleration)
            for i in order[1:]:
                t = terms[i]
                eg = np.linalg.norm(t.jacobian @ qg + t.drift - t.desired_acceleration)
                eh = np.linalg.norm(t.jacobian @ qh + t.drift - t.desired_acceleration)
                rel.append((eg - eh) / max(eh, 1e-9))
        gaps[">".join(str(i + 1) for i in order)] = float(np.median(rel))
    record_property("lower_task_relative_gap_median", gaps)
    print("median relative gap of lower-task acceleration errors, GHC vs HQP:", gaps)


def _ghc_least_squares(ctrl, q, v, alpha):
    """Eq. 13's cost written plainly and solved by dense least squares (no limits)."""
    state = ctrl.model.compute(q, v)
    terms = [t.terms(state, ctrl.dt) for t in ctrl.tasks]
    J = np.vstack([t.jacobian for t in terms])
    rows = np.repeat(np.arange(3), ctrl.task_dims)
    S = np.hstack([generalized_projector(J, alpha[i, rows]) for i in range(3)])
    w_r, w_t, d = ctrl.regularization, ctrl.torque_regularization, ctrl.damping
    A_rows, y_rows = [], []
    for i, t in enumerate(terms):
        R = np.zeros((t.jacobian.shape[0], 21))
        R[:, 7 * i : 7 * i + 7] = t.jacobian
        A_rows.append(R)
        y_rows.append(t.desired_acceleration - t.drift)
    A_rows.append(np.sqrt(w_r) * np.eye(21))
    y_rows.append(-np.sqrt(w_r) * d * np.tile(v, 3))
    A_rows.append(np.sqrt(w_t) * state.mass_matrix @ S)
    y_rows.append(np.zeros(7))
    u = np.linalg.lstsq(np.vstack(A_rows), np.concatenate(y_rows), rcond=None)[0]
    return S @ u, u


def _weighted_least_squares(ctrl, q, v, alpha):
    state = ctrl.model.compute(q, v)
    terms = [t.terms(state, ctrl.dt) for t in ctrl.tasks]
    w = task_weights(alpha, ctrl.weight_ratio)
    A_rows = [np.sqrt(wi) * t.jacobian for wi, t in zip(w, terms, strict=True)]
    y_rows = [np.sqrt(wi) * (t.desired_acceleration - t.drift) for wi, t in zip(w, terms, strict=True)]
    A_rows += [
        np.sqrt(ctrl.regularization) * np.eye(7),
        np.sqrt(ctrl.torque_regularization) * state.mass_matrix,
    ]
    y_rows += [-np.sqrt(ctrl.regularization) * ctrl.damping * v, np.zeros(7)]
    return np.linalg.lstsq(np.vstack(A_rows), np.concatenate(y_rows), rcond=None)[0]


def _nullspace_cascade(ctrl, q, v, order):
    """Classical strict hierarchy by pseudo-inverses in successive null spaces."""
    state = ctrl.model.compute(q, v)
    terms = [t.terms(state, ctrl.dt) for t in ctrl.tasks]
    qdd = np.zeros(7)
    N = np.eye(7)
    for i in order:
        J = terms[i].jacobian
        b = terms[i].desired_acceleration - terms[i].drift
        JN = J @ N
        U, sv, Vt = np.linalg.svd(JN, full_matrices=False)
        keep = sv > 1e-8  # absolute: a fully masked task has J N of rounding-error size
        pinv = (Vt[keep].T / sv[keep]) @ U[:, keep].T
        qdd = qdd + pinv @ (b - J @ qdd)
        N = N - pinv @ JN
    return qdd


@pytest.mark.parametrize("limits", [True, False], ids=["real-limits", "no-limits"])
def test_qp_equals_dense_least_squares_when_no_limit_is_active(limits, rng):
    ghc = controller("ghc", preset="real", limits=limits)
    weighted = controller("weighted", preset="real", limits=limits, tasks=ghc.tasks)
    # The pseudo-inverse cascade needs a vanishing regularization, which lets HQP ask for
    # thousands of rad/s^2 near singular states: compare it without limits.
    hqp = controller("hqp", preset="real", limits=False, tasks=ghc.tasks, regularization=1e-9)
    checked = 0
    for q, v in states(ghc, rng, 30, v_scale=0.05):
        alpha = alpha_of(ORDERS[rng.integers(len(ORDERS))])
        out = ghc.compute(q, v, alpha)
        if out.diagnostics.active_limits:
            continue
        checked += 1
        qdd_ref, u_ref = _ghc_least_squares(ghc, q, v, alpha)
        np.testing.assert_allclose(out.diagnostics.qdd, qdd_ref, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(out.diagnostics.qdd_task.ravel(), u_ref, rtol=1e-5, atol=1e-5)
        w_out = weighted.compute(q, v, alpha)
        if not w_out.diagnostics.active_limits:
            np.testing.assert_allclose(
                w_out.diagnostics.qdd, _weighted_least_squares(weighted, q, v, alpha), rtol=1e-6, atol=1e-6
            )
        h_out = hqp.compute(q, v, alpha)
        order = [lvl[0] for lvl in h_out.diagnostics.levels]
        ref = _nullspace_cascade(hqp, q, v, order)
        np.testing.assert_allclose(h_out.diagnostics.qdd, ref, rtol=1e-4, atol=1e-4 * (1 + np.abs(ref).max()))
    assert checked >= 10


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
@pytest.mark.parametrize("preset", ["paper", "real"])
def test_hard_constraints_and_exact_slacks(name, preset, rng):
    ctrl = controller(name, preset=preset)
    n_active = 0
    for k, (q, _) in enumerate(states(ctrl, rng, 25, q_scale=0.97)):
        v = rng.uniform(-0.99, 0.99, 7) * ctrl.limits.v_max
        Jc = rng.normal(size=(3, 7)) if k % 3 == 0 else None
        w = rng.normal(scale=2.0, size=3) if Jc is not None else None
        alpha = alpha_of(ORDERS[k % 6])
        out = ctrl.compute(q, v, alpha, Jc, w)
        d = out.diagnostics
        state = ctrl.model.compute(q, v)
        contact = Jc.T @ w if Jc is not None else np.zeros(7)
        residual = state.mass_matrix @ d.qdd + state.bias - out.tau - contact
        np.testing.assert_allclose(residual, 0.0, atol=1e-6 * (1 + ctrl.limits.tau_max.max()))
        assert np.all(np.abs(out.tau) <= ctrl.limits.tau_max)
        if limits_feasible(ctrl, q, v, contact):
            assert d.slack.max() < 1e-8, (d.slack, d.active_limits)
        n_active += bool(d.active_limits)
    assert n_active >= 3  # the check exercised active limits


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_solution_from_10_percent_past_velocity_bound(name):
    ctrl = controller(name, preset="paper")
    q = SPEC.home.copy()
    n_slack = 0
    for joint in range(7):
        for sign in (1.0, -1.0):
            v = np.zeros(7)
            v[joint] = 1.1 * sign * ctrl.limits.v_max[joint]
            out = ctrl.compute(q, v, alpha_of([0, 1, 2]))
            d = out.diagnostics
            assert np.all(np.isfinite(out.tau)) and np.all(np.abs(out.tau) <= ctrl.limits.tau_max)
            assert sign * d.qdd[joint] < 0.0  # it brakes
            np.testing.assert_allclose(np.delete(d.slack, joint), 0.0, atol=1e-9)
            if limits_feasible(ctrl, q, v):  # light distal joints brake in one tick
                assert d.slack[joint] < 1e-9
            else:  # braking to the bound in one tick needs ~120 rad/s^2: beyond 1.5 N m
                assert d.slack[joint] > 0.0
                names = ("v_max", "q_max") if sign > 0 else ("v_min", "q_min")  # q_: braking row
                assert any(f"{b}[joint{joint + 1}]" in d.active_limits for b in names)
                n_slack += 1
    assert n_slack >= 6
    # Several joints past their bounds at once: still a solution within the torque bounds.
    v = 1.1 * ctrl.limits.v_max * np.array([1, -1, 1, -1, 1, -1, 1])
    out = ctrl.compute(q, v, alpha_of([0, 1, 2]))
    # The heavy proximal joints cannot brake to their bounds in one tick; the light distal ones can.
    assert np.all(np.abs(out.tau) <= ctrl.limits.tau_max) and out.diagnostics.slack[:4].min() > 0


def test_failed_solve_raises_typed_error_with_problem():
    spec = get_robot("kuka_lwr4")
    model = spec.robot_model("real")  # gravity on
    lim = spec.limits("paper")  # 1.5 N m cannot hold the arm
    ctrl = make_controller("ghc", model, three_tasks(), lim)
    deleted = np.ones((3, 3))  # every task deleted: qdd = 0 is forced, tau = h(q) > 1.5 N m
    with pytest.raises(QPSolveError) as info:
        ctrl.compute(spec.home, np.zeros(7), deleted)
    assert info.value.solver == ctrl.solver == "dual_active_set"
    problem = info.value.problem  # the reduced QP over [xi; s]: qdd is fixed, nothing is free
    assert problem.P.shape == (7, 7) and problem.G.shape[1] == 7
    for solver in ("piqp", "quadprog"):
        reference = make_controller("ghc", model, three_tasks(), lim, solver=solver)
        with pytest.raises(QPSolveError) as info:
            reference.compute(spec.home, np.zeros(7), deleted)
        assert info.value.problem is not None and info.value.solver == solver


def test_bad_inputs_raise_clear_errors():
    ctrl = controller("ghc")
    q, v = SPEC.home, np.zeros(7)
    with pytest.raises(ValueError, match="alpha"):
        ctrl.compute(q, v, np.zeros((2, 2)))
    with pytest.raises(ValueError, match="finite"):
        ctrl.compute(np.full(7, np.nan), v, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="contact_jacobian"):
        ctrl.compute(q, v, np.zeros((3, 3)), np.zeros((3, 7)), np.zeros(2))
    with pytest.raises(ValueError, match="installed"):
        controller("ghc", solver="nope")
    with pytest.raises(ValueError, match="unknown controller"):
        make_controller("lqr", ctrl.model, ctrl.tasks)
    with pytest.raises(TypeError):
        controller("ghc", not_an_option=1)


def test_solvers_agree(rng):
    names = [s for s in ("piqp", "daqp", "quadprog", "proxqp") if s in available_solvers()]
    assert "piqp" in names
    base = controller("ghc", preset="paper")
    # The qpsolvers backends on eq. 13 as it stands (the reference engine; "daqp" alone would run
    # on the compiled engine).
    others = {
        s: controller("ghc", preset="paper", solver=s, tasks=base.tasks, engine="reference") for s in names
    }
    from ghc_gym.controller import next_velocity_bounds

    for k, (q, v) in enumerate(states(base, rng, 8, v_scale=0.6)):
        # Within every bound: from past one, the slack penalty grows and proxqp fails at times.
        b = next_velocity_bounds(base.limits, q, v)
        v = np.clip(v, 0.9 * b.lower, 0.9 * b.upper)
        alpha = alpha_of(ORDERS[k % 6])
        ref = base.compute(q, v, alpha)
        for s, ctrl in others.items():
            tau = ctrl.compute(q, v, alpha).tau
            np.testing.assert_allclose(tau, ref.tau, atol=2e-4, err_msg=s)


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_repeated_solves_without_limits_agree_across_solvers(name, rng):
    """Consecutive ticks with no inequality rows (only the equation of motion)."""
    names = [s for s in ("daqp", "quadprog", "proxqp") if s in available_solvers()]
    base = controller(name, limits=False)
    others = [controller(name, limits=False, solver=s, tasks=base.tasks, engine="reference") for s in names]
    for k, (q, v) in enumerate(states(base, rng, 6)):
        alpha = alpha_of(ORDERS[k % 6])
        ref = base.compute(q, v, alpha).tau
        for ctrl in others:
            tol = 1e-5 * (1 + np.abs(ref).max())  # proxqp stops at ~1e-6 relative accuracy
            np.testing.assert_allclose(ctrl.compute(q, v, alpha).tau, ref, atol=tol, err_msg=ctrl.solver)
