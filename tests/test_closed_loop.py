"""Closed loop in MuJoCo at 1 kHz: the controller drives the simulated LWR to its targets.

Tolerance: the paper reports ~1e-6 m for the top task; with kp = 30, kd = 20 the slow closed-loop
pole is at -1.63 1/s, so 8 s after a start 0.34 m away the PD error alone is ~1e-6 m. We require
1e-4 m (and record the figure reached).
"""

import numpy as np
import pytest
from helpers import elbow_target, three_tasks

from ghc_gym.controller import make_controller, parse_hierarchy
from ghc_gym.envs import Simulation
from ghc_gym.robots import get_robot

SPEC = get_robot("kuka_lwr4")


def run(name, preset, seconds=8.0):
    sim = Simulation("kuka_lwr4", preset)
    sim.reset(SPEC.home)
    ee0 = sim.site_position("ee")
    ee_target = ee0 + np.array([0.25, 0.2, -0.1])  # 0.335 m away
    elbow = elbow_target([-0.3, 0.4, 0.8])  # on the sphere of radius 0.40 m around joint 2
    tasks = three_tasks(ee=ee_target, elbow=[-0.3, 0.4, 0.8])
    ctrl = make_controller(name, SPEC.robot_model(preset), tasks, sim.limits, dt=sim.dt)
    alpha = parse_hierarchy("1>2>3", 3)
    worst_ratio = 0.0
    for _ in range(int(round(seconds / sim.dt))):
        out = ctrl.compute(sim.q, sim.v, alpha)
        worst_ratio = max(worst_ratio, float(np.max(np.abs(out.tau) / sim.limits.tau_max)))
        sim.step(out.tau)
    ee_err = float(np.linalg.norm(sim.site_position("ee") - ee_target))
    elbow_err = float(np.linalg.norm(sim.site_position("elbow") - elbow))
    return ee_err, elbow_err, worst_ratio, float(np.linalg.norm(ee_target - ee0))


@pytest.mark.parametrize("preset", ["real", "paper"])
def test_ghc_reaches_end_effector_target(preset, record_property):
    ee_err, elbow_err, ratio, distance = run("ghc", preset)
    record_property("ee_error_m", ee_err)
    print(
        f"GHC {preset}: ee error {ee_err:.2e} m after 8 s, elbow {elbow_err:.2e} m, "
        f"max |tau|/limit {ratio:.4f}"
    )
    assert distance >= 0.3
    assert ee_err < 1e-4
    assert ratio <= 1.0 + 1e-9
    if preset == "paper":
        assert ratio > 0.99  # the 1.5 N m bound binds and holds


def test_hqp_reaches_end_effector_target():
    ee_err, _, ratio, _ = run("hqp", "real")
    assert ee_err < 1e-4 and ratio <= 1.0 + 1e-9
