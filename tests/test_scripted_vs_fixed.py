"""A scripted schedule beats every fixed strict order (so learning has something to learn).

Cost control: 10 seeded episodes for each of 7 policies in two envs is ~10^6 control ticks at
the default rates, so these runs use the ``real`` preset, 250 Hz control (``timestep=0.004``,
``control_substeps=5``: the policy still acts at 50 Hz), shorter phases (6 s) and two processes.
The controller, tasks and rewards are the registered ones.
"""

import itertools
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

FIXED_ORDERS = [">".join(map(str, p)) for p in itertools.permutations([1, 2, 3])]
SEEDS = range(10)
FAST = dict(preset="real", timestep=0.004, control_substeps=5)


def priority_switch_episode(args):
    import gymnasium as gym

    import ghc_gym  # noqa: F401
    from ghc_gym.schedules import Schedule, SchedulePolicy

    hierarchy, seed = args
    phase = 6.0
    env = gym.make(
        "ghc_gym/KukaPrioritySwitch-v1",
        phase_duration=phase,
        transition_time=0.005,
        max_episode_steps=int(round(5 * phase / 0.02)),
        **FAST,
    )
    schedule = (
        Schedule.paper(phase, 0.005) if hierarchy == "scripted" else Schedule([(0.0, hierarchy)], 3, 0.005)
    )
    policy = SchedulePolicy(schedule, env)
    obs, _ = env.reset(seed=seed)
    total = 0.0
    while True:
        action, _ = policy.predict(obs)
        obs, reward, terminated, truncated, _ = env.step(action)
        total += reward
        if terminated or truncated:
            return hierarchy, total


def obstacle_episode(args):
    import gymnasium as gym

    import ghc_gym  # noqa: F401

    hierarchy, seed = args
    env = gym.make("ghc_gym/KukaObstacle-v1", max_episode_steps=300, **FAST)
    base = env.unwrapped
    obs, _ = env.reset(seed=seed)
    total = 0.0
    while True:
        h = base.scripted_hierarchy() if hierarchy == "scripted" else hierarchy
        obs, reward, terminated, truncated, _ = env.step(base.encode_action(h))
        total += reward
        if terminated or truncated:
            return hierarchy, total


@pytest.mark.parametrize(
    "episode", [priority_switch_episode, obstacle_episode], ids=["priority_switch", "obstacle"]
)
def test_scripted_schedule_beats_every_fixed_strict_order(episode, record_property):
    jobs = [(h, s) for h in ["scripted", *FIXED_ORDERS] for s in SEEDS]
    with ProcessPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(episode, jobs))
    means = {h: float(np.mean([r for name, r in results if name == h])) for h in ["scripted", *FIXED_ORDERS]}
    record_property("mean_returns", means)
    print(episode.__name__, {k: round(v, 1) for k, v in means.items()})
    best_fixed = max(means[h] for h in FIXED_ORDERS)
    assert means["scripted"] > best_fixed, means
