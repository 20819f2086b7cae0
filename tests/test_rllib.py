"""RLlib's PPO on a local two-node Ray cluster, its checkpoint restored in a fresh process and
evaluated through ``ghc-gym evaluate``: the same returns on the same seeds as the training
process's own evaluation. Runs where the ``rllib`` extra is installed (its own environment: RLlib
pins Gymnasium 1.2.2); elsewhere it is skipped and says why."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

ray = pytest.importorskip("ray", reason="the rllib extra is not installed (pip install -e '.[rllib]')")
pytest.importorskip("ray.rllib", reason="ray is installed without RLlib (pip install -e '.[rllib]')")

from ray.cluster_utils import Cluster  # noqa: E402

from ghc_gym.training.config import default_conf_file, load_hyperparams  # noqa: E402
from ghc_gym.training.rllib import RUN_FILE, ppo_config, train_rllib  # noqa: E402

ENV_ID = "ghc_gym/KukaObstacle-v2"
SEEDS = (1000, 1001)


@pytest.fixture(scope="module")
def cluster():
    """A head and a worker node on this machine (no dashboard, no usage stats)."""
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    c = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    c.add_node(num_cpus=2)
    c.wait_for_nodes()
    yield c
    ray.shutdown()
    c.shutdown()


def _tiny(hp):
    return {**hp, "n_steps": 50, "n_envs": 2, "batch_size": 50, "n_epochs": 2}


def test_the_zoo_entry_maps_onto_rllibs_ppo():
    hp = load_hyperparams(default_conf_file("ppo"), ENV_ID)
    config, env_config, unmapped = ppo_config(ENV_ID, hp, num_env_runners=2)
    assert (
        config.lr == hp["learning_rate"]
        and config.gamma == hp["gamma"]
        and config.lambda_ == hp["gae_lambda"]
    )
    assert config.train_batch_size_per_learner == hp["n_steps"] * hp["n_envs"]
    assert config.minibatch_size == hp["batch_size"] and config.num_epochs == hp["n_epochs"]
    assert config.clip_param == hp["clip_range"] and config.entropy_coeff == hp["ent_coef"]
    assert config.model_config["fcnet_hiddens"] == hp["policy_kwargs"]["net_arch"]["pi"]
    assert config.num_env_runners == 2 and env_config["env_id"] == ENV_ID
    assert unmapped == ["normalize.norm_reward"]
    with pytest.raises(ValueError, match="learning_rate"):
        ppo_config(ENV_ID, {**hp, "learning_rate": "lin_3e-4"})


def test_ppo_on_a_two_node_cluster_restores_in_a_fresh_process(cluster, tmp_path):
    hp = _tiny(load_hyperparams(default_conf_file("ppo"), ENV_ID))
    run = train_rllib(
        ENV_ID,
        hp,
        log_folder=tmp_path,
        total_timesteps=200,
        num_env_runners=2,
        address=cluster.address,
        eval_seeds=SEEDS,
        verbose=False,
    )
    record = json.loads((run / RUN_FILE).read_text())
    assert record["history"][-1]["env_steps"] >= 200 and record["num_env_runners"] == 2
    assert len(cluster.list_all_nodes()) == 2
    out = tmp_path / "evaluation"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "ghc_gym.cli",
            "evaluate",
            "--policy",
            f"rllib:{run}",
            "--episodes",
            "2",
            "--seed",
            str(SEEDS[0]),
            "--out",
            str(out),
            "--no-figures",
        ],
        check=True,
        env={**os.environ, "RAY_USAGE_STATS_ENABLED": "0"},
        capture_output=True,
        cwd=tmp_path,  # the installed package, not the checkout's sources
    )
    evaluated = json.loads((out / "results.json").read_text())
    (returns,) = evaluated["episode_returns"].values()
    assert returns == [record["evaluation"]["returns"]]  # bit for bit: the same policy and filter
    assert evaluated["setups"][f"rllib:{run}"]["note"] == "run"
