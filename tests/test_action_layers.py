"""The action layers and the env parts: every layer on every env passes Gymnasium's checker, is
deterministic per seed, pickles, and continues bit-identically from get_state/set_state; the
docstring tables are the layouts'; the episode limit in force sets the failure penalty."""

import inspect
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from helpers import class_ids, layer_kwargs, play

import ghc_gym  # noqa: F401
from ghc_gym.envs import ActionLayer, HierarchyActions
from ghc_gym.envs.registration import ENV_CLASSES

#: One id per env class (the layers are parts of the class; the ids add registered arguments).
ENV_IDS = class_ids()
#: Every built-in layer, with an option that is not its default.
LAYERS = {
    "priorities": {"action": "priorities", "transition_time": 0.05},
    "priorities-full": {"action": "priorities", "parametrization": "full"},
    "priority_rates": {"action": "priority_rates", "max_rate": 3.0},
    "hierarchies": {
        "action": "hierarchies",
        "hierarchies": ["1>2>3", "2>1>3", "3>1>2"],
        "transition_time": 0.1,
        "dwell_time": 0.05,
    },
    "torque": {"action": "torque", "transition_time": 0.01},
    "joint_target": {"action": "joint_target", "action_options": {"max_speed": 0.5, "kp": 20.0}},
    "task_target": {"action": "task_target", "action_options": {"max_offset": 0.1}},
}
CASES = [pytest.param(e, k, id=f"{e.split('/')[1]}-{k}") for e in ENV_IDS for k in LAYERS]


def _layer(env_id, layer):
    """The keyword arguments of ``LAYERS[layer]`` on ``env_id`` (its own hierarchies on 4 tasks)."""
    options = dict(LAYERS[layer])
    if layer == "hierarchies" and len(ENV_CLASSES[env_id]().task_names) == 4:
        options["hierarchies"] = ["1>2>3>4", "3>4", "2>1>3>4"]
    return layer_kwargs(env_id, **options)


def _actions(env, n, seed):
    env.action_space.seed(seed)
    return [env.action_space.sample() for _ in range(n)]


def _run(env, actions, seed):
    return play(env, actions, seed)[0]


@pytest.mark.parametrize("env_id, layer", CASES)
def test_every_layer_passes_the_checker_and_is_deterministic(env_id, layer):
    env = gym.make(env_id, **_layer(env_id, layer)).unwrapped
    check_env(env, skip_render_check=True)
    actions = _actions(env, 6, seed=3)
    first = _run(env, actions, seed=11)
    second = _run(gym.make(env_id, **_layer(env_id, layer)).unwrapped, actions, seed=11)
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(first[-1], _run(env, actions, seed=12)[-1])  # the seed matters


@pytest.mark.parametrize("env_id, layer", CASES)
def test_every_layer_pickles_and_continues_from_its_state(env_id, layer):
    env = gym.make(env_id, **_layer(env_id, layer)).unwrapped
    clone = pickle.loads(pickle.dumps(env))
    assert clone.action_layer.options() == env.action_layer.options()
    assert clone.action_space == env.action_space
    actions = _actions(env, 8, seed=5)
    env.reset(seed=2)
    for a in actions[:4]:
        env.step(a)
    state = pickle.loads(pickle.dumps(env.get_state()))
    ahead = [env.step(a)[0] for a in actions[4:]]
    clone.reset(seed=99)  # another episode: everything must come from the state
    clone.set_state(state)
    for a, expected in zip(actions[4:], ahead, strict=True):
        np.testing.assert_array_equal(clone.step(a)[0], expected)


def test_a_state_of_another_layer_is_refused():
    state = gym.make("ghc_gym/KukaObstacle-v1").unwrapped.get_state()
    with pytest.raises(ValueError, match="action='hierarchies'"):
        gym.make("ghc_gym/KukaObstacle-v1", action="hierarchies").unwrapped.set_state(state)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_the_hierarchy_layer_plays_as_the_wrapper_does(env_id):
    orders = ["1>2>3", "2>1>3", "3>2>1", "2>3"]
    if len(ENV_CLASSES[env_id]().task_names) == 4:
        orders = ["1>2>3>4", "2>1>3>4", "4>3>2>1", "2>3>4"]
    layer = gym.make(env_id, action="hierarchies", hierarchies=orders, transition_time=0.04)
    wrapped = HierarchyActions(gym.make(env_id, action="priorities"), orders, transition_time=0.04)
    choices = [0, 0, 1, 3, 3, 2, 0]
    for a, b in zip(_run(layer, choices, 4), _run(wrapped, choices, 4), strict=True):
        np.testing.assert_array_equal(a, b)
    assert layer.unwrapped.encode_action(orders[3]) == 3
    with pytest.raises(ValueError, match="not one of the hierarchies"):
        layer.unwrapped.encode_action("3>1>2")
    for bad in (4, -1, 1.5, "1"):
        with pytest.raises(ValueError, match="action must be an integer"):
            layer.step(bad)


def test_rate_layer_integrates_every_tick():
    env = gym.make("ghc_gym/KukaObstacle-v1", action="priority_rates", max_rate=2.0).unwrapped
    env.reset(seed=0, options={"hierarchy": "1>2>3"})
    start = env.parametrization.encode(env.alpha)
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    action[0] = -0.5
    env.step(action)
    # One step of control_substeps ticks at rate -0.5 * 2 /s.
    expected = np.clip(start[0] - 1.0 * env.dt, 0.0, 1.0)
    assert env.parametrization.encode(env.alpha)[0] == pytest.approx(expected, abs=1e-12)


def test_v1_action_mode_selects_the_same_layers():
    assert (
        gym.make("ghc_gym/KukaObstacle-v1", action_mode="alpha_rate").unwrapped.action_layer.name
        == "priority_rates"
    )
    assert gym.make("ghc_gym/KukaObstacle-v1", action_mode="alpha").unwrapped.action_mode == "alpha"
    with pytest.raises(ValueError, match="contradicts"):
        gym.make("ghc_gym/KukaObstacle-v1", action_mode="alpha_rate", action="hierarchies")


class GravityTorques(ActionLayer):
    """A test layer that bypasses the QP: gravity compensation plus the action times 1 % of the bounds."""

    name = "gravity_torques"
    drives_controller = False

    def __init__(self, context, **options):
        super().__init__(context, **options)
        self._space = gym.spaces.Box(-1.0, 1.0, shape=(context.n_joints,), dtype=np.float32)
        self._action = np.zeros(context.n_joints)

    @property
    def action_space(self):
        return self._space

    def labels(self):
        return [f"tau[{k + 1}]" for k in range(self.context.n_joints)]

    def command(self, action, time):
        self._action = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
        return False

    def torque(self, time, q, v, bias):
        self.last = bias + 0.01 * self.context.tau_max * self._action
        return self.last


def test_a_layer_of_ones_own_that_commands_torques_bypasses_the_controller(monkeypatch):
    env = gym.make("ghc_gym/KukaPrioritySwitch-v1", action=GravityTorques, preset="real").unwrapped
    assert env.action_space.shape == (7,) and "alpha" in env.observation_layout
    env.reset(seed=0)

    def no_qp(*args, **kwargs):
        raise AssertionError("the controller ran")

    monkeypatch.setattr(env.controller, "compute", no_qp)
    action = np.array([0.5, -0.5, 0.5, -0.5, 0.0, 0.0, 0.0], dtype=np.float32)  # the wrist is light
    obs, _, terminated, truncated, info = env.step(action)
    np.testing.assert_array_equal(info["tau"], env.action_layer.last)  # applied as commanded
    assert np.all(np.isfinite(obs)) and not terminated and not truncated
    assert "tau[7]" in env.action_layer.table()
    with pytest.raises(ValueError, match="cannot command a hierarchy"):
        env.encode_action("1>2>3")
    env.action_layer.torque = lambda time, q, v, bias: np.full(7, np.nan)
    with pytest.raises(ValueError, match="must return 7 finite torques"):
        env.step(action)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_docstring_tables_are_the_layouts(env_id):
    env = ENV_CLASSES[env_id]()  # the class defaults, which the docstring describes
    doc = inspect.getdoc(type(env))
    assert env.observation_layout.table() in doc
    assert env.action_layer.table() in doc
    assert f"{env.observation_layout.size} values" in doc
    assert "v0: first release." not in doc.replace("``", "")  # the history names both versions


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_the_observation_layout_covers_the_observation(env_id):
    env = gym.make(env_id).unwrapped
    obs, _ = env.reset(seed=0)
    layout = env.observation_layout
    assert layout.size == obs.size == env.observation_space.shape[0]
    np.testing.assert_array_equal(layout.read(obs, "q"), env.sim.q)
    np.testing.assert_array_equal(layout.read(obs, "alpha"), env.alpha.ravel())
    assert layout.read(obs, "time")[0] == env.time == 0.0
    with pytest.raises(KeyError, match="entries"):
        layout["bogus"]


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_failure_penalty_uses_the_limit_in_force(env_id):
    cls = ENV_CLASSES[env_id]
    default = gym.make(env_id).unwrapped
    registered = gym.spec(env_id).max_episode_steps
    worst = default.failure_penalty / registered
    short = gym.make(env_id, max_episode_steps=40)
    assert short.unwrapped.failure_penalty == pytest.approx(worst * 40)
    assert pickle.loads(pickle.dumps(short)).unwrapped.failure_penalty == pytest.approx(worst * 40)
    assert gym.make(env_id, max_episode_steps=-1).unwrapped.episode_limit == cls.default_episode_steps
    assert cls().episode_limit == cls.default_episode_steps
    assert default.episode_limit == registered


def test_the_obstacle_reward_reads_the_state_only():
    env = gym.make("ghc_gym/KukaObstacle-v1", obstacle="fixed").unwrapped
    env.reset(seed=0, options={"qpos": env.robot.home})
    for _ in range(5):
        env.step(env.encode_action("2>3"))
    assert env._reward() == env._reward()
