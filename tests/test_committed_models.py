"""The committed models and CMA-ES profiles of the learning set-ups reproduce their rows of the tables."""

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from ghc_gym.training.evaluate import evaluate  # noqa: E402

RESULTS = Path(__file__).resolve().parents[1] / "agents" / "results" / "v2"
#: committed model -> (its table, the glob of its row, its training seed's index in that row);
#: ``cmaes/...`` entries are CMA-ES priority profiles
MODELS = {
    **{
        f"cmaes/{env}_500": (table, f"cmaes:agents/logs/v2/cmaes/{env}_*", 0)
        for env, table in (
            ("KukaObstacle-v2", "KukaObstacle-v2/extra_cmaes"),
            ("KukaForce-v2", "KukaForce-v2/extra_cmaes"),
            ("KukaCrossing-v1", "KukaCrossing-v1"),
            ("KukaPrioritySwitch-v2", "KukaPrioritySwitch-v2/extra_cmaes"),
            ("KukaPrioritySwitchRandom-v1", "KukaPrioritySwitchRandom-v1"),
            ("KukaLemniscate-v2", "KukaLemniscate-v2/extra_cmaes"),
        )
    },
    "ppo/ghc_gym-KukaObstacle-v2_3": (
        "KukaObstacle-v2",
        "sb3:agents/logs/v2/ppo/ghc_gym-KukaObstacle-v2_*",
        2,
    ),
    "ppo/ghc_gym-KukaCrossing-v1_1": (
        "KukaCrossing-v1",
        "sb3:agents/logs/v2/ppo/ghc_gym-KukaCrossing-v1_*",
        0,
    ),
    **{
        f"ppo/ghc_gym-KukaObstacle-v2_{n}": (
            "KukaObstacle-v2/seeds_2-4",
            "sb3:agents/results/v2/runs/ppo/ghc_gym-KukaObstacle-v2_[345]",
            index,
        )
        for n, index in ((4, 1), (5, 2))
    },
    "sac/ghc_gym-KukaPrioritySwitch-v2_1": (
        "KukaPrioritySwitch-v2/extra_sac",
        "sb3:agents/logs/v2/sac/ghc_gym-KukaPrioritySwitch-v2_*",
        0,
    ),
    "sac/ghc_gym-KukaForce-v2_1": (
        "KukaForce-v2/extra_sac",
        "sb3:agents/logs/v2/sac/ghc_gym-KukaForce-v2_*",
        0,
    ),
    "sac/ghc_gym-KukaCrossing-v1_2": (
        "KukaCrossing-v1/extra_sac",
        "sb3:agents/logs/v2/sac/ghc_gym-KukaCrossing-v1_*",
        1,
    ),
    **{
        f"sac/ghc_gym-KukaObstacle-v2_{n}": (
            "KukaObstacle-v2/extra_sac",
            "sb3:agents/logs/v2/sac/ghc_gym-KukaObstacle-v2_*",
            n - 1,
        )
        for n in (1, 2, 3)
    },
    **{
        f"ppo/ghc_gym-{env}_{n}": (env, f"sb3:agents/logs/v2/ppo/ghc_gym-{env}_*", n - 1)
        for env, runs in (
            ("KukaPrioritySwitch-v2", (2, 3, 4, 5)),
            ("KukaCrossing-v1", (2, 3, 4, 5)),
            ("KukaLemniscate-v2", (2, 3, 4, 5)),
            ("KukaForce-v2", (2, 3, 4, 5)),
            ("KukaPrioritySwitchRandom-v1", (2, 3, 4, 5)),
        )
        for n in runs
    },
    **{  # the switch envs' five seeds trained on from 300k to 600k env steps
        f"ppo_600k/ghc_gym-{env}_{n}": (
            f"{env}/extra_ppo_600k",
            f"sb3:agents/results/v2/runs/ppo_600k/ghc_gym-{env}_*",
            n - 1,
        )
        for env in ("KukaPrioritySwitch-v2", "KukaPrioritySwitchRandom-v1")
        for n in (1, 2, 3, 4, 5)
    },
    **{
        f"ppo/ghc_gym-{env}_1": (env, f"sb3:agents/logs/v2/ppo/ghc_gym-{env}_*", 0)
        for env in (
            "KukaPrioritySwitch-v2",
            "KukaForce-v2",
            "KukaLemniscate-v2",
            "KukaPrioritySwitchRandom-v1",
        )
    },
}


@pytest.mark.parametrize("run", sorted(MODELS))
def test_a_committed_model_replays_its_first_held_out_episode(run, tmp_path):
    table, spec, index = MODELS[run]
    committed = json.loads((RESULTS / table / "results.json").read_text())
    expected = committed["episode_returns"][spec][index][0]  # seed 1000
    kind = "cmaes" if run.startswith("cmaes/") else "sb3"
    policy = f"{kind}:{RESULTS / 'runs' / run}"
    (row,) = evaluate([policy], episodes=1, seed=1000, figures=False, verbose=False)
    assert row["setup"] == "run" and row["episodes"] == 1
    np.testing.assert_allclose(row["return"], expected, rtol=1e-9)


#: committed PPO model -> its env; played as its expected priorities at the temperature chosen on
#: selection seeds, it must replay its row of ``<EnvName>/extra_expected`` (the first model of each)
EXPECTED_PLAY = {
    "ppo/ghc_gym-KukaObstacle-v2_3": "KukaObstacle-v2",
    "ppo/ghc_gym-KukaForce-v2_1": "KukaForce-v2",
    "ppo/ghc_gym-KukaCrossing-v1_1": "KukaCrossing-v1",
    "ppo/ghc_gym-KukaLemniscate-v2_1": "KukaLemniscate-v2",
    "ppo_600k/ghc_gym-KukaPrioritySwitch-v2_1": "KukaPrioritySwitch-v2",
    "ppo_600k/ghc_gym-KukaPrioritySwitchRandom-v1_1": "KukaPrioritySwitchRandom-v1",
}


@pytest.mark.parametrize("run", sorted(EXPECTED_PLAY))
def test_a_committed_model_replays_its_expected_priority_row(run):
    env = EXPECTED_PLAY[run]
    chosen = json.loads((RESULTS / "selection" / "expected_priorities" / "chosen.json").read_text())
    temperature = chosen[f"ghc_gym/{env}"]
    folder = run.split("/")[0]
    spec = f"sb3-expected[{temperature:g}]:agents/results/v2/runs/{folder}/ghc_gym-{env}_*"
    committed = json.loads((RESULTS / env / "extra_expected" / "results.json").read_text())
    expected = committed["episode_returns"][spec][0][0]  # the glob's first model, seed 1000
    policy = f"sb3-expected[{temperature:g}]:{RESULTS / 'runs' / run}"
    (row,) = evaluate([policy], episodes=1, seed=1000, figures=False, verbose=False)
    assert row["setup"] == "run (as expected priorities)"
    np.testing.assert_allclose(row["return"], expected, rtol=1e-9)
