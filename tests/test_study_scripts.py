"""The action-space study's scripts: the tuned set-ups they build (no training here)."""

import importlib.util
import json
from pathlib import Path

import gymnasium as gym
import pytest

import ghc_gym  # noqa: F401

ROOT = Path(__file__).resolve().parents[1]


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "agents" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


runs = _load("action_space_runs")
tune = _load("tune_layer")


@pytest.mark.parametrize(
    "hierarchy, expected",
    [("2>1>3", "3>1>2>4"), ("1>2>3", "1>2>3>4"), ("2>3>1", "3>4>1>2"), ("3>2>1", "4>3>1>2")],
)
def test_a_tuned_hierarchy_is_carried_to_the_crossing_env_by_task(hierarchy, expected):
    names = gym.make("ghc_gym/KukaCrossing-v1").unwrapped.task_names
    assert runs.carry_hierarchy(hierarchy, names) == expected
    assert runs.carry_hierarchy(hierarchy, ("avoid", "ee", "posture")) == hierarchy


@pytest.mark.parametrize("hierarchy", ["1>2", "1>1>2", "1>2>4"])
def test_carrying_refuses_what_is_not_a_strict_order_of_the_tuning_tasks(hierarchy):
    with pytest.raises(ValueError, match="hierarchy"):
        runs.carry_hierarchy(hierarchy, ("avoid_a", "avoid_b", "ee", "posture"))


@pytest.mark.parametrize("rate, substeps", [(10, 25), (50, 5), (250, 1)])
def test_the_tuned_rate_keeps_the_episode_duration_and_the_horizon(rate, substeps):
    settings = {"rate": rate, "horizon": 2.0, "n_steps": 512, "batch_size": 64}
    kwargs, steps = tune.setup("ghc_gym/KukaObstacle-v2", "torque", settings)
    assert kwargs["control_substeps"] == substeps
    assert kwargs["transition_time"] == (pytest.approx(1 / rate) if substeps > 1 else 0.0)
    env = gym.make("ghc_gym/KukaObstacle-v2", max_episode_steps=steps, **kwargs)
    assert steps * env.unwrapped.dt == pytest.approx(20.0)  # the registered 20 s
    gamma = tune.ppo_arguments(
        "ghc_gym/KukaObstacle-v2", settings | {"learning_rate": 1e-4, "ent_coef": 0.0}
    )["gamma"]
    assert (1 - gamma) * 2.0 == pytest.approx(1 / rate)  # a 2 s horizon at every rate


def test_the_training_command_reads_the_best_trial(tmp_path):
    best = {
        "params": {"rate": 50, "n_steps": 1024, "batch_size": 128, "learning_rate": 3e-4, "ent_coef": 0.01}
        | {"horizon": 1.0, "log_std_init": -1.0, "max_offset": 0.1, "hierarchy": "2>1>3"},
        "env_kwargs": {"action": "task_target", "control_substeps": 5, "transition_time": 0.02}
        | {"action_options": {"max_offset": 0.1, "hierarchy": "2>1>3"}},
    }
    (tmp_path / "task_target.json").write_text(json.dumps({"best": best, "trials": []}))
    cmd = runs.train_command("ghc_gym/KukaCrossing-v1", "task_target", [0, 1], None, tmp_path)
    kwargs = json.loads(cmd[cmd.index("--env-kwargs") + 1])
    assert kwargs["action_options"]["hierarchy"] == "3>1>2>4"
    assert cmd[cmd.index("--max-episode-steps") + 1] == "1000"  # 20 s at 50 Hz
    assert "gamma=0.98" in cmd and cmd[cmd.index("--seed") + 1 : cmd.index("--seed") + 3] == ["0", "1"]
    gym.make("ghc_gym/KukaCrossing-v1", **kwargs)  # a valid set-up of the env
    (tmp_path / "torque.json").write_text(json.dumps({"best": None, "trials": []}))
    with pytest.raises(ValueError, match="no complete trial"):
        runs.train_command("ghc_gym/KukaObstacle-v2", "torque", [0], None, tmp_path)
