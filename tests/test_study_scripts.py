"""The action-space study's scripts: the tuned set-ups they build (no training here)."""

import importlib.util
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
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


curves = _load("action_space_curves")
study_table = _load("action_space_table")


def _fake_run(folder: Path, layer: str, k: int, substeps: int, returns: list[float], rate: float) -> None:
    """A run folder as ``ghc-gym train`` writes it: config, evaluations every 100 steps, monitors.

    Its two training envs each end an episode of 50 steps every ``50 / rate`` wall seconds.
    """
    import numpy as np
    import yaml

    run = folder / layer / "ppo" / f"ghc_gym-KukaObstacle-v2_{k}"
    run.mkdir(parents=True)
    kwargs = {"action": layer, "control_substeps": substeps}
    (run / "config.yml").write_text(
        yaml.safe_dump({"algo": "ppo", "env_id": "ghc_gym/KukaObstacle-v2", "env_kwargs": kwargs, "seed": k})
    )
    steps = 100 * np.arange(1, len(returns) + 1)
    results = np.array([[r - 1.0, r + 1.0] for r in returns])  # 2 episodes per evaluation, mean r
    np.savez(run / "evaluations.npz", timesteps=steps, results=results, ep_lengths=np.ones_like(results))
    for m in range(2):
        rows = "".join(f"-1.0,50,{(j + 1) * 50 / rate:.6f}\n" for j in range(20))
        (run / f"{m}.monitor.csv").write_text('#{"t_start": 0}\nr,l,t\n' + rows)


def test_the_curves_put_each_layer_on_env_steps_simulated_time_and_wall_time(tmp_path):
    _fake_run(tmp_path, "hierarchies", 1, 25, [-500.0, -300.0, -200.0], rate=100.0)
    _fake_run(tmp_path, "hierarchies", 2, 25, [-700.0, -500.0, -200.0], rate=100.0)
    _fake_run(tmp_path, "task_target", 1, 5, [-900.0, -800.0, -700.0], rate=50.0)
    found = curves.collect(tmp_path)
    runs = found["ghc_gym/KukaObstacle-v2"]
    assert sorted(runs) == ["hierarchies", "task_target"] and len(runs["hierarchies"]) == 2
    (h, _), t = runs["hierarchies"], runs["task_target"][0]
    assert h["decision_rate_hz"] == pytest.approx(10.0) and t["decision_rate_hz"] == pytest.approx(50.0)
    assert h["sim_s"] == pytest.approx([10.0, 20.0, 30.0])  # 100 steps of 0.1 s
    assert t["sim_s"] == pytest.approx([2.0, 4.0, 6.0])  # 100 steps of 0.02 s
    # Two envs, each ending 50 steps every 0.5 s: 100 steps in all take 0.5 s of wall time.
    assert h["wall_s"] == pytest.approx([0.5, 1.0, 1.5]) and h["wall_source"] == "monitor"
    assert t["returns"] == pytest.approx([-900.0, -800.0, -700.0])  # the mean of each evaluation
    path = tmp_path / "curves.png"
    curves.plot("ghc_gym/KukaObstacle-v2", runs, path)
    assert path.stat().st_size > 10_000

    # The steps to reach the priority layer's final return (-200, the mean of both seeds' last).
    assert study_table.final_return(runs, "hierarchies") == pytest.approx(-200.0)
    assert study_table.steps_to_reach(runs, "hierarchies", -200.0) == 300.0  # means -600, -400, -200
    assert study_table.steps_to_reach(runs, "hierarchies", -400.0) == 200.0
    assert study_table.steps_to_reach(runs, "task_target", -200.0) is None
    assert study_table.steps_to_reach(runs, "task_target", -850.0) == 200.0


def test_the_study_table_reads_layers_from_run_paths_and_reports_collision_seconds(tmp_path):
    spec_h = "sb3:agents/logs/action_spaces/study/hierarchies/ppo/ghc_gym-KukaObstacle-v2_*"
    spec_t = "sb3:agents/logs/action_spaces/study/task_target/ppo/ghc_gym-KukaObstacle-v2_*"
    assert study_table.layer_of(spec_h) == "hierarchies" and study_table.layer_of("fixed:2>1>3") is None
    committed = "sb3:agents/results/action_spaces/study/runs/joint_target/ppo/ghc_gym-KukaCrossing-v1_2"
    assert study_table.layer_of(committed) == "joint_target"
    assert study_table.layer_of("sb3:agents/logs/action_spaces/real_randomised/torque/ppo/x_*") == "torque"
    iqms = {"fixed:2>1>3": -9.0, "fixed:2>3>1": -9.0, "fixed:1>2>3": -12.0, "fixed:3>2>1": -20.0}
    # Equal returns count once: 2>1>3 stands for 2>3>1.
    assert study_table.best_distinct(iqms, "fixed:", 3) == ["fixed:2>1>3", "fixed:1>2>3", "fixed:3>2>1"]
    assert study_table.baseline_specs(iqms | {"scripted:near=0.2": -5.0}) == [
        "fixed:2>1>3",
        "scripted:near=0.2",
    ]
    assert study_table.label("sb3:agents/results/v2/runs/ppo/x_*").startswith("PPO, hierarchies")
    metrics = {
        "ended_early": 0.0, "velocity_violations": 3.0, "position_violations": 0.0,
        "saturated_ticks": 1.0, "energy": 2.0, "jerk": 5.0, "error_ee": 0.01, "collisions": 10.0,
    }  # fmt: skip
    setups = {
        spec_h: {"env_id": "ghc_gym/KukaObstacle-v2", "env_kwargs": {"control_substeps": 25}},
        spec_t: {"env_id": "ghc_gym/KukaObstacle-v2", "env_kwargs": {"control_substeps": 5}},
        "fixed:2>1>3": {"env_id": "ghc_gym/KukaObstacle-v2", "env_kwargs": {}},
    }
    table = {
        "env_id": "ghc_gym/KukaObstacle-v2",
        "seeds": [1000, 1001, 1002, 1003],
        "results": [{"policy": s, **metrics} for s in setups],
        "setups": setups,
        "episode_returns": {
            spec_h: [[-1.0, -2.0, -3.0, -4.0], [-2.0, -2.0, -2.0, -2.0]],
            spec_t: [[-5.0, -6.0, -7.0, -8.0], [-6.0, -6.0, -6.0, -6.0]],
            "fixed:2>1>3": [[-9.0, -9.0, -9.0, -9.0]],
        },
    }
    folder = tmp_path / "KukaObstacle-v2"
    folder.mkdir()
    (folder / "results.json").write_text(json.dumps(table))
    text = study_table.env_section(folder)
    rows = [line.split(" | ") for line in text.splitlines() if line.startswith("| PPO") or "fixed" in line]
    assert [r[0] for r in rows] == ["| PPO, hierarchies", "| PPO, task_target", "| `fixed:2>1>3`"]
    # 10 steps in collision: 1 s at 10 Hz, 0.2 s at 50 Hz.
    assert rows[0][8] == "1" and rows[1][8] == "0.2" and rows[2][8] == "1"
    assert rows[2][3] == "-"  # one deterministic row: no interval
    assert "P(PPO, hierarchies > PPO, task_target) per held-out episode: 1.00" in text
    # With curves: the steps to the best fixed order's IQM (-9) and as a multiple of the priority
    # layer's (hierarchies reach it at 200 steps, task targets at 300).
    curves = {
        "hierarchies": [{"steps": [100, 200, 300], "returns": [-20.0, -8.0, -2.0], "decision_rate_hz": 10.0}],
        "task_target": [
            {"steps": [100, 200, 300], "returns": [-30.0, -12.0, -9.0], "decision_rate_hz": 50.0}
        ],
    }
    lines = study_table.sample_efficiency(curves, [("best fixed", -9.0), ("rule", -2.0)])
    assert lines[-2].split(" | ")[3:] == ["-2", "200", "1.00", "300", "1.00 |"]
    assert lines[-1].split(" | ")[3:] == ["-9", "300", "1.50", "not in 300", "> 1.0 |"]


def test_extra_env_arguments_join_the_tuned_set_up_but_never_replace_it(tmp_path):
    best = {"params": {"rate": 10, "n_steps": 512, "batch_size": 64, "learning_rate": 3e-4, "ent_coef": 0.0}}
    (tmp_path / "hierarchies.json").write_text(
        json.dumps({"best": best | {"params": best["params"] | {"horizon": 2.0}}})
    )
    extra = {"preset": "real", "mass_mismatch": 0.3}
    cmd = runs.train_command(
        "ghc_gym/KukaObstacle-v2", "hierarchies", [0], None, tmp_path, extra, tmp_path / "r"
    )
    kwargs = json.loads(cmd[cmd.index("--env-kwargs") + 1])
    assert kwargs["preset"] == "real" and kwargs["mass_mismatch"] == 0.3 and kwargs["control_substeps"] == 25
    assert cmd[cmd.index("--log-folder") + 1] == str(tmp_path / "r" / "hierarchies")
    with pytest.raises(ValueError, match=r"control_substeps"):
        runs.train_command(
            "ghc_gym/KukaObstacle-v2", "hierarchies", [0], None, tmp_path, {"control_substeps": 5}
        )


def test_switch_pairs_count_every_switch_and_share_the_jerk_out_once():
    """Against the evaluation's own count: the same switches and jerk, each step counted once."""
    from ghc_gym.training.evaluate import run_episode
    from ghc_gym.training.policies import load_policies

    pairs = _load("switch_jerk")
    env_id = "ghc_gym/KukaObstacle-v2"

    class Record(gym.Wrapper):
        """Each step's jerk and switch flag, recorded apart from the script."""

        def __init__(self, env):
            super().__init__(env)
            self.steps = []

        def step(self, action):
            out = self.env.step(action)
            self.steps.append((out[4]["jerk"], out[4]["switched"]))
            return out

    for spec in ("scripted:near=0.2", "fixed:1>2>3"):
        env = Record(gym.make(env_id))
        policy = load_policies(spec, env)[0]
        result = pairs.switch_pairs(env, policy, [500])
        metrics, _ = run_episode(gym.make(env_id), policy, 500)
        assert result["switches_per_episode"] == metrics["switches"] > 0
        assert sum(p["per_episode"] for p in result["pairs"]) == metrics["switches"]
        assert result["jerk_per_episode"] == pytest.approx(metrics["jerk"], rel=1e-9)
        # A switch's steps: the switch and the next one unless it switches too.
        flags = [switched for _, switched in env.steps]
        counted = [f or (k > 0 and flags[k - 1]) for k, f in enumerate(flags)]
        expected = sum(j for (j, _), c in zip(env.steps, counted, strict=True) if c)
        assert sum(p["per_episode"] * p["jerk_per_switch"] for p in result["pairs"]) == pytest.approx(
            expected
        )
        share = expected / sum(j for j, _ in env.steps)
        assert 0 < share < 1 and result["switch_jerk_share"] == pytest.approx(share, rel=1e-9)
        assert result["switch_step_share"] == sum(counted) / len(counted)
    # A fixed order switches once, from the env's initial hierarchy to its own.
    (pair,) = result["pairs"]
    assert pair["to"] == "1>2>3" and pair["from"] != "1>2>3" and pair["per_episode"] == 1
    with pytest.raises(ValueError, match="env: switch pairs need the hierarchy layer"):
        pairs.switch_pairs(gym.make(env_id, action="priorities"), policy, [500])


def test_the_optuna_report_ranks_the_trials_and_converts_the_best_as_the_zoo_does(tmp_path, capsys):
    """A study sampled by the zoo's own PPO sampler, with known values: the report's best is the
    highest complete trial, its YAML entry the zoo's conversion, the pruned and failed counted."""
    import csv

    import optuna
    import yaml
    from rl_zoo3.hyperparams_opt import sample_ppo_params

    report = _load("optuna_report")
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    study = optuna.create_study(study_name="ghc_gym-KukaObstacle-v2", storage=storage, direction="maximize")
    values = [-900.0, -350.0, None, -420.0, "fail"]

    def objective(trial):
        sample_ppo_params(trial, 1, 2, {})
        value = values[trial.number]
        trial.report(-1000.0, 1)  # the zoo reports evaluation k at step k
        if value is None:
            raise optuna.TrialPruned()
        if value == "fail":
            raise RuntimeError("a broken trial")
        trial.report(value, 5)
        return value

    study.optimize(objective, n_trials=len(values), catch=(RuntimeError,))
    with pytest.raises(ValueError, match="no file"):
        report.load(tmp_path / "none.db")
    import numpy as np

    run = tmp_path / "shipped"
    run.mkdir()
    np.savez(run / "evaluations.npz", timesteps=[10000, 50000], results=[[-900.0, -800.0], [-400.0, -380.0]])
    args = [
        "--storage",
        str(tmp_path / "study.db"),
        "--out",
        str(tmp_path / "out"),
        "--shipped-run",
        str(run),
    ]
    assert report.main(args) == 0
    summary = (tmp_path / "out" / "summary.md").read_text()
    assert "5 (3 complete, 1 pruned, 1 failed, 0 running)" in summary
    assert "## Best trial: 1, value -350.0" in summary
    assert (
        "same protocol: -390.0 at their last evaluation (50000 steps; all: -850.0, -390.0); 1 of the 3"
        in summary
    )
    best_rows = summary.split("## The ten best complete trials")[1].splitlines()[4:]
    ranked = [line.split("|")[1].strip() for line in best_rows if line.startswith("| ")]
    assert ranked == ["1", "3", "0"]  # the ten best complete trials, best first
    ((env_id, entry),) = yaml.safe_load((tmp_path / "out" / "best.yml").read_text()).items()
    assert env_id == "ghc_gym/KukaObstacle-v2"
    assert entry["n_timesteps"] == 3e5 and entry["normalize"]["norm_obs"]  # the shipped entry's other keys
    best = study.trials[1]
    assert entry["gamma"] == pytest.approx(1 - best.params["one_minus_gamma"])
    assert entry["n_steps"] == 2 ** best.params["n_steps_pow"] == best.user_attrs["n_steps"]
    assert entry["policy_kwargs"].startswith("dict(net_arch={'pi': [")
    assert entry["policy_kwargs"].endswith(
        f"activation_fn=nn.{'Tanh' if best.params['activation_fn'] == 'tanh' else 'ReLU'})"
    )
    with (tmp_path / "out" / "trials.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["state"] for r in rows] == ["complete", "complete", "pruned", "complete", "fail"]
    assert [r["evaluations"] for r in rows] == ["5", "5", "1", "5", "1"]
    empty = optuna.create_study(study_name="empty", storage=storage)
    with pytest.raises(ValueError, match="no trial has completed"):
        report.report(empty)
    with pytest.raises(ValueError, match="name one with --study-name"):
        report.load(tmp_path / "study.db")


def _evaluation(folder: Path, env_id: str, rows: dict[str, tuple[list[list[float]], float]]) -> None:
    """An evaluation of ``env_id`` in ``folder``: per policy its returns (seeds x episodes) and jerk."""
    folder.mkdir(parents=True)
    results = [
        {"policy": spec, "return": float(np.mean(returns)), "jerk": jerk, "setup": ""}
        for spec, (returns, jerk) in rows.items()
    ]
    table = {
        "env_id": env_id,
        "env_kwargs": {},
        "seeds": list(range(1000, 1010)),
        "results": results,
        "episode_returns": {spec: returns for spec, (returns, _) in rows.items()},
    }
    (folder / "results.json").write_text(json.dumps(table))


def test_the_targets_table_says_which_target_each_learned_policy_meets(tmp_path):
    table = _load("results_table")
    rng = np.random.default_rng(0)

    def episodes(level: float, seeds: int = 1) -> list[list[float]]:
        return (level + 0.1 * rng.standard_normal((seeds, 10))).tolist()

    # a heuristic rule (obstacle): beating it is the target, and then the jerk limit applies
    _evaluation(
        tmp_path / "KukaObstacle-v2",
        "ghc_gym/KukaObstacle-v2",
        {
            "fixed:1>2>3": (episodes(-100), 5.0),
            "scripted:near=0.2": (episodes(-50), 10.0),
            "sb3:smooth": (episodes(-40, 2), 14.0),  # beats the rule at 1.4x its jerk
            "sb3:chatters": (episodes(-40, 2), 20.0),  # beats it at 2x
            "sb3:one_seed": (episodes(-40), 10.0),  # no interval: beats nothing
        },
    )
    # a rule optimal by construction (switch): within 5 % of it is the target
    _evaluation(
        tmp_path / "KukaPrioritySwitch-v2",
        "ghc_gym/KukaPrioritySwitch-v2",
        {
            "fixed:1>2>3": (episodes(-100), 5.0),
            "scripted": (episodes(-50), 10.0),
            "sb3:close": (episodes(-51, 2), 30.0),  # 2 % below the rule; its jerk is no target
            "sb3:far": (episodes(-60, 2), 10.0),  # 20 % below
        },
    )
    for name in ("KukaObstacle-v2", "KukaPrioritySwitch-v2"):
        env_id = f"ghc_gym/{name}"
        _evaluation(tmp_path / "grid" / name / "held_out", env_id, {"alpha:0,0,0": (episodes(-90), 5.0)})
    rows = {}
    for name in ("KukaObstacle-v2", "KukaPrioritySwitch-v2"):
        for line in table.target_rows(table.env_rows(tmp_path / name / "results.json")):
            cells = [c.strip() for c in line.strip("|").split("|")]
            rows[cells[1].strip("`")] = cells
    verdicts = {spec: cells[-1] for spec, cells in rows.items()}
    assert verdicts == {
        "sb3:smooth": "yes",
        "sb3:chatters": "no",
        "sb3:one_seed": "no",
        "sb3:close": "yes",
        "sb3:far": "no",
    }
    assert rows["sb3:smooth"][3:7] == ["beats (+60%)", "beats (+20%)", "beats (+56%)", "1.40x (met)"]
    assert rows["sb3:chatters"][6] == "2.00x (not met)"
    assert rows["sb3:one_seed"][3].startswith("no interval")
    assert rows["sb3:close"][4] == "within 5 % (-2%)"
    assert rows["sb3:close"][6].startswith("3.00x (not a target")
    assert rows["sb3:far"][4] == "not within 5 % (-20%)"
    # the whole file: the targets first, then one section per env
    out = tmp_path / "tables.md"
    assert table.main(["--results", str(tmp_path), "--out", str(out)]) == 0
    text = out.read_text()
    assert text.index("## Targets") < text.index("## `ghc_gym/KukaObstacle-v2`")
