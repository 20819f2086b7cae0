"""Training and evaluation tooling: each algorithm trains briefly through the script, then evaluates.

Cost control: 250 Hz control (``timestep=0.004``, ``control_substeps=5``; the policy still acts at
50 Hz) and episodes of 25 steps; a few hundred training steps per algorithm.
"""

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("cma")
pytest.importorskip("yaml")

import ghc_gym  # noqa: E402, F401
from ghc_gym.cli import main as cli_main  # noqa: E402
from ghc_gym.schedules import Schedule, SchedulePolicy  # noqa: E402
from ghc_gym.training.cmaes import PriorityProfile, ProfilePolicy  # noqa: E402
from ghc_gym.training.config import (  # noqa: E402
    default_conf_file,
    load_hyperparams,
    parse_kwargs,
    parse_overrides,
)
from ghc_gym.training.curves import collect_curves, plot_learning_curves, setup_label  # noqa: E402
from ghc_gym.training.policies import FixedPolicy, ScriptedPolicy, load_policies  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FAST = "{control_substeps: 5, timestep: 0.004}"
FAST_KW = {"control_substeps": 5, "timestep": 0.004}
STEPS = 25
ENV = "ghc_gym/KukaObstacle-v1"
ENV_SWITCH = "ghc_gym/KukaPrioritySwitch-v1"
ENV_ENV = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}

RUNS = {
    "ppo": (ENV, ["--n-envs", "2", "--hyperparams", "n_steps=64", "batch_size=64", "n_epochs=2"], 256),
    "sac": (ENV, ["--hyperparams", "learning_starts=50", "batch_size=32"], 150),
    "td3": ("ghc_gym/KukaForce-v1", ["--hyperparams", "learning_starts=50", "batch_size=32"], 120),
    "dqn": ("ghc_gym/KukaPrioritySwitch-v1", ["--hyperparams", "learning_starts=50", "train_freq=2"], 200),
    "cmaes": (
        ENV,
        ["--n-envs", "1", "--hyperparams", "population=4", "generations=2", "episodes=2", "n_basis=3"],
        1000,
    ),
}


def _train(algo, log_folder):
    env_id, extra, steps = RUNS[algo]
    cmd = [
        sys.executable,
        str(ROOT / "agents" / "train.py"),
        "--algo", algo, "--env", env_id, "--env-kwargs", FAST, "--seed", "0",
        "--total-timesteps", str(steps), "--max-episode-steps", str(STEPS),
        "--eval-freq", "100", "--eval-episodes", "2", "--log-folder", str(log_folder), "--no-progress",
        "-v", "0", *extra,
    ]  # fmt: skip
    subprocess.run(cmd, check=True, cwd=ROOT, env=ENV_ENV, capture_output=True, timeout=300)
    if algo == "cmaes":
        return log_folder / algo / f"{env_id.split('/')[-1]}_0"
    (run,) = (log_folder / algo).glob(f"{env_id.replace('/', '-')}_*")  # the zoo's layout
    return run


def _name(run):
    """The zoo's env name of a run folder (``ghc_gym-KukaObstacle-v1`` of ``..._1``)."""
    return run.name.rsplit("_", 1)[0]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    from concurrent.futures import ThreadPoolExecutor

    log = tmp_path_factory.mktemp("logs")
    with ThreadPoolExecutor(2) as pool:  # two processes at a time on two cores
        dirs = dict(zip(RUNS, pool.map(lambda a: _train(a, log), RUNS), strict=True))
    return log, dirs


def _evaluate(env_id, policies, out, episodes=2, extra=()):
    args = ["evaluate", "--env", env_id, "--env-kwargs", FAST, "--max-episode-steps", str(STEPS), *extra]
    args += ["--episodes", str(episodes), "--out", str(out)]
    for p in policies:
        args += ["--policy", p]
    assert cli_main(args) == 0
    return json.loads((out / "results.json").read_text())["results"]


def test_runs_hold_model_statistics_config_and_evaluations(runs):
    from ghc_gym.training.train import read_run_config

    log, dirs = runs
    for algo in ("ppo", "sac", "td3", "dqn"):
        d = dirs[algo]
        name = _name(d)
        for file in (f"{name}.zip", f"{name}/vecnormalize.pkl", f"{name}/config.yml", f"{name}/args.yml"):
            assert (d / file).is_file(), (algo, file)
        for file in ("best_model.zip", "evaluations.npz", "timing.json"):
            assert (d / file).is_file(), (algo, file)
        assert any((log / "tensorboard" / name).iterdir())
        config = read_run_config(d)
        assert config["algo"] == algo and config["env_kwargs"] == FAST_KW
        assert config["max_episode_steps"] == STEPS and config["seed"] == 0
        assert config["hyperparams"]["gamma"] == 0.99
        evaluations = np.load(d / "evaluations.npz")
        assert evaluations["results"].shape[1] == 2 and np.all(evaluations["ep_lengths"] == STEPS)
        timing = json.loads((d / "timing.json").read_text())
        assert timing["env_steps"] >= RUNS[algo][2] and 0 < timing["sampling_fraction"] < 1
        assert timing["sampling_s"] + timing["updates_s"] == pytest.approx(timing["wall_time_s"])
    assert read_run_config(dirs["ppo"])["hyperparams"]["n_envs"] == 2
    cm = dirs["cmaes"]
    summary = json.loads((cm / "best_profile.json").read_text())
    assert summary["settings"]["population"] == 4 and summary["fitness_seeds"] == [0, 1]
    assert np.array(summary["profile"]["weights"]).shape == (5, 3)
    assert len(np.load(cm / "evaluations.npz")["timesteps"]) == 2


def test_trained_models_evaluate_through_the_cli_and_reproduce(runs, tmp_path):
    _, dirs = runs
    specs = [
        f"sb3:{dirs['ppo']}",
        f"sb3:{dirs['sac']}/best_model.zip",
        f"cmaes:{dirs['cmaes']}",
        "scripted",
        "fixed:2>1>3",
    ]
    first = _evaluate(ENV, specs, tmp_path / "a")
    second = _evaluate(ENV, specs, tmp_path / "b")
    assert first == second  # same policies, same seeds: the same table
    assert [r["policy"] for r in first] == specs
    for row in first:
        assert row["episodes"] == 2 and row["length"] == STEPS and np.isfinite(row["return"])
        assert row["return"] < 0 and row["return_std_seeds"] == 0.0
        assert row["setup"] == ("run" if row["policy"].startswith(("sb3", "cmaes")) else "")
    # The CMA-ES fitness was the mean return over seeds 0 and 1: the evaluation replays it exactly.
    fitness = json.loads((dirs["cmaes"] / "best_profile.json").read_text())["fitness"]
    assert first[2]["return"] == pytest.approx(fitness, rel=1e-12)
    assert (tmp_path / "a" / "results.md").read_text().count("\n|") >= 6
    assert (
        (tmp_path / "a" / "results.csv")
        .read_text()
        .splitlines()[0]
        .startswith("policy,seeds,episodes,iqm,iqm_low,iqm_high,return")
    )
    assert len(list((tmp_path / "a" / "figures").glob("*.png"))) == len(specs)


def test_a_run_plays_in_its_own_set_up_unless_overridden(runs, tmp_path):
    """Without --env the table is the run's env; an override is named in the setup column."""
    _, dirs = runs
    spec = f"sb3:{dirs['ppo']}"
    assert (
        cli_main(
            [
                "evaluate",
                "--policy",
                spec,
                "--policy",
                "scripted",
                "--episodes",
                "1",
                "--out",
                str(tmp_path / "a"),
            ]
        )
        == 0
    )
    table = json.loads((tmp_path / "a" / "results.json").read_text())
    assert table["env_id"] == ENV and table["env_kwargs"] == FAST_KW and table["max_episode_steps"] == STEPS
    assert [r["setup"] for r in table["results"]] == ["run", ""]
    assert all(r["length"] == STEPS for r in table["results"])
    args = [
        "evaluate",
        "--policy",
        spec,
        "--max-episode-steps",
        "10",
        "--episodes",
        "1",
        "--out",
        str(tmp_path / "b"),
    ]
    assert cli_main(args) == 0
    (row,) = json.loads((tmp_path / "b" / "results.json").read_text())["results"]
    assert (
        row["length"] == 10
        and row["setup"] == f"overridden: max_episode_steps 10 (trained with {STEPS} steps)"
    )


def test_a_run_whose_env_kwargs_differ_from_the_table_is_named_before_it(runs, tmp_path, capsys):
    """``--env-kwargs "{}"`` merges nothing: the run keeps its own kwargs, and a line says so."""
    _, dirs = runs
    spec = f"sb3:{dirs['ppo']}"
    base = ["evaluate", "--env", ENV, "--policy", spec, "--episodes", "1", "--no-figures"]
    capsys.readouterr()
    assert cli_main([*base, "--env-kwargs", "{}", "--out", str(tmp_path / "a")]) == 0
    notes = [line for line in capsys.readouterr().out.splitlines() if line.startswith("note:")]
    assert notes == [
        f"note: {spec} plays with its run's env kwargs {FAST_KW} (the table's: {{}}; its return "
        "includes any reward term they set; --env-kwargs sets a key)"
    ]
    table = json.loads((tmp_path / "a" / "results.json").read_text())
    assert table["setups"][spec]["env_kwargs"] == FAST_KW and table["setups"][spec]["note"] == "run"
    # Setting a key overrides it and the table's set-up then is the run's: no line.
    override = json.dumps(FAST_KW)
    assert cli_main([*base, "--env-kwargs", override, "--out", str(tmp_path / "b")]) == 0
    assert not [line for line in capsys.readouterr().out.splitlines() if line.startswith("note:")]


def test_dqn_acts_on_its_hierarchies(runs, tmp_path):
    _, dirs = runs
    env_id = "ghc_gym/KukaPrioritySwitch-v1"
    specs = [f"sb3:{dirs['dqn']}", "schedule:paper", "scripted"]
    rows = _evaluate(env_id, specs, tmp_path, episodes=1, extra=["--video"])
    videos = sorted((tmp_path / "videos").iterdir())
    assert len(videos) == 3 and all(v.stat().st_size > 1000 for v in videos)
    # In the first phase the paper schedule (3>2>1) and the scripted rule (weights of 3>2>1) agree.
    assert rows[1]["return"] == pytest.approx(rows[2]["return"], rel=1e-12)
    env = gym.make(env_id, max_episode_steps=STEPS, **FAST_KW)
    (policy,) = load_policies(f"sb3:{dirs['dqn']}", env)
    wrapped = policy.wrap_env(env)
    assert wrapped.action_space.n == 8 and wrapped.unwrapped.transition_time == 0.1
    obs, _ = wrapped.reset(seed=0)
    action, _ = policy.predict(obs)
    assert 0 <= int(action) < 8
    batch, _ = policy.predict(np.stack([obs, obs]))
    assert batch.shape == (2,)


def test_sb3_policy_matches_a_manual_vecnormalize_rollout(runs):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    _, dirs = runs
    d = dirs["ppo"]
    env = gym.make(ENV, max_episode_steps=STEPS, **FAST_KW)
    (policy,) = load_policies(f"sb3:{d}", env)
    venv = VecNormalize.load(str(d / _name(d) / "vecnormalize.pkl"), DummyVecEnv([lambda: env]))
    venv.training = False
    model = PPO.load(d / f"{_name(d)}.zip")
    venv.seed(3)
    obs = venv.reset()
    for _ in range(5):
        expected, _ = model.predict(obs, deterministic=True)
        got, _ = policy.predict(venv.get_original_obs())
        np.testing.assert_allclose(got, expected, rtol=1e-6)
        obs, *_ = venv.step(expected)


# The paper schedule is for the priority-switching envs: not paired with the force env.
@pytest.mark.parametrize(
    "env_id, spec",
    [
        (env_id, spec)
        for env_id in ("ghc_gym/KukaObstacle-v1", "ghc_gym/KukaPrioritySwitch-v1", "ghc_gym/KukaForce-v1")
        for spec in ("scripted", "schedule:paper", "fixed:1>2>3", "alpha:0.8,0.5,0.5")
        if not ("Force" in env_id and spec == "schedule:paper")
    ],
)
def test_baselines_act_alike_in_a_plain_env_and_under_vecnormalize(env_id, spec):
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    kwargs = {**FAST_KW, "phase_duration": 0.2} if "Switch" in env_id else FAST_KW
    (policy,) = load_policies(spec, gym.make(env_id, **kwargs))
    plain = gym.make(env_id, **kwargs)
    obs, _ = plain.reset(seed=1)
    venv = VecNormalize(DummyVecEnv([lambda: gym.make(env_id, **kwargs)] * 2))
    venv.seed(1)
    venv.reset()
    actions = set()
    for _ in range(60):
        a_plain, _ = policy.predict(obs)
        a_vec, _ = policy.predict(venv.get_original_obs())
        assert a_vec.shape == (2, *a_plain.shape)
        np.testing.assert_array_equal(a_vec[0], a_plain)
        actions.add(tuple(np.round(a_plain, 6)))
        obs, *_ = plain.step(a_plain)
        venv.step(a_vec)
    if spec in ("scripted", "schedule:paper") and "Obstacle" not in env_id:
        assert len(actions) >= 2  # the hierarchy changed within 1.2 s (0.2 s phases, force switch at 1 s)


def test_schedule_policy_from_the_paper_in_the_registered_env():
    env = gym.make("ghc_gym/KukaPrioritySwitch-v1")
    policy = SchedulePolicy(Schedule.paper(), env)  # 0.005 s transitions, the env's 0 s: sampled
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs)
    np.testing.assert_allclose(action, env.unwrapped.encode_action("3>2>1"))
    obs[-1] = 10.0
    np.testing.assert_allclose(policy.predict(obs)[0], env.unwrapped.encode_action("1>2>3"), atol=1e-6)


def test_scripted_rules_read_the_observation():
    env = gym.make(ENV, obstacle="fixed")
    obs, _ = env.reset(seed=0)
    assert env.unwrapped.scripted_hierarchy(obs) == env.unwrapped.scripted_hierarchy()
    obs[env.unwrapped.observation_layout["obstacle_distance"]] = 0.1
    assert ScriptedPolicy(env).predict(obs)[0].tolist() == env.unwrapped.encode_action("1>2>3").tolist()
    switch = gym.make("ghc_gym/KukaPrioritySwitch-v1").unwrapped

    def rule(weights):
        obs = np.zeros(switch.observation_space.shape)
        obs[switch.observation_layout["reward_weights"]] = weights
        return switch.scripted_hierarchy(obs)

    assert [rule(w) for w in ([1, 0.1, 0.01], [1, 0, 0.1], [0.01, 1, 0.1])] == ["1>2>3", "1>3", "2>3>1"]


def test_profile_policy_rbf_sigmoid():
    profile = PriorityProfile(np.array([[0.0, 0.0, 0.0], [2.0, 2.0, 2.0]]), duration=4.0)
    np.testing.assert_allclose(profile.params(1.3), [0.5, 1 / (1 + np.exp(-2.0))])
    ramp = PriorityProfile(np.array([[-6.0, 6.0]]), duration=1.0)
    x = ramp.params(np.array([0.0, 0.5, 1.0]))[:, 0]
    assert x[0] < 0.01 and x[1] == pytest.approx(0.5) and x[2] > 0.99
    actions, _ = ProfilePolicy(ramp).predict(np.array([[0.0], [1.0]]))
    assert actions.shape == (2, 1) and actions[0, 0] < -0.98 and actions[1, 0] > 0.98


def test_config_parsing_is_safe_and_zoo_compatible(tmp_path):
    assert parse_kwargs('{"targets": "paper", "phase_duration": 4}') == {
        "targets": "paper",
        "phase_duration": 4,
    }
    assert parse_kwargs("{targets: paper}") == {"targets": "paper"}
    path = tmp_path / "kw.yml"
    path.write_text("control_substeps: 5\n")
    assert parse_kwargs(str(path)) == {"control_substeps": 5}
    with pytest.raises(Exception, match="python"):
        parse_kwargs("!!python/object/apply:os.system ['true']")
    with pytest.raises(ValueError, match="mapping"):
        parse_kwargs("[1, 2]")
    assert parse_overrides(["n_steps=64", "gamma:0.9", "net=[64, 64]"]) == {
        "n_steps": 64,
        "gamma": 0.9,
        "net": [64, 64],
    }
    periods: dict[tuple[str, str], float] = {}
    for algo in ("ppo", "sac", "td3", "dqn"):
        for env_id in ghc_gym.envs.registration.ENV_SPECS:
            hp = load_hyperparams(default_conf_file(algo), env_id)
            if env_id in ghc_gym.envs.registration.LATEST_IDS and env_id.endswith("-v2"):
                # the registered set-up learns as it is: nothing but what the algorithm needs
                assert not hp.get("env_wrapper") and set(hp.get("env_kwargs") or {}) <= {"action"}
            assert hp["normalize"] == {"norm_obs": True, "norm_reward": True}
            # every set-up discounts over ~2 s of simulated time, whatever its decision rate
            kw = hp.get("env_kwargs") or {}
            key = (env_id, json.dumps(kw, sort_keys=True))
            if key not in periods:  # the env's own policy period (control_substeps * timestep)
                env = gym.make(env_id, **kw)
                periods[key] = env.unwrapped.dt
                env.close()
            period = periods[key]
            assert period / (1 - hp["gamma"]) == pytest.approx(2.0, rel=1e-6), (algo, env_id)
            assert isinstance(hp["policy_kwargs"], dict) and hp["n_timesteps"] >= 1e5


def test_fixed_alpha_policy_is_non_strict():
    env = gym.make(ENV)
    policy = FixedPolicy(env, params=[0.8, 0.5, 0.5])
    env.reset(seed=0)
    env.step(policy.predict(np.zeros(45))[0])
    alpha = env.unwrapped.alpha
    assert alpha[0, 1] == pytest.approx(0.8) and alpha[1, 0] == pytest.approx(0.2)
    with pytest.raises(ValueError):
        FixedPolicy(env, params=[1.5, 0, 0])


def test_learning_curves_from_the_runs(runs, tmp_path):
    log, _ = runs
    curves = collect_curves(log)
    setup = setup_label(ENV, FAST_KW, STEPS)
    assert setup == "ghc_gym/KukaObstacle-v1 {control_substeps: 5, max_episode_steps: 25, timestep: 0.004}"
    assert set(curves) == {
        setup_label(e, FAST_KW, STEPS) for e in (ENV, "ghc_gym/KukaForce-v1", "ghc_gym/KukaPrioritySwitch-v1")
    }
    assert set(curves[setup]) == {"ppo", "sac", "cmaes"}
    assert set(curves[setup_label("ghc_gym/KukaForce-v1", FAST_KW, STEPS)]) == {"td3"}
    ((seed, steps, returns),) = curves[setup]["ppo"]
    assert seed == 0 and len(steps) == len(returns) >= 1 and np.all(returns < 0)
    written = plot_learning_curves(log, tmp_path)
    suffix = "_control-substeps-5_max-episode-steps-25_timestep-0.004.png"
    assert sorted(p.name for p in written) == [
        f"learning_curves_KukaForce-v1{suffix}",
        f"learning_curves_KukaObstacle-v1{suffix}",
        f"learning_curves_KukaPrioritySwitch-v1{suffix}",
    ]


def test_learning_curves_keep_set_ups_apart(runs, tmp_path):
    """A copy of a run under another preset is another set-up, with a figure of its own."""
    import shutil

    import yaml

    from ghc_gym.training.zoo import load_zoo_yaml

    log, dirs = runs
    other = tmp_path / "logs"
    shutil.copytree(dirs["ppo"], other / "ppo" / dirs["ppo"].name)
    shutil.copytree(dirs["ppo"], other / "real" / "ppo" / dirs["ppo"].name)
    args_path = other / "real" / "ppo" / dirs["ppo"].name / _name(dirs["ppo"]) / "args.yml"
    args = load_zoo_yaml(args_path)
    args["env_kwargs"] = {"preset": "real"}
    args_path.write_text(yaml.safe_dump(args))
    curves = collect_curves(other)
    assert set(curves) == {setup_label(ENV, FAST_KW, STEPS), "ghc_gym/KukaObstacle-v1 {preset: real}"}
    names = sorted(p.name for p in plot_learning_curves(other, tmp_path / "figures"))
    assert "learning_curves_KukaObstacle-v1_preset-real.png" in names and len(names) == 2


def test_ghc_gym_train_and_the_zoo_run_the_same_set_up(tmp_path):
    """``python -m rl_zoo3.train`` with the shipped file and ``ghc-gym train`` train the same model."""
    pytest.importorskip("rl_zoo3")
    import torch

    from ghc_gym.training.zoo import load_zoo_yaml

    env_id = "ghc_gym/KukaObstacle-v2"
    common = [
        "--seed",
        "0",
        "--eval-freq",
        "-1",
        "--hyperparams",
        "n_steps:64",
        "batch_size:64",
        "n_epochs:1",
    ]
    zoo = [
        sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", env_id, "--gym-packages", "ghc_gym",
        "--conf-file", str(default_conf_file("ppo")), "-n", "128", "-f", str(tmp_path / "zoo"),
        "--env-kwargs", "max_episode_steps:40", "--num-threads", "1", *common, "n_envs:1",
    ]  # fmt: skip
    ours = [
        sys.executable, "-m", "ghc_gym.cli", "train", "--algo", "ppo", "--env", env_id, "--total-timesteps",
        "128", "--log-folder", str(tmp_path / "ours"), "--max-episode-steps", "40", "--n-envs", "1",
        "--eval-freq", "0", "--seed", "0", "--hyperparams", "n_steps=64", "batch_size=64", "n_epochs=1",
        "--no-progress", "-v", "0",
    ]  # fmt: skip
    for cmd in (zoo, ours):
        subprocess.run(cmd, check=True, cwd=tmp_path, env=ENV_ENV, capture_output=True, timeout=300)
    name = "ghc_gym-KukaObstacle-v2"
    (zoo_run,) = (tmp_path / "zoo" / "ppo").iterdir()
    (our_run,) = (tmp_path / "ours" / "ppo").iterdir()
    assert load_zoo_yaml(zoo_run / name / "config.yml") == load_zoo_yaml(our_run / name / "config.yml")
    zoo_args, our_args = (load_zoo_yaml(r / name / "args.yml") for r in (zoo_run, our_run))
    for key in ("algo", "env", "env_kwargs", "seed", "n_timesteps", "conf_file", "gym_packages"):
        assert zoo_args[key] == our_args[key], key
    from stable_baselines3 import PPO

    a, b = (PPO.load(r / f"{name}.zip", device="cpu").policy.state_dict() for r in (zoo_run, our_run))
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)  # the same training


def test_a_resumed_run_trains_on_as_the_zoos_resume_does(tmp_path):
    """``ghc-gym train --trained-agent`` runs the zoo's resume: the same model, statistics carried on."""
    pytest.importorskip("rl_zoo3")
    import pickle

    import torch
    from stable_baselines3 import PPO

    from ghc_gym.training.zoo import load_zoo_yaml

    env_id, name = "ghc_gym/KukaObstacle-v2", "ghc_gym-KukaObstacle-v2"
    small = ["--hyperparams", "n_steps=64", "batch_size=64", "n_epochs=1"]
    ours = [sys.executable, "-m", "ghc_gym.cli", "train", "--algo", "ppo", "--eval-freq", "0"]
    ours += ["--no-progress", "-v", "0", "--n-envs", "1"]
    base = [*ours, "--env", env_id, "--total-timesteps", "128", "--max-episode-steps", "40", "--seed", "3"]

    def run(cmd):
        subprocess.run(cmd, check=True, cwd=tmp_path, env=ENV_ENV, capture_output=True, timeout=300)

    run([*base, "--log-folder", str(tmp_path / "first"), *small])
    (first,) = (tmp_path / "first" / "ppo").iterdir()
    # ours: env, seed, env kwargs and episode length come from the run
    resume = [
        "--trained-agent",
        str(first),
        "--total-timesteps",
        "64",
        "--log-folder",
        str(tmp_path / "ours"),
    ]
    run([*ours, *resume, *small])
    zoo = [
        sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", env_id, "--gym-packages", "ghc_gym",
        "--conf-file", str(default_conf_file("ppo")), "-n", "64", "-f", str(tmp_path / "zoo"), "--seed", "3",
        "--env-kwargs", "max_episode_steps:40", "--num-threads", "1", "--eval-freq", "-1",
        "--trained-agent", str(first / f"{name}.zip"),
        "--hyperparams", "n_steps:64", "batch_size:64", "n_epochs:1", "n_envs:1",
    ]  # fmt: skip
    run(zoo)
    (resumed,) = (tmp_path / "ours" / "ppo").iterdir()
    (zoo_resumed,) = (tmp_path / "zoo" / "ppo").iterdir()
    args = load_zoo_yaml(resumed / name / "args.yml")
    assert args["trained_agent"] == str(first / f"{name}.zip") and args["seed"] == 3
    assert args["env_kwargs"] == {"max_episode_steps": 40} and args["n_timesteps"] == 64
    a, b, c = (
        PPO.load(r / f"{name}.zip", device="cpu").policy.state_dict() for r in (resumed, zoo_resumed, first)
    )
    assert all(torch.equal(a[k], b[k]) for k in a)  # the zoo's resume, step for step
    assert not all(torch.equal(a[k], c[k]) for k in a)  # and it did train on
    stats = [pickle.loads((r / name / "vecnormalize.pkl").read_bytes()) for r in (first, resumed)]
    counts = [s.obs_rms.count for s in stats]
    assert counts[1] > counts[0] > 128  # the first run's statistics, carried on by 64 more steps


@pytest.mark.parametrize(
    "args, message",
    [
        (["--algo", "sac"], "is a ppo run, not sac"),
        (["--algo", "cmaes"], "resumes zoo runs of ppo, sac, td3, dqn, not cmaes"),
        (["--env", "ghc_gym/KukaObstacle-v2"], "names ghc_gym/KukaCrossing-v1 runs, not --env"),
        (["--env-kwargs", "{}"], "--env-kwargs: a run trained on from --trained-agent keeps its own set-up"),
        (["--max-episode-steps", "50"], "--max-episode-steps: a run trained on"),
        (["--seed", "1", "2"], "--seed gives 2 seeds for 1 --trained-agent runs"),
        (["--hyperparams", "n_epochs=5"], r"other hyperparameters .*n_epochs: run's 10, now 5"),
        (["--n-envs", "4"], r"n_envs: run's 2, now 4"),
        (
            ["--hyperparams", "env_kwargs={}"],
            "--hyperparams env_kwargs: a run trained on from --trained-agent",
        ),
        (["--save-replay-buffer"], "--save-replay-buffer: ppo has no replay buffer"),
        (["--backend", "rllib"], "resumes zoo runs \\(the sb3 backend\\)"),
    ],
)
def test_a_resumed_run_keeps_its_set_up_or_says_why_not(args, message):
    from ghc_gym.training.train import add_train_arguments, run

    crossing = str(ROOT / "agents/results/v2/runs/ppo/ghc_gym-KukaCrossing-v1_1")
    parser = add_train_arguments(argparse.ArgumentParser())
    argv = ["--trained-agent", crossing, *args]
    if "--algo" not in args:
        argv += ["--algo", "ppo"]
    with pytest.raises(SystemExit, match=message):
        run(parser.parse_args(argv))


def test_resuming_is_refused_where_the_run_could_not_train_on_as_it_was(tmp_path):
    import shutil

    from ghc_gym.training.train import add_train_arguments, run

    runs = ROOT / "agents/results/v2/runs"
    crossing = runs / "ppo" / "ghc_gym-KukaCrossing-v1_1"
    parser = add_train_arguments(argparse.ArgumentParser())

    def refused(paths, message, algo="ppo"):
        with pytest.raises(SystemExit, match=message):
            run(parser.parse_args(["--algo", algo, "--trained-agent", *map(str, paths)]))

    refused([crossing, runs / "ppo" / "ghc_gym-KukaForce-v2_1"], "runs of several envs")
    refused([crossing, crossing], "more than once")
    refused([tmp_path], "no training run at")
    refused([crossing / "typo.zip"], "no model file")
    refused([crossing / "ghc_gym-KukaCrossing-v1"], "is the parameters folder of the zoo run")
    # an off-policy run trains on from its replay buffer, which the committed runs did not keep
    refused([runs / "sac" / "ghc_gym-KukaObstacle-v2_1"], "replay buffer, which the run did not save", "sac")
    # the statistics are the final model's: not those of the best model
    copy = tmp_path / "run"
    shutil.copytree(crossing, copy)
    shutil.copy(copy / "ghc_gym-KukaCrossing-v1.zip", copy / "best_model.zip")
    refused([copy / "best_model.zip"], "statistics are its final model's")
    (copy / "ghc_gym-KukaCrossing-v1" / "vecnormalize.pkl").unlink()
    refused([copy], "its statistics \\(vecnormalize.pkl\\) are missing")


def test_a_resumed_run_takes_its_env_kwargs_not_the_files(tmp_path):
    """The zoo would take a resumed run's env kwargs from the file: the run's own go to it."""
    import yaml

    from ghc_gym.training.train import _resolve, _resumed_runs, add_train_arguments
    from ghc_gym.training.zoo import zoo_arguments

    entry = load_hyperparams(default_conf_file("ppo"), "ghc_gym/KukaCrossing-v1")
    conf = tmp_path / "ppo.yml"
    conf.write_text(
        yaml.safe_dump({"ghc_gym/KukaCrossing-v1": {**entry, "env_kwargs": {"max_episode_steps": 20}}})
    )
    crossing = ROOT / "agents/results/v2/runs/ppo/ghc_gym-KukaCrossing-v1_1"
    args = add_train_arguments(argparse.ArgumentParser()).parse_args(
        ["--algo", "ppo", "--trained-agent", str(crossing), "--conf-file", str(conf)]
    )
    (info,) = _resumed_runs(args)
    argv = zoo_arguments(_resolve(args, args.seed[0], info), tmp_path)
    assert "--env-kwargs" not in argv  # the run had none
    assert argv[argv.index("--hyperparams") + 1] == "env_kwargs:{}"


def test_hyperparameter_differences_ignore_what_training_adds():
    from ghc_gym.training.resume import hyperparameter_differences

    saved = {
        "gamma": 0.95,
        "normalize": {"gamma": 0.95, "norm_obs": True},
        "policy_kwargs": {"net_arch": [8], "use_sde": False},
        "n_timesteps": 1e6,
        "n_epochs": 10,
        "env_kwargs": {"action": "priorities"},
    }
    current = {"gamma": 0.95, "normalize": {"norm_obs": True}, "policy_kwargs": {"net_arch": [8]}}
    current |= {"n_timesteps": 3e5, "n_epochs": 10.0}
    assert hyperparameter_differences(saved, current) == []
    # what training overwrites is compared as training writes it
    overwritten = {**current, "normalize": {"norm_obs": True, "gamma": 0.9}}
    overwritten["policy_kwargs"] = {"net_arch": [8], "use_sde": True}
    assert hyperparameter_differences(saved, overwritten) == []
    assert hyperparameter_differences(saved, {**current, "gamma": 0.99}) == [
        "gamma: run's 0.95, now 0.99",
        "normalize: run's {'gamma': 0.95, 'norm_obs': True}, now {'norm_obs': True}",
    ]
    assert hyperparameter_differences(saved, {**current, "use_sde": True}) == [
        "policy_kwargs: run's {'net_arch': [8], 'use_sde': False}, now {'net_arch': [8]}",
        "use_sde: run's not set, now True",
    ]
    assert hyperparameter_differences(saved, {**current, "ent_coef": 0.01}) == [
        "ent_coef: run's not set, now 0.01"
    ]
    ppo_saved = {k: v for k, v in saved.items() if k != "policy_kwargs"} | {
        "policy_kwargs": {"net_arch": [8]}
    }
    assert hyperparameter_differences(ppo_saved, current) == []  # an algorithm that does not add use_sde


def test_episode_series_mark_the_reward_phases(tmp_path):
    """Recorded episodes carry the reward phase, and the figure marks each phase's changes."""
    from ghc_gym.training.evaluate import plot_episode, run_episode

    env = gym.make(ENV_SWITCH, max_episode_steps=10, phase_duration=0.1, **FAST_KW)  # 5 steps a phase
    _, series = run_episode(env, FixedPolicy(env, "1>2>3"), seed=0, record=True)
    assert list(series["phase"]) == [0, 0, 0, 0, 1, 1, 1, 1, 1, 2]
    assert list(series["phase_order"][[0, 4, 9]]) == ["3>2>1", "1>2>3", "2>1>3"]  # the paper's phases
    plot_episode(series, env.unwrapped.task_names, "phases", tmp_path / "episode.png")
    assert (tmp_path / "episode.png").stat().st_size > 10_000


def test_non_strict_search_ranks_its_grid(tmp_path):
    """``agents/search_alpha.py`` plays every grid point and names the one of highest return."""
    out = tmp_path / "search"
    cmd = [
        sys.executable, str(ROOT / "agents" / "search_alpha.py"), "--env", "ghc_gym/KukaPrioritySwitch-v1",
        "--env-kwargs", FAST, "--max-episode-steps", "10", "--grid", "0,1", "--episodes", "1",
        "--out", str(out),
    ]  # fmt: skip
    done = subprocess.run(cmd, check=True, cwd=ROOT, env=ENV_ENV, capture_output=True, text=True, timeout=300)
    table = json.loads((out / "results.json").read_text())
    returns = {row["policy"]: row["return"] for row in table["results"]}
    assert len(returns) == 8 and table["seeds"] == [500]
    best = json.loads((out / "best.json").read_text())["ranked"][0]["policy"]
    assert returns[best] == max(returns.values()) and done.stdout.strip().endswith(f"best: {best}")
    bad = subprocess.run(
        [*cmd[:-2], "--grid", "0,2", "--out", str(out)], cwd=ROOT, capture_output=True, text=True
    )
    assert bad.returncode != 0 and "--grid values must lie in [0, 1]" in bad.stderr


def test_cli_errors_are_one_line_and_debug_shows_the_traceback(capsys):
    from ghc_gym.cli import error_line, main

    code = main(
        ["evaluate", "--env", "ghc_gym/KukaObstacle-v1", "--policy", "sb3:agents/results/runs/ppo/NoSuch_*"]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1
    assert "no run with a model matches" in err[0] and "models found:" in err[0]
    assert "KukaObstacle-v1_2" in err[0]
    with pytest.raises(FileNotFoundError):
        main(["--debug", "evaluate", "--env", "ghc_gym/KukaObstacle-v1", "--policy", "sb3:nowhere/NoSuch_*"])
    gl = RuntimeError("an OpenGL platform library has not been loaded into this process")
    assert "MUJOCO_GL=egl" in error_line(gl) and "MUJOCO_GL=osmesa" in error_line(gl)


def test_a_glob_keeps_the_runs_with_a_model_and_says_which_it_left_out(capsys):
    from ghc_gym.training.policies import load_policies

    env = gym.make("ghc_gym/KukaObstacle-v1")
    runs = Path(__file__).resolve().parents[1] / "agents" / "results" / "runs" / "ppo"
    policies = load_policies(f"sb3:{runs}/KukaObstacle-v1_*", env)
    assert [p.path.parent.name for p in policies] == ["KukaObstacle-v1_2"]
    assert "left out the matches without a model" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args, message",
    [
        (["--num-env-runners", "2"], "options of --backend rllib"),
        (["--address", "127.0.0.1:6379"], "options of --backend rllib"),
        (["--backend", "rllib", "--algo", "sac"], "runs PPO only"),
        (["--backend", "rllib", "--n-envs", "4"], "options of the sb3 backend"),
    ],
)
def test_the_backends_options_are_never_ignored(args, message):
    from ghc_gym.training.train import add_train_arguments, run

    parser = add_train_arguments(argparse.ArgumentParser())
    argv = ["--env", "ghc_gym/KukaObstacle-v2", *args]
    if "--algo" not in args:
        argv += ["--algo", "ppo"]
    with pytest.raises(SystemExit, match=message):
        run(parser.parse_args(argv))


def test_evaluation_conditions_are_parsed_and_checked():
    from ghc_gym.training.evaluate import condition_label, parse_condition

    assert parse_condition("nominal") == {}
    parsed = parse_condition("mass_mismatch=0.2,delay=0.005")
    assert parsed == {"mass_mismatch": 0.2, "delay": 0.005}
    assert condition_label(parsed) == "mass_mismatch=0.2,delay=0.005" and condition_label({}) == "nominal"
    with pytest.raises(ValueError, match="NAME in"):
        parse_condition("mass=0.2")
    with pytest.raises(ValueError, match="must be a number"):
        parse_condition("delay=soon")
    with pytest.raises(ValueError, match="mass_mismatch"):
        parse_condition("mass_mismatch=2")


def test_evaluation_under_conditions_writes_one_table_of_all(tmp_path):
    from ghc_gym.training.evaluate import evaluate_conditions

    rows = evaluate_conditions(
        ["fixed:2>1>3"],
        [{}, {"mass_mismatch": 0.3}],
        out=tmp_path,
        verbose=False,
        env_id="ghc_gym/KukaObstacle-v2",
        episodes=1,
        seed=1000,
        max_episode_steps=20,
        figures=False,
    )
    assert [r["condition"] for r in rows] == ["nominal", "mass_mismatch=0.3"]
    assert rows[0]["return"] != rows[1]["return"]  # the mismatch changes MuJoCo's arm
    assert (tmp_path / "conditions.md").is_file() and (
        tmp_path / "mass_mismatch_0_3" / "results.json"
    ).is_file()
    for key in ("velocity_violations", "position_violations", "saturated_ticks", "energy", "ended_early"):
        assert key in rows[0]
    assert rows[0]["energy"] > 0.0


def test_a_condition_replaces_a_randomised_runs_own_conditions():
    """A set-up trained with randomisation (mass mismatch and noise among its env arguments) plays
    each evaluation condition alone: the same returns as the set-up without those arguments."""
    from ghc_gym.training.evaluate import evaluate_conditions, with_conditions

    randomised = {"preset": "real", "mass_mismatch": 0.3, "q_noise": 0.001, "v_noise": 0.01}
    assert with_conditions(randomised, {}) == {"preset": "real"}
    assert with_conditions(randomised, {"delay": 0.004, "q_noise": 0.0}) == {"preset": "real", "delay": 0.004}
    with pytest.raises(ValueError, match="unknown names"):
        with_conditions(randomised, {"mass": 0.1})
    conditions = [{}, {"delay": 0.004}]
    options = {"env_id": "ghc_gym/KukaObstacle-v2", "episodes": 1, "seed": 1000, "max_episode_steps": 20}
    rows = {
        name: evaluate_conditions(
            ["fixed:2>1>3"], conditions, verbose=False, env_kwargs=kwargs, figures=False, **options
        )
        for name, kwargs in (("randomised", randomised), ("plain", {"preset": "real"}))
    }
    assert [r["return"] for r in rows["randomised"]] == [r["return"] for r in rows["plain"]]
    assert rows["plain"][0]["return"] != rows["plain"][1]["return"]  # the delay is played


def test_the_notices_name_missing_keys_other_envs_and_a_table_taken_from_a_run():
    from ghc_gym.training.play_setups import SpecSetup, own_setup_notices
    from ghc_gym.training.run_setup import RunSetup

    table = RunSetup(ENV, {"jerk_weight": 0.01, "mass_mismatch": 0.3}, None)
    other = RunSetup(ENV, {"mass_mismatch": 0.1}, None)
    force = RunSetup("ghc_gym/KukaForce-v2", {}, None)
    setups = {
        "sb3:a": SpecSetup(table, "run", (table,)),
        "sb3:b": SpecSetup(other, "run", (other,)),
        "sb3:c": SpecSetup(force, "run", (force,)),
        "scripted": SpecSetup(table, ""),
    }
    lines = own_setup_notices(table, setups, kwargs_given=False)
    assert lines[0].startswith("note: the table's env kwargs {'jerk_weight': 0.01, 'mass_mismatch': 0.3} is")
    assert lines[1].startswith("note: sb3:b plays with its run's env kwargs {'mass_mismatch': 0.1} and ")
    assert "without the table's ['jerk_weight']" in lines[1]
    assert lines[2] == f"note: sb3:c plays in ghc_gym/KukaForce-v2, not the table's {ENV}"
    assert len(lines) == 3
    # Under conditions, the condition arguments are replaced and not compared; given kwargs: no table line.
    lines = own_setup_notices(table, setups, kwargs_given=True, without=["mass_mismatch"])
    assert [line.split(" plays")[0] for line in lines] == ["note: sb3:b", "note: sb3:c"]
    assert "{}" in lines[0] and "without the table's ['jerk_weight']" in lines[0]
    # A glob: one line per run that differs, named by its place; an episode limit taken from a run.
    limited = RunSetup(ENV, table.env_kwargs, 25)
    glob = {"sb3:g*": SpecSetup(table, "run", (table, other, limited)), "scripted": SpecSetup(limited, "")}
    lines = own_setup_notices(limited, glob, kwargs_given=True, steps_given=False)
    assert lines[0] == (
        "note: the table's episode limit (25 steps) is the first run's: the policies that are not training "
        "runs play in them (give --env-kwargs or --max-episode-steps to choose)"
    )
    assert lines[1] == (
        "note: sb3:g* (run 1 of 3) plays episodes of its run's limit (the registered limit; the table's: "
        "25 steps; --max-episode-steps sets it)"
    )
    assert lines[2].startswith(
        "note: sb3:g* (run 2 of 3) plays with its run's env kwargs {'mass_mismatch': 0.1}"
    )
    assert lines[3].startswith("note: sb3:g* (run 2 of 3) plays episodes of its run's limit")
    assert len(lines) == 4  # run 3 plays in the table's set-up
    # A glob whose runs all differ alike: one line for all.
    alike = {"sb3:g*": SpecSetup(other, "run", (other, other))}
    assert own_setup_notices(table, alike, without=["mass_mismatch"]) == [
        "note: sb3:g* (each of its 2 runs) plays with its run's env kwargs {} and without the table's "
        "['jerk_weight'] (the table's: {'jerk_weight': 0.01}; its return includes any reward term they set; "
        "--env-kwargs sets a key)"
    ]


def test_each_run_of_a_glob_plays_in_its_own_set_up_plus_the_override(runs, tmp_path, capsys):
    """Two runs trained in different env kwargs, evaluated by one glob with an episode-limit
    override: each plays in its own kwargs (the second's returns are those it has alone), and a
    run whose limit differs from the table's is named before the table."""
    import shutil

    from ghc_gym.training.zoo import read_run

    _, dirs = runs
    name = _name(dirs["ppo"])
    first, second = tmp_path / "glob" / f"{name}_1", tmp_path / "glob" / f"{name}_2"
    shutil.copytree(dirs["ppo"], first)
    shutil.copytree(dirs["ppo"], second)
    for file in ("args.yml", "config.yml"):
        path = second / name / file
        text = path.read_text()
        assert "control_substeps: 5" in text
        path.write_text(text.replace("control_substeps: 5", "control_substeps: 4"))
    assert read_run(second).env_kwargs == {**FAST_KW, "control_substeps": 4}
    base = ["evaluate", "--max-episode-steps", "10", "--episodes", "2", "--no-figures"]
    glob = f"sb3:{tmp_path / 'glob' / name}_*"
    assert cli_main([*base, "--policy", glob, "--out", str(tmp_path / "a")]) == 0
    assert cli_main([*base, "--policy", f"sb3:{second}", "--out", str(tmp_path / "b")]) == 0
    assert cli_main([*base, "--policy", f"sb3:{first}", "--out", str(tmp_path / "c")]) == 0
    (both,) = json.loads((tmp_path / "a" / "results.json").read_text())["episode_returns"].values()
    (alone,) = json.loads((tmp_path / "b" / "results.json").read_text())["episode_returns"].values()
    (own,) = json.loads((tmp_path / "c" / "results.json").read_text())["episode_returns"].values()
    assert both == [own[0], alone[0]] and both[0] != both[1]
    table = json.loads((tmp_path / "a" / "results.json").read_text())
    runs = table["setups"][glob]["runs"]
    assert [r["env_kwargs"]["control_substeps"] for r in runs] == [5, 4]
    assert all(r["max_episode_steps"] == 10 for r in runs)
    assert table["setups"][glob]["note"] == f"overridden: max_episode_steps 10 (trained with {STEPS} steps)"
    notes = [line for line in capsys.readouterr().out.splitlines() if line.startswith("note:")]
    assert [n.split(" plays")[0] for n in notes if glob in n] == [f"note: {glob} (run 2 of 2)"]


def test_an_algorithm_ghc_gym_does_not_play_is_named_in_the_error():
    from ghc_gym.training.train import algo_class

    assert algo_class("ppo").__name__ == "PPO"
    with pytest.raises(ValueError, match=r"algo must be one of \['dqn', 'ppo', 'sac', 'td3'\].*'a2c'"):
        algo_class("a2c")
