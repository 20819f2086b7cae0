"""The compiled tick's own QP solver against eiquadprog (the maintained Goldfarb-Idnani solver,
linked from its package) and DAQP (built into the engine, the tick's other solver), on QPs recorded
from closed-loop env ticks: the same optimum."""

import gymnasium as gym
import numpy as np
import pytest

import ghc_gym  # noqa: F401
from ghc_gym.controller import _engine


def recorded(env_id, preset, steps=30, seed=0):
    """The reduced QPs of ``steps`` env steps (random actions) as the compiled tick solved them."""
    env = gym.make(env_id, preset=preset)
    ctrl = env.unwrapped.controller
    compute, problems = ctrl.compute, []

    def recording(*args):
        out = compute(*args)
        problems.append(ctrl._fast.last_problem())
        return out

    ctrl.compute = recording
    env.reset(seed=seed)
    env.action_space.seed(seed)
    for _ in range(steps):
        env.step(env.action_space.sample())
    return problems, ctrl.model.nv


@pytest.mark.parametrize("env_id", ["ghc_gym/KukaObstacle-v1", "ghc_gym/KukaForce-v1"])
@pytest.mark.parametrize("preset", ["paper", "real"])
def test_the_own_solver_eiquadprog_and_daqp_agree_on_recorded_ticks(env_id, preset):
    problems, n = recorded(env_id, preset)
    active_seen = 0
    for qp in problems[::3]:
        m = qp.G.shape[0]
        own = _engine.solve_recorded("dual_active_set", qp.P, qp.q, qp.G, qp.h, n, m - n, 1)
        lib = _engine.solve_recorded("eiquadprog", qp.P, qp.q, qp.G, qp.h, n, m - n, 1)
        assert own[0] == 0 and lib[0] == 0
        # Both exact active-set methods on a strictly convex QP: the same optimum, up to rounding
        # amplified by the conditioning (P's eigenvalues span ~1e-2 to ~1e8 with the slack rows).
        scale = max(1.0, np.abs(own[1]).max())
        np.testing.assert_allclose(lib[1], own[1], atol=1e-8 * scale)
        # DAQP as the tick calls it: an exact active-set optimum too (largest difference seen over
        # 6,000 recorded QPs: 3e-12).
        daqp = _engine.solve_recorded("daqp", qp.P, qp.q, qp.G, qp.h, n, m - n, 1)
        assert daqp[0] == 0
        np.testing.assert_allclose(daqp[1], own[1], atol=1e-8 * scale)
        active_seen += own[3] > n  # more than the slacks' bounds
    assert active_seen > 0 or preset == "real"  # the paper's limits bind on these envs


def test_solve_recorded_refuses_what_it_cannot_solve():
    with pytest.raises(ValueError, match="solver must be"):
        _engine.solve_recorded("gurobi", np.eye(2), np.zeros(2), np.zeros((0, 2)), np.zeros(0), 0, -1, 1)
    with pytest.raises(ValueError, match="must agree"):
        _engine.solve_recorded("eiquadprog", np.eye(2), np.zeros(3), np.zeros((0, 2)), np.zeros(0), 0, -1, 1)
    # An infeasible problem: x <= -1 and -x <= -1 (x >= 1).
    G, h = np.array([[1.0], [-1.0]]), np.array([-1.0, -1.0])
    for name in ("dual_active_set", "daqp", "eiquadprog"):
        assert _engine.solve_recorded(name, np.eye(1), np.zeros(1), G, h, 0, -1, 1)[0] != 0
