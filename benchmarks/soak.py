"""Soak: many control ticks across resets in one process, and determinism across copies.

* Soak: every registered env in turn, random actions (seeded), episodes of ``--episode-steps``
  env steps, until ``--ticks`` control ticks have run in one process. Reported: the resident
  memory (``/proc/self/statm``) and the time per env step in the first and the last tenth of the
  run, the number of resets, of failed-QP ticks and of episodes ended early.
* Determinism: for every env, a seeded rollout of ``--det-steps`` steps from a fresh env is
  compared bit for bit with the same rollout (a) in a second fresh env, (b) in a pickled copy,
  (c) continued after ``get_state`` / ``set_state`` in another env, and (d) in a spawned
  subprocess.

    python benchmarks/soak.py [--ticks 200000] [--out FILE]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import multiprocessing as mp
import pickle
import resource
import time
from pathlib import Path

import numpy as np

from ghc_gym.machine import machine_info

PACKAGES = ("numpy", "gymnasium", "mujoco", "pin", "qpsolvers", "piqp")


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def soak(total_ticks: int, episode_steps: int, seed: int) -> dict:
    import gymnasium as gym

    import ghc_gym  # noqa: F401
    from ghc_gym.envs.registration import ENV_SPECS

    envs = [gym.make(env_id) for env_id in ENV_SPECS]
    for k, env in enumerate(envs):
        env.action_space.seed(seed + k)
    ticks = steps = resets = fallback = ended = 0
    samples: list[tuple[int, float, float]] = []  # (ticks so far, seconds per step, rss [MB])
    episode = 0
    while ticks < total_ticks:
        env = envs[episode % len(envs)]
        env.reset(seed=seed + episode)
        resets += 1
        substeps = env.unwrapped.control_substeps
        for _ in range(episode_steps):
            t0 = time.perf_counter()
            _, _, terminated, truncated, info = env.step(env.action_space.sample())
            samples.append((ticks, time.perf_counter() - t0, _rss_mb()))
            ticks += substeps
            steps += 1
            fallback += int(info["fallback_ticks"])
            if terminated or truncated:
                ended += 1
                break
            if ticks >= total_ticks:
                break
        episode += 1
    for env in envs:
        env.close()
    tenth = max(1, len(samples) // 10)
    first, last = samples[:tenth], samples[-tenth:]
    return {
        "ticks": ticks,
        "env_steps": steps,
        "resets": resets,
        "fallback_ticks": fallback,
        "episodes_ended_early": ended,
        "rss_first_tenth_mb": float(np.median([s[2] for s in first])),
        "rss_last_tenth_mb": float(np.median([s[2] for s in last])),
        "rss_growth_mb": float(np.median([s[2] for s in last]) - np.median([s[2] for s in first])),
        "step_ms_first_tenth": 1e3 * float(np.median([s[1] for s in first])),
        "step_ms_last_tenth": 1e3 * float(np.median([s[1] for s in last])),
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }


def rollout(env, steps: int, seed: int) -> list[tuple[bytes, float]]:
    """``(observation bytes, reward)`` of ``steps`` seeded random steps."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        action = rng.uniform(-1.0, 1.0, env.action_space.shape)
        obs, reward, terminated, truncated, _ = env.step(action)
        out.append((obs.tobytes(), float(reward)))
        if terminated or truncated:
            break
    return out


def _subprocess_rollout(conn, env_id: str, steps: int, seed: int) -> None:
    import gymnasium as gym

    import ghc_gym  # noqa: F401

    env = gym.make(env_id).unwrapped
    env.reset(seed=seed)
    conn.send(rollout(env, steps, seed))
    conn.close()


def determinism(env_id: str, steps: int, seed: int) -> dict:
    import gymnasium as gym

    env = gym.make(env_id).unwrapped
    env.reset(seed=seed)
    reference = rollout(env, steps, seed)
    results = {}
    other = gym.make(env_id).unwrapped
    other.reset(seed=seed)
    results["fresh_env"] = rollout(other, steps, seed) == reference
    clone = pickle.loads(pickle.dumps(gym.make(env_id).unwrapped))
    clone.reset(seed=seed)
    results["pickled_copy"] = rollout(clone, steps, seed) == reference
    # get_state / set_state: continue the second half of the rollout in another env.
    half = steps // 2
    a = gym.make(env_id).unwrapped
    a.reset(seed=seed)
    rng = np.random.default_rng(seed)
    actions = [rng.uniform(-1.0, 1.0, a.action_space.shape) for _ in range(steps)]
    for action in actions[:half]:
        a.step(action)
    state = a.get_state()
    b = gym.make(env_id).unwrapped
    b.reset(seed=seed + 1)
    b.set_state(pickle.loads(pickle.dumps(state)))
    tail_a = [a.step(x)[0].tobytes() for x in actions[half:]]
    tail_b = [b.step(x)[0].tobytes() for x in actions[half:]]
    results["get_state_set_state"] = tail_a == tail_b
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_subprocess_rollout, args=(child, env_id, steps, seed))
    proc.start()
    child.close()
    results["spawned_subprocess"] = parent.recv() == reference
    proc.join()
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ticks", type=int, default=200_000, help="control ticks of the soak")
    parser.add_argument("--episode-steps", type=int, default=250, help="env steps per episode")
    parser.add_argument("--det-steps", type=int, default=100, help="env steps per determinism rollout")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "soak.json")
    args = parser.parse_args()
    from ghc_gym.envs.registration import ENV_SPECS

    start = time.perf_counter()
    result = soak(args.ticks, args.episode_steps, args.seed)
    print(
        f"soak: {result['ticks']} control ticks, {result['env_steps']} env steps, {result['resets']} resets, "
        f"{result['fallback_ticks']} failed-QP ticks, {result['episodes_ended_early']} episodes ended early"
    )
    print(
        f"  resident memory: {result['rss_first_tenth_mb']:.1f} MB (first tenth) -> "
        f"{result['rss_last_tenth_mb']:.1f} MB (last tenth), growth {result['rss_growth_mb']:+.1f} MB"
    )
    print(
        f"  time per env step: {result['step_ms_first_tenth']:.3f} ms (first tenth) -> "
        f"{result['step_ms_last_tenth']:.3f} ms (last tenth)"
    )
    det = {env_id: determinism(env_id, args.det_steps, args.seed) for env_id in ENV_SPECS}
    print("determinism (bit-identical observations and rewards):")
    for env_id, checks in det.items():
        print(f"  {env_id:30} " + ", ".join(f"{k}: {'yes' if v else 'NO'}" for k, v in checks.items()))
    wall = time.perf_counter() - start
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(
        json.dumps(
            {
                "benchmark": "soak",
                "settings": vars(args) | {"out": str(args.out.name)},
                "soak": result,
                "determinism": det,
                "machine": machine_info(PACKAGES),
                "wall_time_s": wall,
            },
            indent=2,
        )
    )
    print(f"\nwrote {args.out} ({wall:.0f} s)")
    if not all(all(c.values()) for c in det.values()):
        raise SystemExit("a determinism check failed")


if __name__ == "__main__":
    main()
