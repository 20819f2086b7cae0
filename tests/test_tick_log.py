"""The tick log keeps each tick's applied and commanded torques and state, whatever their mix."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ghc_gym.envs.tick_log import TickLog


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.lists(st.booleans(), min_size=1, max_size=20), min_size=1, max_size=3),
    st.integers(0, 2**31),
)
def test_rows_match_what_was_added(steps, seed):
    """Each step's rows are the ticks added, with the commanded torque either the applied array
    itself (not copied) or another one, mixed in any order across ticks and steps."""
    rng = np.random.default_rng(seed)
    log = TickLog(3)
    for delayed in steps:
        log.start_step()
        expected = {key: [] for key in ("tau", "q", "v", "qacc", "commanded")}
        for is_delayed in delayed:
            tau, q, v, qacc = (rng.normal(size=3) for _ in range(4))
            commanded = rng.normal(size=3) if is_delayed else tau
            log.add(tau, q, v, qacc, commanded)
            for key, value in zip(expected, (tau, q, v, qacc, commanded), strict=True):
                expected[key].append(value.copy())
            tau[:] = np.nan  # the log keeps copies, not the caller's arrays
        assert log.count == len(delayed)
        for key, rows in expected.items():
            np.testing.assert_array_equal(getattr(log, key), np.array(rows), err_msg=key)
