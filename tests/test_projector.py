"""Generalized projector (Algorithms 1 and 2): properties over random Jacobians and priorities."""

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from ghc_gym.controller import _engine, generalized_projector, generalized_projectors, orthonormal_basis
from ghc_gym.controller.projector import DEFAULT_EPS

seeds = st.integers(0, 2**32 - 1)


def random_jacobian(rng, m, n, n_dependent=0):
    """Random rows, some replaced by exact duplicates or combinations of earlier rows."""
    J = rng.normal(size=(m, n))
    for _ in range(n_dependent):
        k = rng.integers(1, m)
        coeffs = rng.normal(size=k)
        J[k] = coeffs @ J[:k] if rng.random() < 0.7 else J[rng.integers(0, k)]
    return J


def well_separated(J, eps=DEFAULT_EPS):
    """True if no row's remainder lies within a factor 1e3 of eps (no threshold ambiguity)."""
    B = np.zeros((0, J.shape[1]))
    for row in J:
        rem = row - B.T @ (B @ row)
        norm = np.linalg.norm(rem)
        if 1e-3 * eps < norm < 1e3 * eps:
            return False
        if norm > eps:
            B = np.vstack([B, rem / norm])
        if B.shape[0] == J.shape[1]:
            break
    return True


@given(seed=seeds, m=st.integers(1, 14), n=st.integers(1, 9), dep=st.integers(0, 4))
def test_basis_is_orthonormal_and_spans_rows(seed, m, n, dep):
    rng = np.random.default_rng(seed)
    J = random_jacobian(rng, m, n, dep if m > 1 else 0)
    assume(well_separated(J))
    B, origin = orthonormal_basis(J)
    r = np.linalg.matrix_rank(J, tol=1e-9)
    assert B.shape == (r, n)
    np.testing.assert_allclose(B @ B.T, np.eye(r), atol=1e-10)
    # Same row space: projecting J onto span(B) leaves nothing.
    np.testing.assert_allclose(J - J @ B.T @ B, 0.0, atol=1e-9)
    # origin: increasing indices of independent rows, each basis row starting from its origin row.
    assert np.all(np.diff(origin) > 0)
    assert np.linalg.matrix_rank(J[origin], tol=1e-9) == r
    for i, k in enumerate(origin):
        assert B[i] @ J[k] > 0.0  # Gram-Schmidt keeps the direction of the original row


def test_duplicate_and_dependent_rows():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(2, 7))
    J = np.vstack([a, a, 2 * a - b, b, a + b, np.zeros(7)])
    B, origin = orthonormal_basis(J)
    assert list(origin) == [0, 2]
    assert B.shape == (2, 7)
    # A projector over those rows removes exactly that 2-D subspace.
    P = generalized_projector(J, np.ones(6))
    np.testing.assert_allclose(J @ P, 0.0, atol=1e-12)
    assert np.isclose(np.trace(P), 5.0)


def test_rank_two_elbow_jacobian():
    """The LWR elbow moves on a sphere around joint 2: its 3x7 Jacobian has rank 2."""
    from ghc_gym.robots import get_robot

    spec = get_robot("kuka_lwr4")
    model = spec.robot_model("real")
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(-spec.q_limit, spec.q_limit)
        J = model.compute(q, np.zeros(7)).frame("elbow").jacobian[:3]
        s = np.linalg.svd(J, compute_uv=False)
        if s[1] < 1e-3:
            continue  # elbow on the J1 axis: rank 1
        B, origin = orthonormal_basis(J)
        assert B.shape[0] == 2
        P = generalized_projector(J, np.ones(3))
        np.testing.assert_allclose(J @ P, 0.0, atol=1e-10)


@given(seed=seeds, dims=st.lists(st.integers(1, 4), min_size=1, max_size=4), n=st.integers(2, 9))
def test_zero_priorities_give_identity(seed, dims, n):
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(sum(dims), n))
    np.testing.assert_array_equal(generalized_projector(J, np.zeros(sum(dims))), np.eye(n))
    alpha = np.zeros((len(dims), len(dims)))
    np.testing.assert_array_equal(
        generalized_projectors(J, alpha, dims), np.tile(np.eye(n), (len(dims), 1, 1))
    )


@given(
    seed=seeds,
    dims=st.lists(st.integers(1, 5), min_size=1, max_size=4),
    n=st.integers(2, 9),
    dep=st.integers(0, 3),
)
def test_projector_symmetric_with_eigenvalues_in_unit_interval(seed, dims, n, dep):
    rng = np.random.default_rng(seed)
    m = sum(dims)
    J = random_jacobian(rng, m, n, dep if m > 1 else 0)
    a_rows = np.repeat(rng.choice([0.0, 0.2, 0.5, 0.9, 1.0], size=len(dims)), dims)
    a_rows = np.where(rng.random(m) < 0.3, rng.random(m), a_rows)
    P = generalized_projector(J, a_rows)
    np.testing.assert_allclose(P, P.T, atol=1e-12)
    eig = np.linalg.eigvalsh(P)
    assert eig.min() >= -1e-10 and eig.max() <= 1 + 1e-10


@given(seed=seeds, dims=st.lists(st.integers(1, 4), min_size=1, max_size=4), n=st.integers(4, 9))
def test_self_priority_one_cancels_the_task(seed, dims, n):
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(sum(dims), n))
    offsets = np.cumsum([0, *dims])
    for i in range(len(dims)):
        a_rows = np.zeros(sum(dims))
        a_rows[offsets[i] : offsets[i + 1]] = 1.0
        P = generalized_projector(J, a_rows)
        np.testing.assert_allclose(J[offsets[i] : offsets[i + 1]] @ P, 0.0, atol=1e-10)


@given(seed=seeds, x=st.floats(0.05, 0.95), n=st.integers(3, 9))
def test_continuous_where_two_priorities_cross(seed, x, n):
    """Swapping which of two tasks sorts first changes P by O(delta) only."""
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(3 + 2 + 2, n))
    rest = rng.uniform(0, 1, size=2)
    for delta in (1e-3, 1e-6):
        a_up = np.repeat([x + delta, x, rest[0]], [3, 2, 2])
        a_dn = np.repeat([x, x + delta, rest[0]], [3, 2, 2])
        a_eq = np.repeat([x, x, rest[0]], [3, 2, 2])
        P_up, P_dn, P_eq = (generalized_projector(J, a) for a in (a_up, a_dn, a_eq))
        assert np.abs(P_up - P_dn).max() < 10 * delta * n
        assert np.abs(P_up - P_eq).max() < 10 * delta * n


@given(
    seed=seeds,
    dims=st.lists(st.integers(1, 7), min_size=1, max_size=5),
    n=st.integers(2, 9),
    dep=st.integers(0, 4),
    mode=st.sampled_from(["strict", "random", "mixed"]),
)
def test_compiled_projectors_equal_algorithms_1_and_2(seed, dims, n, dep, mode):
    """The compiled engine's Algorithms 1 and 2 against the plain ones, on well-separated stacks."""
    rng = np.random.default_rng(seed)
    nt = len(dims)
    m = sum(dims)
    J = random_jacobian(rng, m, n, dep if m > 1 else 0)
    order = rng.permutation(nt)
    if mode == "strict":
        rank = np.empty(nt, int)
        rank[order] = np.arange(nt)
        alpha = (rank[None, :] < rank[:, None]).astype(float)
    elif mode == "random":
        alpha = rng.random((nt, nt))
    else:
        alpha = rng.choice([0.0, 0.5, 1.0, 0.3], size=(nt, nt))
    if rng.random() < 0.3:
        np.fill_diagonal(alpha, rng.choice([0.0, 1.0], size=nt))
    row_task = np.repeat(np.arange(nt), dims)
    for i in range(nt):
        assume(well_separated(J[np.argsort(-alpha[i, row_task], kind="stable")]))
    compiled = _engine.generalized_projectors(np.ascontiguousarray(J), alpha, dims, DEFAULT_EPS)
    reference = generalized_projectors(J, alpha, dims)
    for i in range(nt):
        np.testing.assert_allclose(reference[i], generalized_projector(J, alpha[i, row_task]), atol=0)
        np.testing.assert_allclose(compiled[i], reference[i], atol=1e-10)


def test_invalid_inputs():
    J = np.ones((2, 3))
    with pytest.raises(ValueError, match="alpha_rows"):
        generalized_projector(J, np.ones(3))
    with pytest.raises(ValueError, match="alpha_rows"):
        generalized_projector(J, np.array([0.5, 1.5]))
    with pytest.raises(ValueError, match="eps"):
        orthonormal_basis(J, eps=0.0)
    with pytest.raises(ValueError, match="rows"):
        generalized_projectors(J, np.zeros((1, 1)), [3])
