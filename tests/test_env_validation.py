"""Every constructor argument and reset option of every env: a bad value raises a TypeError or
ValueError whose message names the argument (and the value), never a numpy or MuJoCo error."""

import math

import numpy as np
import pytest

from ghc_gym.envs import KukaForceEnv, KukaLemniscateEnv, KukaObstacleEnv, KukaPrioritySwitchEnv
from ghc_gym.envs.force import max_desired_force

ENVS = [KukaPrioritySwitchEnv, KukaLemniscateEnv, KukaForceEnv, KukaObstacleEnv]
NAN, INF = math.nan, math.inf

#: (argument, bad value, error type): the arguments every env takes.
COMMON = [
    ("robot", ["kuka_lwr4"], TypeError),
    ("robot", None, TypeError),
    ("robot", "ur5", ValueError),
    ("preset", None, TypeError),
    ("preset", ["paper"], TypeError),
    ("preset", "moon", ValueError),
    ("controller", 3, TypeError),
    ("controller", "mpc", ValueError),
    ("solver", 3, TypeError),
    ("solver", "no_such_solver", ValueError),
    ("control_substeps", "20", TypeError),
    ("control_substeps", 2.5, TypeError),
    ("control_substeps", True, TypeError),
    ("control_substeps", 0, ValueError),
    ("control_substeps", 10**6, ValueError),  # a policy period of 1000 s
    ("timestep", "0.1", TypeError),
    ("timestep", None, TypeError),
    ("timestep", 10, ValueError),
    ("timestep", 0.05, ValueError),
    ("timestep", 0.0, ValueError),
    ("timestep", -0.001, ValueError),
    ("timestep", NAN, ValueError),
    ("reward_period", 0.0, ValueError),
    ("jerk_weight", -0.01, ValueError),
    ("jerk_weight", NAN, ValueError),
    ("jerk_weight", "0.01", TypeError),
    ("reward_period", -0.1, ValueError),
    ("reward_period", INF, ValueError),
    ("reward_period", "0.1", TypeError),
    ("action_mode", ["alpha"], TypeError),
    ("action_mode", "beta", ValueError),
    ("parametrization", ["full"], TypeError),
    ("parametrization", "diagonal", ValueError),
    ("allow_deletion", "yes", TypeError),
    ("allow_deletion", None, TypeError),
    ("transition_time", "0", TypeError),
    ("transition_time", -1.0, ValueError),
    ("transition_time", NAN, ValueError),
    ("transition_time", INF, ValueError),
    ("action", 3, TypeError),
    ("action", "torques", ValueError),
    ("action", dict, TypeError),  # a class, but not an ActionLayer
    ("max_rate", 2.0, TypeError),  # an option of the rate layer only, never ignored
    ("hierarchies", ["1>2>3"], TypeError),  # an option of the hierarchy layer only
    ("controller_options", [1], TypeError),
    ("controller_options", "regularization=1", TypeError),
    ("controller_options", {"bogus": 1}, ValueError),
    ("controller_options", {"dt": 0.01}, ValueError),  # set by the env
    ("controller_options", {"regularization": "high"}, TypeError),
    ("controller_options", {"regularization": NAN}, ValueError),
    ("controller_options", {"solver_options": 3}, TypeError),
    ("report_timing", 1, TypeError),
    ("render_mode", 1, TypeError),
    ("render_mode", "window", ValueError),
    ("width", -1, ValueError),
    ("width", 0, ValueError),
    ("width", 640.0, TypeError),
    ("width", "640", TypeError),
    ("width", 10**6, ValueError),
    ("height", -1, ValueError),
    ("height", None, TypeError),
    ("max_fallback_ticks", -1, ValueError),
    ("max_fallback_ticks", 1.5, TypeError),
    ("max_fallback_ticks", None, TypeError),
    ("strict", "no", TypeError),
    ("strict", None, TypeError),
    ("mass_mismatch", 1.0, ValueError),
    ("mass_mismatch", "10%", TypeError),
    ("joint_damping", -0.1, ValueError),
    ("joint_friction", INF, ValueError),
    ("tip_mass", -1.0, ValueError),
    ("tip_mass", None, TypeError),
    ("q_noise", NAN, ValueError),
    ("v_noise", -0.01, ValueError),
    ("delay", 5.0, ValueError),
    ("delay", "5 ms", TypeError),
]

#: Options of the other action layers: (argument, bad value, error type, the layer).
LAYER_OPTIONS = [
    ("max_rate", "2", TypeError, "priority_rates"),
    ("max_rate", 0.0, ValueError, "priority_rates"),
    ("max_rate", INF, ValueError, "priority_rates"),
    ("max_rate", 1e6, ValueError, "priority_rates"),  # more than the whole range per tick
    ("parametrization", "diagonal", ValueError, "priority_rates"),
    ("hierarchies", "1>2>3", TypeError, "hierarchies"),  # a string, not a list of them
    ("hierarchies", [], TypeError, "hierarchies"),
    ("hierarchies", ["1>4>3"], ValueError, "hierarchies"),
    ("hierarchies", ["1>2"], ValueError, "hierarchies"),  # deletes posture
    ("hierarchies", [3], TypeError, "hierarchies"),
    ("transition_time", -1.0, ValueError, "hierarchies"),
    ("parametrization", "full", TypeError, "hierarchies"),  # not an option of this layer
    ("dwell_time", -0.1, ValueError, "hierarchies"),
    ("dwell_time", NAN, ValueError, "hierarchies"),
    ("dwell_time", 0.2, TypeError, "priorities"),  # not an option of this layer
    ("action_options", {"switch_cost": -0.1}, ValueError, "hierarchies"),
    ("action_options", {"switch_cost": NAN}, ValueError, "hierarchies"),
    ("action_options", {"switch_cost": "high"}, TypeError, "hierarchies"),
    ("action_options", {"switch_cost": 0.5}, TypeError, "priorities"),  # not an option of this layer
    ("transition_time", -1.0, ValueError, "torque"),
    ("parametrization", "full", TypeError, "torque"),
    ("action_options", {"kp": -1.0}, ValueError, "joint_target"),
    ("action_options", {"kd": "soft"}, TypeError, "joint_target"),
    ("action_options", {"max_speed": INF}, ValueError, "joint_target"),
    ("action_options", {"stiffness": 1.0}, TypeError, "joint_target"),  # unknown option
    ("action_options", {"task": "wrist"}, ValueError, "task_target"),
    ("action_options", {"task": "posture"}, ValueError, "task_target"),  # no 3-D target
    ("action_options", {"max_offset": NAN}, ValueError, "task_target"),
    ("action_options", {"hierarchy": "1>4"}, ValueError, "task_target"),
    ("action_options", ["kp"], TypeError, "joint_target"),
]

HIERARCHY = [
    ("initial_hierarchy", None, TypeError),
    ("initial_hierarchy", ["1>2>3"], TypeError),
    ("initial_hierarchy", "1>>2", ValueError),
    ("initial_hierarchy", "1>4>3", ValueError),
    ("initial_hierarchy", "1>2", ValueError),  # deletes posture, which is never deletable
]

SWITCHING = [
    ("targets", None, TypeError),
    ("targets", "fixed", ValueError),
    ("phase_duration", "10", TypeError),
    ("phase_duration", 0.0, ValueError),
    ("phase_duration", NAN, ValueError),
    ("phase_duration", 0.001, ValueError),  # shorter than one env step
    ("phase_hierarchies", None, TypeError),
    ("phase_hierarchies", ["1>2>3"], TypeError),
    ("phase_hierarchies", "1>2>3 => x", ValueError),
    ("phase_hierarchies", "", ValueError),
    ("error_scales", (NAN, 1.0, 1.0), ValueError),
    ("error_scales", (INF, 1.0, 1.0), ValueError),
    ("error_scales", (0.0, 1.0, 1.0), ValueError),
    ("error_scales", (0.1, 0.1), ValueError),
    ("error_scales", None, TypeError),
    ("error_scales", "abc", TypeError),
    ("error_scales", (0.1, "a", 1.0), TypeError),
    *HIERARCHY,
]

SPECIFIC = {
    KukaPrioritySwitchEnv: SWITCHING,
    KukaLemniscateEnv: [
        *SWITCHING,
        ("center", (NAN, 0.0, 0.6), ValueError),
        ("center", (0.45, 0.0), ValueError),
        ("center", None, TypeError),
        ("size", INF, ValueError),
        ("size", 0.0, ValueError),
        ("size", 5.0, ValueError),
        ("size", "0.2", TypeError),
        ("period", 0.0, ValueError),
        ("period", 0.01, ValueError),  # fewer than 100 control ticks per orbit
        ("period", NAN, ValueError),
        ("period", None, TypeError),
    ],
    KukaForceEnv: [
        ("desired_force", "10", TypeError),
        ("desired_force", INF, ValueError),
        ("desired_force", NAN, ValueError),
        ("desired_force", -1.0, ValueError),
        ("desired_force", 0.0, ValueError),
        ("desired_force", 1e6, ValueError),  # beyond what the torque bounds can push
        ("contact_threshold", None, TypeError),
        ("contact_threshold", NAN, ValueError),
        ("contact_threshold", 0.0, ValueError),
        ("contact_threshold", 20.0, ValueError),  # above the desired force
        ("reward_weights", (1.0, INF, 0.1), ValueError),
        ("reward_weights", (1.0, NAN, 0.1), ValueError),
        ("reward_weights", (1.0, -1.0, 0.1), ValueError),
        ("reward_weights", (0.0, 0.0, 0.0), ValueError),
        ("reward_weights", (1.0, 1.0), ValueError),
        ("reward_weights", None, TypeError),
        ("target", (NAN, 0.0), ValueError),
        ("target", (5.0, 5.0), ValueError),
        ("target", "xy", TypeError),
        ("target", None, TypeError),
        *HIERARCHY,
    ],
    KukaObstacleEnv: [
        ("obstacle", None, TypeError),
        ("obstacle", "moving", ValueError),
        ("amplitude", NAN, ValueError),
        ("amplitude", -1.0, ValueError),
        ("amplitude", 100.0, ValueError),
        ("amplitude", "0.45", TypeError),
        ("period", 0.0, ValueError),
        ("period", INF, ValueError),
        ("period", 0.01, ValueError),
        ("period", None, TypeError),
        ("safe_distance", 0.05, ValueError),  # inside the sphere plus the tool
        ("safe_distance", NAN, ValueError),
        ("safe_distance", None, TypeError),
        ("collision_penalty", NAN, ValueError),
        ("collision_penalty", -1.0, ValueError),
        ("collision_penalty", "50", TypeError),
        ("reward_weights", (1.0, NAN), ValueError),
        ("reward_weights", (1.0, INF), ValueError),
        ("reward_weights", (0.0, 0.0), ValueError),
        ("reward_weights", (1.0,), ValueError),
        ("reward_weights", None, TypeError),
        *HIERARCHY,
    ],
}

CASES = [
    pytest.param(cls, arg, value, exc, {}, id=f"{cls.__name__}-{arg}={value!r}")
    for cls in ENVS
    for arg, value, exc in [*COMMON, *SPECIFIC[cls]]
] + [
    pytest.param(cls, arg, value, exc, {"action": layer}, id=f"{cls.__name__}-{layer}-{arg}={value!r}")
    for cls in ENVS
    for arg, value, exc, layer in LAYER_OPTIONS
]


@pytest.mark.parametrize("cls, arg, value, exc, extra", CASES)
def test_bad_constructor_argument_raises_naming_it(cls, arg, value, exc, extra):
    with pytest.raises(exc) as info:
        cls(**{arg: value}, **extra)
    message = str(info.value)
    assert type(info.value) is exc  # not a subclass raised by numpy
    named = next(iter(value)) if arg == "action_options" and isinstance(value, dict) else arg
    assert named in message and "must" in message
    if arg == "initial_hierarchy" and value == "1>2":
        assert "posture" in message


#: Reset options every env takes: (options, error type, what the message names).
RESET = [
    ("hierarchy", TypeError, "options"),
    (["hierarchy"], TypeError, "options"),
    ({"hierarchy": "1>2"}, ValueError, "posture"),
    ({"hierarchy": None}, TypeError, "options['hierarchy']"),
    ({"hierarchy": "1>"}, ValueError, "options['hierarchy']"),
    ({"bogus": 1}, ValueError, "bogus"),
    ({"qpos": [0.0] * 3}, ValueError, "options['qpos']"),
    ({"qpos": [NAN] * 7}, ValueError, "options['qpos']"),
    ({"qpos": [10.0] * 7}, ValueError, "joint limits"),
    ({"qpos": "home"}, TypeError, "options['qpos']"),
    ({"qvel": [INF] * 7}, ValueError, "options['qvel']"),
    ({"qvel": [0.0] * 8}, ValueError, "options['qvel']"),
    ({"qvel": "zero"}, TypeError, "options['qvel']"),
]

RESET_SPECIFIC = {
    KukaPrioritySwitchEnv: [
        ({"targets": "paper"}, TypeError, "options['targets']"),
        ({"targets": None}, TypeError, "options['targets']"),
        ({"targets": {"bogus": [0, 0, 0]}}, ValueError, "bogus"),
        ({"targets": {"ee": None}}, TypeError, "options['targets']['ee']"),
        ({"targets": {"ee": [NAN, 0.0, 0.5]}}, ValueError, "options['targets']['ee']"),
        ({"targets": {"posture": [0.0] * 3}}, ValueError, "options['targets']['posture']"),
    ],
    KukaLemniscateEnv: [
        ({"targets": {"ee": [0.4, 0.0, 0.5]}}, ValueError, "ee"),  # it follows the lemniscate
        ({"targets": {"elbow": [NAN, 0.0, 0.5]}}, ValueError, "options['targets']['elbow']"),
    ],
    KukaForceEnv: [({"targets": {"ee": [0, 0, 0]}}, ValueError, "targets")],
    KukaObstacleEnv: [({"targets": {"ee": [0, 0, 0]}}, ValueError, "targets")],
}

RESET_CASES = [
    pytest.param(cls, options, exc, named, id=f"{cls.__name__}-{options!r}")
    for cls in ENVS
    for options, exc, named in [*RESET, *RESET_SPECIFIC[cls]]
]


@pytest.mark.parametrize("cls, options, exc, named", RESET_CASES)
def test_bad_reset_option_raises_naming_it(cls, options, exc, named):
    env = cls()
    with pytest.raises(exc) as info:
        env.reset(seed=0, options=options)
    assert type(info.value) is exc
    assert named in str(info.value)


@pytest.mark.parametrize("cls", ENVS)
def test_unknown_reset_option_lists_the_known_ones(cls):
    env = cls()
    with pytest.raises(ValueError, match="known: .*hierarchy.*qpos.*qvel"):
        env.reset(options={"bogus": 1})


@pytest.mark.parametrize("cls", ENVS)
@pytest.mark.parametrize("seed", ["0", 1.5, -1])
def test_bad_seed_names_it(cls, seed):
    with pytest.raises((TypeError, ValueError), match="seed"):
        cls().reset(seed=seed)


@pytest.mark.parametrize("cls", ENVS)
def test_good_start_state_and_targets_are_used(cls):
    env = cls()
    q = env.robot.home + 0.1
    v = np.full(7, 0.05)
    obs, _ = env.reset(seed=0, options={"qpos": q, "qvel": v})
    np.testing.assert_array_equal(env.sim.q, q)
    np.testing.assert_array_equal(env.sim.v, v)
    np.testing.assert_array_equal(obs[:14], np.concatenate([q, v]))
    if cls is KukaPrioritySwitchEnv:
        env.reset(options={"targets": {"ee": [0.4, 0.1, 0.5]}})
        np.testing.assert_array_equal(env.tasks[0].target, [0.4, 0.1, 0.5])


def test_desired_force_bound_is_the_joint_2_torque_over_the_lever_arm():
    bound = max_desired_force("kuka_lwr4", "paper", np.array([-0.6, 0.0]))
    assert bound == pytest.approx(1.5 / 0.6)
    KukaForceEnv(preset="paper", desired_force=2.0)
    with pytest.raises(ValueError, match="desired_force must be at most 2.5 N"):
        KukaForceEnv(preset="paper", desired_force=3.0)


def test_deletion_rules_follow_allow_deletion():
    KukaPrioritySwitchEnv(initial_hierarchy="1>3")  # the elbow may be deleted
    with pytest.raises(ValueError, match="elbow"):
        KukaPrioritySwitchEnv(initial_hierarchy="1>3", allow_deletion=False)


def test_large_frames_fit_the_offscreen_buffer():
    env = KukaPrioritySwitchEnv(width=1920, height=1080)
    assert env.sim.model.vis.global_.offwidth >= 1920 and env.sim.model.vis.global_.offheight >= 1080
