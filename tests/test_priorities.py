"""Priority matrices from hierarchy strings, and eq. 15 transitions."""

import itertools

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ghc_gym.controller import parse_hierarchy, strict_levels, transition_alpha, validate_alpha


def test_strict_chain():
    a = parse_hierarchy("3>2>1", 3)
    # alpha[i, j] = 1 when j is above i.
    expected = np.array([[0, 1, 1], [0, 0, 1], [0, 0, 0]], dtype=float)
    np.testing.assert_array_equal(a, expected)


def test_absent_task_is_deleted():
    a = parse_hierarchy("1>3", 3)
    assert a[1, 1] == 1.0  # task 2 deleted
    assert a[0, 1] == 0.0 and a[2, 1] == 0.0  # it restricts no task
    assert a[1, 0] == 1.0 and a[1, 2] == 1.0
    assert a[2, 0] == 1.0 and a[0, 2] == 0.0  # 1 above 3
    assert a[0, 0] == 0.0 and a[2, 2] == 0.0


def test_priority_network_is_closed_transitively():
    a = parse_hierarchy("1>2>3, 4>5>6, 2>5", 6)
    above = lambda hi, lo: a[lo - 1, hi - 1] == 1.0 and a[hi - 1, lo - 1] == 0.0  # noqa: E731
    for hi, lo in [(1, 2), (2, 3), (1, 3), (4, 5), (5, 6), (4, 6), (2, 5), (1, 5), (2, 6), (1, 6)]:
        assert above(hi, lo), (hi, lo)
    # Unrelated pairs: 0.5 both ways.
    for i, j in [(3, 4), (3, 5), (3, 6), (1, 4), (2, 4)]:
        assert a[i - 1, j - 1] == 0.5 and a[j - 1, i - 1] == 0.5, (i, j)
    assert np.all(np.diag(a) == 0)


@given(st.permutations(range(1, 6)), st.integers(1, 5), st.data())
def test_complementary_off_diagonal(perm, keep, data):
    chain = perm[:keep]
    extra = data.draw(st.lists(st.tuples(st.sampled_from(chain), st.sampled_from(chain)), max_size=3))
    pos = {t: k for k, t in enumerate(chain)}
    links = [f"{a}>{b}" for a, b in extra if pos[a] < pos[b]]
    text = ", ".join([">".join(map(str, chain)), *links])
    a = parse_hierarchy(text, 5)
    off = ~np.eye(5, dtype=bool)
    np.testing.assert_allclose((a + a.T)[off], 1.0)
    for t in range(1, 6):
        assert a[t - 1, t - 1] == (0.0 if t in chain else 1.0)
    for hi, lo in itertools.combinations(chain, 2):
        assert a[lo - 1, hi - 1] == 1.0


@pytest.mark.parametrize(
    "text, match",
    [
        ("1>2, 2>1", "cycle"),
        ("1>2>3>1", "cycle"),
        ("1>4", "unknown task 4"),
        ("0>1", "unknown task 0"),
        ("1>>2", "syntax"),
        ("a>b", "syntax"),
        ("1>2>1", "cycle"),
        ("", "empty"),
        ("  ", "empty"),
    ],
)
def test_invalid_hierarchies(text, match):
    with pytest.raises(ValueError, match=match):
        parse_hierarchy(text, 3)


def test_transition_endpoints_and_shape():
    a0 = parse_hierarchy("3>2>1", 3)
    a1 = parse_hierarchy("1>2>3", 3)
    np.testing.assert_array_equal(transition_alpha(a0, a1, 0.0, 1.0, 3.0), a0)
    np.testing.assert_array_equal(transition_alpha(a0, a1, 1.0, 1.0, 3.0), a0)
    np.testing.assert_allclose(transition_alpha(a0, a1, 3.0, 1.0, 3.0), a1, atol=1e-15)
    np.testing.assert_array_equal(transition_alpha(a0, a1, 9.0, 1.0, 3.0), a1)
    mid = transition_alpha(a0, a1, 2.0, 1.0, 3.0)
    np.testing.assert_allclose(mid, 0.5 * (a0 + a1), atol=1e-15)
    # eq. 15 at a quarter of the way: 0.5 - 0.5 cos(pi / 4)
    s = 0.5 - 0.5 * np.cos(np.pi / 4)
    np.testing.assert_allclose(transition_alpha(a0, a1, 1.5, 1.0, 3.0), a0 + (a1 - a0) * s)


@given(st.lists(st.floats(0.0, 1.0), min_size=2, max_size=30))
def test_transition_is_monotone_and_complementary(ts):
    a0 = parse_hierarchy("2>1>3", 3)
    a1 = parse_hierarchy("1>2>3", 3)
    values = [transition_alpha(a0, a1, t, 0.2, 0.7)[1, 0] for t in sorted(ts)]
    assert all(b >= a - 1e-15 for a, b in zip(values, values[1:], strict=False))
    for t in ts:
        a = transition_alpha(a0, a1, t, 0.2, 0.7)
        np.testing.assert_allclose(a[0, 1] + a[1, 0], 1.0)


def test_transition_step_and_errors():
    a0 = np.zeros((2, 2))
    a1 = np.ones((2, 2))
    np.testing.assert_array_equal(transition_alpha(a0, a1, 0.99, 1.0, 1.0), a0)
    np.testing.assert_array_equal(transition_alpha(a0, a1, 1.0, 1.0, 1.0), a1)
    with pytest.raises(ValueError, match="before its start"):
        transition_alpha(a0, a1, 0.0, 2.0, 1.0)
    with pytest.raises(ValueError, match="alpha_to"):
        transition_alpha(a0, np.ones((3, 3)), 0.0, 0.0, 1.0)


@pytest.mark.parametrize(
    "alpha, match",
    [
        (np.zeros((2, 3)), "square"),
        (np.full((2, 2), np.nan), "NaN"),
        (np.full((2, 2), 1.5), r"\[0, 1\]"),
        (-np.ones((2, 2)), r"\[0, 1\]"),
    ],
)
def test_validate_alpha_errors(alpha, match):
    with pytest.raises(ValueError, match=match):
        validate_alpha(alpha)


def test_strict_levels():
    assert strict_levels(parse_hierarchy("3>2>1", 3)) == [[2], [1], [0]]
    assert strict_levels(parse_hierarchy("1>3", 3)) == [[0], [2]]
    assert strict_levels(parse_hierarchy("1>2>3, 4>5>6, 2>5", 6)) == [[0, 3], [1], [2], [4], [5]]
    soft = parse_hierarchy("1>2>3", 3)
    soft[1, 0], soft[0, 1] = 0.7, 0.3  # still rounds to 1 above 2
    assert strict_levels(soft) == [[0], [1], [2]]


@given(
    a=st.floats(-1.0, 3.0),
    b=st.floats(-1.0, 3.0),
    duration=st.floats(1e-3, 2.0),
)
def test_transition_profile_is_eq_15s_monotone_cosine(a, b, duration):
    """The share done: 0 before the start, 1 after the end, 0.5 half-way, never decreasing."""
    from ghc_gym.controller.priorities import transition_profile

    lo, hi = sorted((a, b))
    s_lo, s_hi = transition_profile(lo, duration), transition_profile(hi, duration)
    assert 0.0 <= s_lo <= s_hi <= 1.0
    assert transition_profile(-1e-9, duration) == 0.0 and transition_profile(duration, duration) == 1.0
    assert transition_profile(duration / 2, duration) == pytest.approx(0.5, abs=1e-12)
    expected = 0.5 - 0.5 * np.cos(np.pi * min(max(hi / duration, 0.0), 1.0))
    assert s_hi == pytest.approx(expected, abs=1e-15)
    # No duration: a step at the start.
    assert transition_profile(-1e-9, 0.0) == 0.0 and transition_profile(0.0, 0.0) == 1.0
