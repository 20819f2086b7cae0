r"""Tune PPO in one action layer of a ``-v2`` env with Optuna: the same effort for every layer.

Each trial trains PPO (stable-baselines3, the shipped ``ppo.yml`` entry of the id as the base)
for ``--steps`` env steps with sampled settings, and is scored on the selection seeds (500, 501,
502 by default; never the held-out 1000+ seeds of the tables) with the deterministic policy. The
sampled settings:

- the decision rate, 10, 50 or 250 Hz on the ``-v2`` ids' 250 Hz control (``control_substeps``
  25, 5 or 1; the episode keeps its duration in seconds, so ``max_episode_steps`` scales; the
  eq. 15 transition spans one decision period, as on the registered ids, or is 0 at 250 Hz, where
  a decision has one tick);
- PPO's learning rate, entropy coefficient, rollout length and minibatch size, and its horizon
  in seconds (``gamma = 1 - period / horizon``, so that a horizon means the same at every rate);
- per layer: the joint PD's natural frequency and the target's speed (``joint_target``); the
  offset bound and the fixed hierarchy (``task_target``); the Gaussian policy's initial log
  standard deviation (every continuous layer); nothing more for ``hierarchies``.

The score is comparable across rates: the ``-v2`` ids' rewards are per 0.1 s of simulated time
(``reward_period``), so a return keeps its units at every decision rate. A trial reports
it at 4 points and the median pruner stops one below the median of the earlier trials from the
second point on. The study lives in an SQLite file under ``--log-folder`` and resumes: running
the command again adds the trials still missing. ``--out`` gets the trials as JSON and Markdown.

Usage::

    python agents/tune_layer.py --env ghc_gym/KukaObstacle-v2 --layer torque --trials 12 \\
        --steps 100000 --log-folder agents/logs/action_spaces/optuna \\
        --out agents/results/action_spaces/tuning
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import optuna
from optuna.trial import TrialState
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

import ghc_gym  # noqa: F401  (registers the ids)
from ghc_gym.machine import limit_threads
from ghc_gym.training.config import default_conf_file, load_hyperparams

#: The ``-v2`` ids' control tick [s] (250 Hz).
CONTROL_PERIOD = 0.004
#: Decision rates [Hz] a trial may choose, with their control ticks per decision.
RATES = {10: 25, 50: 5, 250: 1}
#: The registered ``-v2`` decision period [s]: episodes keep their duration in its steps.
UNIT_PERIOD = 0.1
#: Layers the study compares.
LAYERS = ("hierarchies", "torque", "joint_target", "task_target")
#: Fixed hierarchies the task-target layer may run on KukaObstacle-v2 (1 obstacle, 2 ee, 3 posture).
TASK_TARGET_HIERARCHIES = ("2>1>3", "1>2>3", "2>3>1")


def sample(trial: optuna.Trial, layer: str) -> dict[str, Any]:
    """The trial's settings: ``rate``, PPO's and the layer's."""
    s: dict[str, Any] = {
        "rate": trial.suggest_categorical("rate", list(RATES)),
        "learning_rate": trial.suggest_float("learning_rate", 5e-5, 1e-3, log=True),
        "ent_coef": trial.suggest_float("ent_coef", 1e-4, 3e-2, log=True),
        "n_steps": trial.suggest_categorical("n_steps", [256, 512, 1024, 2048]),
        "batch_size": trial.suggest_categorical("batch_size", [64, 128, 256]),
        "horizon": trial.suggest_categorical("horizon", [0.5, 1.0, 2.0, 4.0]),
    }
    if layer != "hierarchies":  # a Gaussian policy: its initial spread
        s["log_std_init"] = trial.suggest_categorical("log_std_init", [-2.0, -1.0, 0.0])
    if layer == "joint_target":
        s["frequency"] = trial.suggest_float("frequency", 3.0, 40.0, log=True)
        s["max_speed"] = trial.suggest_float("max_speed", 0.25, 2.0, log=True)
    elif layer == "task_target":
        s["max_offset"] = trial.suggest_float("max_offset", 0.05, 0.3, log=True)
        s["hierarchy"] = trial.suggest_categorical("hierarchy", list(TASK_TARGET_HIERARCHIES))
    return s


def decision_period(s: dict[str, Any]) -> float:
    """The decision period [s] of the settings ``s`` (on the 4 ms control tick)."""
    return CONTROL_PERIOD * RATES[int(s["rate"])]


def setup(env_id: str, layer: str, s: dict[str, Any]) -> tuple[dict[str, Any], int]:
    """``(env_kwargs, max_episode_steps)`` of the settings ``s``."""
    substeps = RATES[int(s["rate"])]
    period = decision_period(s)
    # The eq. 15 transition spans the decision period; with one tick per decision there is none.
    transition = period if substeps > 1 else 0.0
    kwargs: dict[str, Any] = {"action": layer, "control_substeps": substeps, "transition_time": transition}
    options = {k: s[k] for k in ("frequency", "max_speed", "max_offset", "hierarchy") if k in s}
    if options:
        kwargs["action_options"] = options
    registered = gym.spec(env_id).max_episode_steps
    return kwargs, round(registered * UNIT_PERIOD / period)


def ppo_arguments(env_id: str, s: dict[str, Any]) -> dict[str, Any]:
    """PPO's keyword arguments: the shipped entry with the trial's values."""
    h = load_hyperparams(default_conf_file("ppo"), env_id)
    period = decision_period(s)
    return {
        "policy": h["policy"],
        "n_steps": int(s["n_steps"]),
        "batch_size": int(s["batch_size"]),
        "n_epochs": h["n_epochs"],
        "gamma": 1.0 - period / float(s["horizon"]),
        "gae_lambda": h["gae_lambda"],
        "learning_rate": float(s["learning_rate"]),
        "clip_range": h["clip_range"],
        "ent_coef": float(s["ent_coef"]),
        "max_grad_norm": h["max_grad_norm"],
        "policy_kwargs": {
            **(h.get("policy_kwargs") or {}),
            **({"log_std_init": s["log_std_init"]} if "log_std_init" in s else {}),
        },
    }


def score(model: PPO, norm: VecNormalize, env: gym.Env, seeds: list[int]) -> float:
    """Mean over ``seeds`` of the deterministic policy's return."""
    total = 0.0
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        done, ret = False, 0.0
        while not done:
            action, _ = model.predict(norm.normalize_obs(obs[None]), deterministic=True)
            obs, reward, terminated, truncated, _ = env.step(action[0])
            ret += float(reward)
            done = terminated or truncated
        total += ret
    return total / len(seeds)


class _Report(BaseCallback):
    """Scores the policy every ``every`` env steps, reports to the trial and prunes."""

    def __init__(self, trial, norm, env, seeds, every) -> None:
        super().__init__()
        self.trial, self.norm, self.env = trial, norm, env
        self.seeds, self.every = seeds, every
        self.next, self.point, self.values = every, 0, []

    def _on_step(self) -> bool:
        if self.num_timesteps < self.next:
            return True
        self.next += self.every
        value = score(self.model, self.norm, self.env, self.seeds)
        self.values.append((self.num_timesteps, value))
        self.trial.report(value, self.point)
        self.point += 1
        return not self.trial.should_prune()


def objective(trial: optuna.Trial, args: argparse.Namespace) -> float:
    """Train one trial and return its last score (the pruner stops a poor one early)."""
    s = sample(trial, args.layer)
    kwargs, steps = setup(args.env, args.layer, s)
    trial.set_user_attr("env_kwargs", kwargs)
    trial.set_user_attr("max_episode_steps", steps)
    h = load_hyperparams(default_conf_file("ppo"), args.env)
    n_envs = int(h.get("n_envs", 1))
    venv = DummyVecEnv([lambda: gym.make(args.env, max_episode_steps=steps, **kwargs) for _ in range(n_envs)])
    venv.seed(args.train_seed)
    ppo = ppo_arguments(args.env, s)
    norm = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=ppo["gamma"])
    model = PPO(env=norm, seed=args.train_seed, device="cpu", verbose=0, **ppo)
    scorer = gym.make(args.env, max_episode_steps=steps, **kwargs)
    report = _Report(trial, norm, scorer, args.selection_seeds, args.steps // args.points)
    start = time.perf_counter()
    model.learn(total_timesteps=args.steps, callback=report)
    trial.set_user_attr("wall_time", time.perf_counter() - start)
    trial.set_user_attr("curve", report.values)
    if report.point < args.points:  # stopped by the pruner
        raise optuna.TrialPruned()
    return report.values[-1][1]


def write_summary(study: optuna.Study, args: argparse.Namespace, path: Path) -> None:
    """The trials as JSON and a Markdown table, best first."""
    rows = []
    for t in study.trials:
        last = t.value if t.value is not None else (t.user_attrs.get("curve") or [[0, math.nan]])[-1][1]
        rows.append(
            {
                "number": t.number,
                "state": t.state.name.lower(),
                "score": last,
                "params": t.params,
                "env_kwargs": t.user_attrs.get("env_kwargs"),
                "max_episode_steps": t.user_attrs.get("max_episode_steps"),
                "wall_time": t.user_attrs.get("wall_time"),
                "curve": t.user_attrs.get("curve"),
            }
        )
    complete = [r for r in rows if r["state"] == "complete"]
    best = max(complete, key=lambda r: r["score"]) if complete else None
    path.parent.mkdir(parents=True, exist_ok=True)
    info = {
        "env": args.env,
        "layer": args.layer,
        "steps": args.steps,
        "selection_seeds": args.selection_seeds,
    }
    path.with_suffix(".json").write_text(json.dumps({**info, "best": best, "trials": rows}, indent=1))
    keys = sorted({k for r in rows for k in r["params"]})
    lines = [
        f"# PPO tuning, action layer `{args.layer}` on {args.env}",
        "",
        f"{len(rows)} trials of {args.steps} env steps, scored on seeds {args.selection_seeds} "
        "(return, rewards per 0.1 s; higher is better); pruned trials show their last score.",
        "",
        "| trial | state | score | " + " | ".join(keys) + " | wall time [s] |",
        "|" + "---|" * (len(keys) + 4),
    ]
    for r in sorted(rows, key=lambda r: (r["state"] != "complete", -np.nan_to_num(r["score"], nan=-1e18))):
        cells = [
            f"{r['params'].get(k):.3g}"
            if isinstance(r["params"].get(k), float)
            else str(r["params"].get(k, ""))
            for k in keys
        ]
        wall = "" if r["wall_time"] is None else f"{r['wall_time']:.0f}"
        lines.append(
            f"| {r['number']} | {r['state']} | {r['score']:.1f} | " + " | ".join(cells) + f" | {wall} |"
        )
    path.with_suffix(".md").write_text("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    """Run (or resume) one layer's study and write its summary."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="ghc_gym/KukaObstacle-v2", help="a -v2 env id")
    parser.add_argument("--layer", required=True, choices=LAYERS, help="the action layer")
    parser.add_argument("--trials", type=int, default=12, help="trials of the study in all (it resumes)")
    parser.add_argument("--steps", type=int, default=100_000, help="env steps per trial")
    parser.add_argument("--points", type=int, default=4, help="scores per trial (pruning points)")
    parser.add_argument("--selection-seeds", type=int, nargs="+", default=[500, 501, 502])
    parser.add_argument("--train-seed", type=int, default=0)
    parser.add_argument("--sampler-seed", type=int, default=0)
    parser.add_argument("--log-folder", type=Path, default=Path("agents/logs/action_spaces/optuna"))
    parser.add_argument("--out", type=Path, default=Path("agents/results/action_spaces/tuning"))
    args = parser.parse_args(argv)
    if args.trials < 1 or args.steps < args.points or args.points < 1:
        parser.error("--trials and --points must be >= 1 and --steps >= --points")
    limit_threads()
    args.log_folder.mkdir(parents=True, exist_ok=True)
    name = f"{args.env.replace('/', '-')}_{args.layer}"
    # A trial cut by the end of a session goes stale (no heartbeat) and is run again.
    storage = optuna.storages.RDBStorage(
        f"sqlite:///{args.log_folder / name}.db",
        heartbeat_interval=60,
        grace_period=180,
        heartbeat_stale_trial_callback=optuna.storages.RetryHeartbeatStaleTrialCallback(max_retry=1),
    )
    study = optuna.create_study(
        study_name=name,
        storage=storage,
        load_if_exists=True,
        direction="maximize",
        sampler=optuna.samplers.TPESampler(seed=args.sampler_seed, n_startup_trials=5),
        pruner=optuna.pruners.MedianPruner(n_startup_trials=3, n_warmup_steps=1),
    )
    optuna.storages.fail_stale_trials(study)
    done = [t for t in study.trials if t.state in (TrialState.COMPLETE, TrialState.PRUNED)]
    out = args.out / args.env.replace("/", "-") / args.layer
    for _ in range(args.trials - len(done)):
        study.optimize(lambda trial: objective(trial, args), n_trials=1)
        write_summary(study, args, out)
    write_summary(study, args, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
