"""Bad input to the controller API gets a TypeError or ValueError that names the argument."""

import numpy as np
import pytest
from helpers import SPEC, three_tasks

from ghc_gym.controller import make_controller, parse_hierarchy


def ghc(**kwargs):
    return make_controller("ghc", SPEC.robot_model("paper"), three_tasks(), SPEC.limits("paper"), **kwargs)


GOOD = {"q": SPEC.home, "v": np.zeros(7), "alpha": parse_hierarchy("1>2>3", 3)}

COMPUTE_CASES = [
    ("q", SPEC.home.reshape(7, 1), ValueError),
    ("q", np.zeros(6), ValueError),
    ("q", "home", TypeError),
    ("q", None, TypeError),
    ("q", np.full(7, np.nan), ValueError),
    ("v", np.zeros((1, 7)), ValueError),
    ("v", [0.0] * 6, ValueError),
    ("v", np.full(7, np.inf), ValueError),
    ("v", {"a": 1}, TypeError),
    ("alpha", np.zeros((2, 2)), ValueError),
    ("alpha", np.full((3, 3), np.nan), ValueError),
    ("alpha", np.full((3, 3), 2.0), ValueError),
]


@pytest.mark.parametrize("engine", ["compiled", "reference"])
@pytest.mark.parametrize("name, value, error", COMPUTE_CASES, ids=lambda x: repr(x)[:20])
def test_compute_rejects_bad_arguments_naming_them(engine, name, value, error):
    ctrl = ghc(engine=engine)
    args = {**GOOD, name: value}
    with pytest.raises(error, match=name):
        ctrl.compute(args["q"], args["v"], args["alpha"])


@pytest.mark.parametrize("engine", ["compiled", "reference"])
def test_contact_arguments_are_checked(engine):
    ctrl = ghc(engine=engine)
    with pytest.raises(ValueError, match="contact_jacobian"):
        ctrl.compute(**GOOD, contact_jacobian=np.zeros((3, 7)))
    with pytest.raises(ValueError, match="contact_jacobian"):
        ctrl.compute(**GOOD, contact_jacobian=np.zeros((3, 6)), contact_wrench=np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        ctrl.compute(**GOOD, contact_jacobian=np.full((3, 7), np.nan), contact_wrench=np.zeros(3))


CONSTRUCTOR_CASES = [
    ("dt", "0.001", TypeError),
    ("dt", None, TypeError),
    ("dt", -1.0, ValueError),
    ("dt", float("nan"), ValueError),
    ("regularization", 0.0, ValueError),
    ("regularization", [0.01], TypeError),
    ("torque_regularization", -1.0, ValueError),
    ("damping", float("inf"), ValueError),
    ("slack_weight", 0.0, ValueError),
    ("eps", -1.0, ValueError),
    ("eps", "small", TypeError),
    ("max_task_acceleration", 0.0, ValueError),
    ("engine", "fast", ValueError),
    ("solver", 3, TypeError),
    ("solver", "no_such_solver", ValueError),
    ("solver_options", "fast", TypeError),
]


@pytest.mark.parametrize("controller", ["ghc", "hqp", "weighted"])
@pytest.mark.parametrize("name, value, error", CONSTRUCTOR_CASES, ids=lambda x: repr(x)[:20])
def test_constructor_rejects_bad_arguments_naming_them(controller, name, value, error):
    model, limits = SPEC.robot_model("paper"), SPEC.limits("paper")
    with pytest.raises(error, match=name if name != "solver" or error is TypeError else "no_such_solver"):
        make_controller(controller, model, three_tasks(), limits, **{name: value})


def test_constructor_rejects_bad_tasks_and_limits():
    model = SPEC.robot_model("paper")
    with pytest.raises(TypeError, match="tasks"):
        make_controller("ghc", model, None, SPEC.limits("paper"))
    with pytest.raises(TypeError, match="Task"):
        make_controller("ghc", model, ["ee"], SPEC.limits("paper"))
    with pytest.raises(TypeError, match="limits"):
        make_controller("ghc", model, three_tasks(), {"tau_max": 1.0})
    with pytest.raises(TypeError, match="model"):
        make_controller("ghc", "kuka", three_tasks(), SPEC.limits("paper"))
