"""Settings assigned after construction take effect on both engines or raise; the engine is
chosen by the controller class, not the base; bad settings are refused naming the argument."""

import dataclasses
import pickle

import numpy as np
import pytest

from ghc_gym.controller import FramePositionTask, PostureTask, make_controller, parse_hierarchy
from ghc_gym.controller.base import MIN_REGULARIZATION
from ghc_gym.robots import get_robot

SPEC = get_robot("kuka_lwr4")
#: As in the engine equivalence tests (tests/test_engines.py): rounding amplified by conditioning.
TAU_ATOL = 1e-7


def tasks():
    return [
        FramePositionTask("ee", "ee", [0.5, 0.3, 0.4]),
        FramePositionTask("elbow", "elbow", [-0.2, 0.1, 0.6]),
        PostureTask("posture", np.full(7, 0.4)),
    ]


def pair(**options):
    model, lim = SPEC.robot_model("paper"), SPEC.limits("real")
    compiled = make_controller("ghc", model, tasks(), lim, engine="compiled", **options)
    reference = make_controller("ghc", model, tasks(), lim, engine="reference", solver="quadprog", **options)
    return compiled, reference


STATE = (SPEC.home + 0.1, np.linspace(-0.5, 0.5, 7))
ALPHA = parse_hierarchy("1>2>3", 3)


def torques(*controllers):
    return [c.compute(*STATE, ALPHA).tau for c in controllers]


def test_replaced_limits_take_effect_on_both_engines():
    compiled, reference = pair()
    before = torques(compiled)[0]
    tight = dataclasses.replace(compiled.limits, tau_max=np.full(7, 0.5))
    assert np.abs(before).max() > 1.0  # the new bound binds
    compiled.limits = tight
    reference.limits = tight
    tau_c, tau_r = torques(compiled, reference)
    assert np.abs(tau_c).max() <= 0.5 + 1e-9
    np.testing.assert_allclose(tau_c, tau_r, atol=TAU_ATOL)


@pytest.mark.parametrize(
    "name, value",
    [
        ("regularization", 1e-3),
        ("torque_regularization", 0.0),
        ("damping", 5.0),
        ("slack_weight", 1e5),
        ("max_task_acceleration", 2.0),
        ("dt", 0.004),
        ("eps", 1e-3),
    ],
)
def test_replaced_weights_take_effect_on_both_engines(name, value):
    compiled, reference = pair()
    before = torques(compiled)[0]
    setattr(compiled, name, value)
    setattr(reference, name, value)
    tau_c, tau_r = torques(compiled, reference)
    np.testing.assert_allclose(tau_c, tau_r, atol=TAU_ATOL)
    # torque_regularization defaults to regularization at construction only.
    extra = {"torque_regularization": 0.01} if name == "regularization" else {}
    fresh = pair(**{name: value}, **extra)[0]
    np.testing.assert_array_equal(tau_c, torques(fresh)[0])  # as if built with it
    if name not in ("slack_weight", "eps", "dt"):  # no limit binds here: these change nothing
        assert np.abs(tau_c - before).max() > 1e-6


def test_a_replaced_setting_survives_pickling():
    compiled, _ = pair()
    compiled.damping = 5.0
    clone = pickle.loads(pickle.dumps(compiled))
    assert clone.damping == 5.0 and clone.engine == "compiled"
    np.testing.assert_array_equal(torques(clone)[0], torques(compiled)[0])


@pytest.mark.parametrize("name", ["model", "tasks", "solver"])
def test_the_description_itself_is_fixed(name):
    compiled, _ = pair()
    with pytest.raises(AttributeError, match=f"{name} is fixed at construction"):
        setattr(compiled, name, getattr(compiled, name))


@pytest.mark.parametrize(
    "name, value, exc",
    [
        ("regularization", 1e-300, ValueError),
        ("regularization", MIN_REGULARIZATION / 2, ValueError),
        ("regularization", "high", TypeError),
        ("damping", -1.0, ValueError),
        ("limits", "paper", TypeError),
        ("limits", get_robot("kuka_iiwa14").limits("real"), None),  # 7 joints too: allowed
        ("solver_options", {"max_iter": 3}, ValueError),  # the compiled solver takes none
        ("solver_options", 3, TypeError),
    ],
)
def test_bad_settings_are_refused_naming_them(name, value, exc):
    compiled, _ = pair()
    if exc is None:
        setattr(compiled, name, value)
        return
    with pytest.raises(exc, match=name.split("_")[0]):
        setattr(compiled, name, value)
    with pytest.raises(exc, match=name.split("_")[0]):
        pair(**{name: value}) if name != "limits" else make_controller(
            "ghc", SPEC.robot_model("paper"), tasks(), value
        )


def test_the_smallest_regularization_still_solves():
    compiled, reference = pair(regularization=MIN_REGULARIZATION)
    tau_c, tau_r = torques(compiled, reference)
    assert np.all(np.isfinite(tau_c)) and np.abs(tau_c - tau_r).max() < 1e-3


def test_make_controller_names_a_bad_name():
    with pytest.raises(TypeError, match="name must be a controller name"):
        make_controller(["ghc"], SPEC.robot_model("paper"), tasks())
    with pytest.raises(ValueError, match="unknown controller"):
        make_controller("mpc", SPEC.robot_model("paper"), tasks())


def test_only_ghc_has_a_compiled_engine():
    model = SPEC.robot_model("paper")
    for name in ("hqp", "weighted"):
        ctrl = make_controller(name, model, tasks())
        assert ctrl.engine == "reference" and "GHC only" in ctrl.engine_reason
        with pytest.raises(ValueError, match="engine='compiled' cannot run this controller"):
            make_controller(name, model, tasks(), engine="compiled")
