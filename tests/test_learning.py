"""Learning works: a small PPO budget through ``ghc-gym train`` beats random and the worst fixed order.

Set-up (chosen so that the signal of a choice is immediate and the test runs in about two
minutes): ``KukaPrioritySwitch-v1`` with random targets and a random strict order per 3 s phase
(``phase_hierarchies="random"``), so the best hierarchy changes between phases and episodes and
only the observation's reward weights tell it; 250 Hz control, one decision every 0.2 s (5 Hz),
episodes of 30 decisions (two phases); PPO over the six strict orders (``HierarchyActions``),
8,192 steps, seed 0. At 5 Hz a decision moves the arm enough to change the next rewards, so its
advantage stands out of the noise of the targets; at 50 Hz the same budget does not learn.

The margin: on the 20 held-out seeds (the same for every policy), the learned policy must beat
the random policy and the worst fixed order, paired per seed, by at least a quarter of the gap
between the worst and the best fixed order, and by three standard errors of the paired
difference. A learner that stays random, collapses onto a poor order or reads the observation
wrongly fails one of the two; one that learned nothing but picked the best constant order may
pass, which is why the second test also checks that the learned policy uses more than one
hierarchy. Figures on the development machine: PPO -97.6, random -148.1, the fixed orders -83.2
(``1>2>3``) to -148.2 (``3>1>2``): a paired gain of ~50 against a required ~16. At this budget
the learned policy is still below the best fixed orders; the results table's 300k-step runs are
far above them.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
yaml = pytest.importorskip("yaml")

from ghc_gym.training.evaluate import evaluate  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ENV = "ghc_gym/KukaPrioritySwitch-v1"
ORDERS = ["1>2>3", "1>3>2", "2>1>3", "2>3>1", "3>1>2", "3>2>1"]
ENV_KWARGS = {
    "timestep": 0.004,
    "control_substeps": 50,
    "phase_hierarchies": "random",
    "phase_duration": 3.0,
}
STEPS = 30
BUDGET = 8192
HYPERPARAMS = {
    ENV: {
        "n_envs": 1,
        "n_timesteps": BUDGET,
        "policy": "MlpPolicy",
        "normalize": {"norm_obs": True, "norm_reward": True},
        "env_wrapper": [{"ghc_gym.envs.HierarchyActions": {"hierarchies": ORDERS, "transition_time": 0.1}}],
        "n_steps": 256,
        "batch_size": 64,
        "n_epochs": 10,
        "learning_rate": 1e-3,
        "gamma": 0.8,
        "ent_coef": 0.01,
    }
}


@pytest.fixture(scope="module")
def evaluation(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("learning")
    conf = tmp / "ppo.yml"
    conf.write_text(yaml.safe_dump(HYPERPARAMS))
    cmd = [
        sys.executable, str(ROOT / "agents" / "train.py"), "--algo", "ppo", "--env", ENV,
        "--env-kwargs", json.dumps(ENV_KWARGS), "--conf-file", str(conf), "--seed", "0",
        "--max-episode-steps", str(STEPS), "--eval-freq", "0", "--log-folder", str(tmp / "logs"),
        "--no-progress", "-v", "0",
    ]  # fmt: skip
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    subprocess.run(cmd, check=True, cwd=ROOT, env=env, capture_output=True, timeout=600)
    (run,) = (tmp / "logs" / "ppo").glob("ghc_gym-KukaPrioritySwitch-v1_*")  # the zoo's layout
    specs = [f"sb3:{run}", "random", *(f"fixed:{o}" for o in ORDERS)]
    out = tmp / "eval"
    rows = evaluate(
        specs, ENV, ENV_KWARGS, episodes=20, seed=1000, max_episode_steps=STEPS, out=out, verbose=False
    )
    meta = json.loads((out / "results.json").read_text())
    returns = {spec: np.array(meta["episode_returns"][spec][0]) for spec in specs}
    return specs, rows, returns, run


def test_ppo_beats_random_and_the_worst_fixed_order(evaluation):
    specs, rows, returns, _ = evaluation
    learned = returns[specs[0]]
    fixed = {o: returns[f"fixed:{o}"] for o in ORDERS}
    means = {o: r.mean() for o, r in fixed.items()}
    worst, best = min(means, key=means.get), max(means, key=means.get)
    margin = 0.25 * (means[best] - means[worst])
    assert margin > 0
    print(f"PPO {learned.mean():.1f}, random {returns['random'].mean():.1f}, fixed {means}")
    for name, other in (("random", returns["random"]), (f"fixed:{worst}", fixed[worst])):
        diff = learned - other
        sem = diff.std(ddof=1) / np.sqrt(diff.size)
        assert diff.mean() > max(margin, 3 * sem), (
            f"PPO {learned.mean():.1f} vs {name} {other.mean():.1f}: paired gain {diff.mean():.1f}, "
            f"needed > {max(margin, 3 * sem):.1f} (quarter gap {margin:.1f}, 3 sem {3 * sem:.1f})"
        )


def test_learned_policy_depends_on_the_phase(evaluation):
    """The learned policy changes its hierarchy with the observation (it is not one constant order)."""
    import gymnasium as gym

    from ghc_gym.training.policies import load_policies

    _, _, _, run = evaluation
    env = gym.make(ENV, max_episode_steps=STEPS, **ENV_KWARGS)
    (policy,) = load_policies(f"sb3:{run}", env)
    wrapped = policy.wrap_env(env)
    chosen = set()
    for seed in range(1000, 1010):
        obs, _ = wrapped.reset(seed=seed)
        done = False
        while not done:
            action, _ = policy.predict(obs, deterministic=True)
            chosen.add(int(np.asarray(action).item()))
            obs, _, terminated, truncated, _ = wrapped.step(action)
            done = terminated or truncated
    assert len(chosen) >= 2, f"the learned policy always picks {[ORDERS[k] for k in chosen]}"
