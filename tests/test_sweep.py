"""``ghc-gym sweep``: the sweep file, one trial run in this process, and a Ray Tune sweep of two tiny
trials that is stopped after the first on a local Ray instance and resumed on a two-node cluster
(joined through ``--address``) without rerunning it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from ghc_gym.cli import build_parser
from ghc_gym.training.sweep import TRIAL_FILE, collect_trial, execute_trial, load_sweep, trial_status
from ghc_gym.training.train import _resolve, read_run_config

#: One CMA-ES generation of four candidates on 8-step episodes: a trial of a few seconds.
TINY_CMAES = {
    "algo": "cmaes",
    "env": "ghc_gym/KukaObstacle-v2",
    "max_episode_steps": 8,
    "total_timesteps": 32,
    "hyperparams": {"population": 4, "episodes": 1, "generations": 1},
    "n_envs": 1,
}
#: PPO for 64 env steps on 16-step episodes.
TINY_PPO = {
    "algo": "ppo",
    "env": "ghc_gym/KukaObstacle-v2",
    "max_episode_steps": 16,
    "total_timesteps": 64,
    "hyperparams": {"n_steps": 32, "batch_size": 32, "n_epochs": 1},
    "n_envs": 1,
}


def _write(tmp_path: Path, spec: dict) -> Path:
    path = tmp_path / "sweep.yml"
    path.write_text(yaml.safe_dump(spec))
    return path


@pytest.fixture
def in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_trials_are_the_product_of_envs_and_seeds_with_their_cpus(in_tmp: Path) -> None:
    path = _write(
        in_tmp,
        {
            "log_folder": "logs",
            "runs": [
                {
                    "algo": "ppo",
                    "env": ["ghc_gym/KukaObstacle-v2", "ghc_gym/KukaCrossing-v1"],
                    "seeds": [0, 1, 2],
                },
                {
                    "algo": "ppo",
                    "env": "ghc_gym/KukaObstacle-v2",
                    "name": "slow",
                    "env_kwargs": {"transition_time": 0.3},
                },
                {"algo": "cmaes", "env": "ghc_gym/KukaObstacle-v2", "cpus": 3},
            ],
        },
    )
    sweep = load_sweep(path)
    names = [t.name for t in sweep.trials]
    assert len(names) == 2 * 3 + 1 + 1 and len(set(names)) == len(names)
    assert "ppo_ghc_gym-KukaCrossing-v1_s2" in names and "ppo_ghc_gym-KukaObstacle-v2_slow_s0" in names
    by_name = {t.name: t for t in sweep.trials}
    # the shipped PPO set-up runs two vector envs in subprocesses: two CPUs reserved
    assert by_name["ppo_ghc_gym-KukaObstacle-v2_s0"].cpus == 2
    assert by_name["cmaes_ghc_gym-KukaObstacle-v2_s0"].cpus == 3
    assert sweep.log_folder == in_tmp / "logs" and sweep.collect is None


def test_a_trials_command_resolves_to_the_entrys_setup(in_tmp: Path) -> None:
    entry = {**TINY_PPO, "env_kwargs": {"transition_time": 0.2}, "seeds": [7]}
    sweep = load_sweep(_write(in_tmp, {"log_folder": "logs", "runs": [entry]}))
    (trial,) = sweep.trials
    cmd = trial.command(sweep.trial_dir(trial), eval_freq=0, eval_episodes=3)
    assert cmd[:4] == [sys.executable, "-m", "ghc_gym.cli", "train"]
    args = build_parser().parse_args(cmd[3:])
    config = _resolve(args, args.seed[0])
    assert config["seed"] == 7 and config["env_id"] == "ghc_gym/KukaObstacle-v2"
    assert config["env_kwargs"] == {"transition_time": 0.2}
    assert config["overrides"] == TINY_PPO["hyperparams"]
    assert config["total_timesteps"] == 64 and config["max_episode_steps"] == 16 and config["n_envs"] == 1
    assert args.log_folder == str(in_tmp / "logs" / trial.name)


@pytest.mark.parametrize(
    ("spec", "words"),
    [
        ({"runs": [TINY_PPO]}, "log_folder"),
        ({"log_folder": "l", "runs": [TINY_PPO], "seed": 3}, "unknown keys ['seed']"),
        ({"log_folder": "l", "runs": [{**TINY_PPO, "seed": 3}]}, "runs[0]: unknown keys ['seed']"),
        ({"log_folder": "l", "runs": [{"algo": "ppo"}]}, "'env' is required"),
        ({"log_folder": "l", "runs": [{**TINY_PPO, "algo": "a2c"}]}, "algo must be one of"),
        ({"log_folder": "l", "runs": [{**TINY_PPO, "seeds": [-1]}]}, "seed must be >= 0"),
        ({"log_folder": "l", "runs": [{**TINY_PPO, "seeds": "0"}]}, "seeds must be a list"),
        (
            {"log_folder": "l", "runs": [{**TINY_PPO, "total_timesteps": 0}]},
            "total_timesteps must be positive",
        ),
        ({"log_folder": "l", "runs": [{**TINY_PPO, "env_kwargs": [1]}]}, "env_kwargs must be a mapping"),
        ({"log_folder": "l", "runs": [TINY_PPO, TINY_PPO]}, "runs repeat ['ppo_ghc_gym-KukaObstacle-v2_s0']"),
        ({"log_folder": "l", "runs": []}, "runs must be a non-empty list"),
    ],
)
def test_a_wrong_sweep_file_is_an_error_naming_the_key(in_tmp: Path, spec: dict, words: str) -> None:
    with pytest.raises(ValueError) as info:
        load_sweep(_write(in_tmp, spec))
    assert words in str(info.value)


def test_a_trial_starts_over_when_interrupted_and_its_run_is_collected(in_tmp: Path) -> None:
    sweep = load_sweep(_write(in_tmp, {"log_folder": "logs", "collect": "results", "runs": [TINY_CMAES]}))
    (trial,) = sweep.trials
    stale = sweep.trial_dir(trial) / "cmaes" / "KukaObstacle-v2_0"
    stale.mkdir(parents=True)
    (stale / "left_over").write_text("an interrupted attempt")
    assert trial_status(sweep, trial) is None
    config = {
        "trial": trial.__dict__,
        "trial_dir": str(sweep.trial_dir(trial)),
        "eval_freq": 0,
        "eval_episodes": 1,
    }
    record = execute_trial(config)
    assert record == trial_status(sweep, trial)
    assert record["run_dir"] == "cmaes/KukaObstacle-v2_0" and not (stale / "left_over").exists()
    assert record["command"][:2] == ["ghc-gym", "train"]
    summary = json.loads((stale / "best_profile.json").read_text())
    assert summary["generation"] == 1
    copy = collect_trial(sweep, trial)
    assert copy == in_tmp / "results" / "cmaes" / "KukaObstacle-v2_s0"
    assert read_run_config(copy)["max_episode_steps"] == 8
    assert json.loads((copy / TRIAL_FILE).read_text()) == record


def test_a_failing_trial_raises_naming_its_log(in_tmp: Path) -> None:
    entry = {**TINY_CMAES, "env": "ghc_gym/NoSuchEnv-v1", "cpus": 1}
    sweep = load_sweep(_write(in_tmp, {"log_folder": "logs", "runs": [entry]}))
    (trial,) = sweep.trials
    config = {
        "trial": trial.__dict__,
        "trial_dir": str(sweep.trial_dir(trial)),
        "eval_freq": 0,
        "eval_episodes": 1,
    }
    with pytest.raises(RuntimeError, match="train.log"):
        execute_trial(config)
    assert trial_status(sweep, trial) is None


def _sweep(path: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    cmd = [sys.executable, "-m", "ghc_gym.cli", "sweep", str(path), "-v", "0", *args]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=path.parent, timeout=900)


def test_a_sweep_stopped_after_its_first_trial_resumes_without_rerunning_it(
    in_tmp: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("ray.tune", reason="ghc-gym sweep needs Ray Tune: pip install -e '.[tune]'")
    monkeypatch.setenv("RAY_USAGE_STATS_ENABLED", "0")
    tmp_path = in_tmp
    path = _write(
        tmp_path, {"log_folder": "logs", "collect": "results", "eval_freq": 0, "runs": [TINY_CMAES, TINY_PPO]}
    )
    # first on a local Ray instance, stopped after one trial
    first = _sweep(path, "--max-trials", "1", "--num-cpus", "2")
    assert first.returncode == 0, first.stderr[-2000:]
    assert "0 of 2 trials finished; running 1" in first.stdout
    sweep = load_sweep(path)
    done, pending = sweep.trials
    record = trial_status(sweep, done)
    assert record is not None and trial_status(sweep, pending) is None
    stamp = (sweep.trial_dir(done) / TRIAL_FILE).stat().st_mtime_ns
    copy = in_tmp / "results" / "cmaes" / "KukaObstacle-v2_s0" / TRIAL_FILE
    copied = copy.stat().st_mtime_ns

    # then resumed on a two-node cluster joined through --address
    from ray.cluster_utils import Cluster

    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    try:
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        second = _sweep(path, "--address", cluster.address)
    finally:
        cluster.shutdown()
    assert second.returncode == 0, second.stderr[-2000:]
    assert "1 of 2 trials finished; running 1" in second.stdout
    assert trial_status(sweep, done) == record  # not rerun: the same record, the same file
    assert (sweep.trial_dir(done) / TRIAL_FILE).stat().st_mtime_ns == stamp
    assert copy.stat().st_mtime_ns == copied  # its collected copy is not copied again
    ppo = trial_status(sweep, pending)
    assert ppo is not None and ppo["run_dir"] == "ppo/ghc_gym-KukaObstacle-v2_1"
    # both runs are in the zoo's layout under collect, readable as runs
    run = tmp_path / "results" / "ppo" / "ghc_gym-KukaObstacle-v2_s0"
    assert (run / "ghc_gym-KukaObstacle-v2.zip").is_file()
    assert read_run_config(run)["env_id"] == "ghc_gym/KukaObstacle-v2"
    assert (tmp_path / "results" / "cmaes" / "KukaObstacle-v2_s0" / "best_profile.json").is_file()

    third = _sweep(path, "--list")
    assert third.returncode == 0 and third.stdout.count("finished in") == 2


def test_the_shipped_sweep_file_lists_the_results_tables_runs(monkeypatch: pytest.MonkeyPatch) -> None:
    import gymnasium as gym

    import ghc_gym  # noqa: F401

    root = Path(__file__).resolve().parents[1]
    monkeypatch.chdir(root)
    sweep = load_sweep(root / "agents" / "sweeps" / "v2.yml")
    counts: dict[str, int] = {}
    for trial in sweep.trials:
        gym.spec(trial.env_id)  # registered
        counts[trial.algo] = counts.get(trial.algo, 0) + 1
    # PPO 5 seeds on the six learning set-ups, SAC 3 on obstacle and crossing, CMA-ES one each,
    # its fitness on selection seeds as the committed runs'
    assert counts == {"ppo": 30, "sac": 6, "cmaes": 6}
    assert {t.seed for t in sweep.trials if t.algo == "cmaes"} == {500}
    assert sweep.collect == root / "agents" / "logs" / "v2"


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--max-trials", "0"], "--max-trials must be positive"),
        (["--max-concurrent", "-1"], "--max-concurrent must be positive"),
        (["--address", "auto", "--num-cpus", "2"], "--num-cpus sizes a local Ray instance"),
    ],
)
def test_sweep_options_misused_are_one_line_errors(
    in_tmp: Path, capsys: pytest.CaptureFixture, args: list[str], words: str
) -> None:
    from ghc_gym.cli import main

    path = _write(in_tmp, {"log_folder": "logs", "runs": [TINY_CMAES]})
    assert main(["sweep", str(path), *args]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]


def test_sweep_list_says_which_trials_are_to_run(in_tmp: Path, capsys: pytest.CaptureFixture) -> None:
    from ghc_gym.cli import main

    path = _write(in_tmp, {"log_folder": "logs", "runs": [{**TINY_CMAES, "seeds": [0, 1]}]})
    assert main(["sweep", str(path), "--list"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out == [f"cmaes_ghc_gym-KukaObstacle-v2_s{s}  cpus=1  to run" for s in (0, 1)]
