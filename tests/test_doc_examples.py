"""The documentation's "Adding a task" and "Adding an action layer" examples
(``docs/controller/extending.md``) run as printed and do what they say: the task on both engines
with equal torques, the layer through a few steps."""

import re
from pathlib import Path

import numpy as np

import ghc_gym  # noqa: F401

PAGE = Path(__file__).resolve().parents[1] / "docs" / "controller" / "extending.md"


def section_code(heading: str) -> str:
    """The first ```python block after ``heading``."""
    text = PAGE.read_text()
    start = text.index(heading)
    return re.search(r"```python\n(.*?)```", text[start:], re.S).group(1)


def test_the_task_example_runs_on_both_engines():
    scope: dict = {}
    exec(section_code("## Adding a task"), scope)
    from ghc_gym.controller import PostureTask, make_controller, parse_hierarchy
    from ghc_gym.robots import get_robot

    robot = get_robot("kuka_lwr4")
    model, limits = robot.robot_model("real"), robot.limits("real")

    def tasks():
        return [scope["HeightTask"]("height", "ee", 0.5), PostureTask("posture", np.zeros(7))]

    compiled = make_controller("ghc", model, tasks(), limits, engine="compiled")
    reference = make_controller("ghc", model, tasks(), limits, engine="reference", solver="quadprog")
    q, v, alpha = robot.home, np.full(7, 0.2), parse_hierarchy("1>2", 2)
    a, b = compiled.compute(q, v, alpha), reference.compute(q, v, alpha)
    np.testing.assert_allclose(a.tau, b.tau, atol=1e-7)
    assert a.diagnostics.task_errors[0] > 0.0


def test_the_action_layer_example_runs():
    scope: dict = {}
    exec(section_code("## Adding an action layer"), scope)
    env = scope["env"]
    env.reset(seed=0)
    for action in (0, 1, 1):
        obs, reward, terminated, truncated, info = env.step(action)
    np.testing.assert_array_equal(info["alpha"], ghc_gym.controller.parse_hierarchy("2>1>3", 3))
    assert np.isfinite(reward) and not terminated and not truncated
