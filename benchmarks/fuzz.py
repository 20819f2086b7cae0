"""The action and state fuzz of ``ghc_gym.experiments.fuzzing`` at a larger count, counts written out.

The episode and its checks are those of ``tests/test_fuzz.py``.

Random draws of (env, action mode, parametrisation, preset, start state, action pattern), each
an episode of 25 control ticks checked as in the test (finite observation and reward, torques
within bounds, and the limits held with zero slack whenever the LP oracle says braking was
possible with a margin). Prints and writes how many steps had braking possible, barely possible
(a margin below ``BRAKING_MARGIN``, not checked) or impossible, and how
many episodes ended early and why.

    python benchmarks/fuzz.py [--episodes 400] [--out FILE]   (from the repository root)
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import time
from pathlib import Path

import numpy as np

from ghc_gym.experiments.fuzzing import ENV_IDS, Counts, fuzz_episode
from ghc_gym.machine import machine_info


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=400)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "fuzz.json")
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    start = time.perf_counter()
    failures = []
    for _ in range(args.episodes):
        draw = dict(
            env_id=str(rng.choice(ENV_IDS)),
            action_mode=str(rng.choice(["alpha", "alpha_rate"])),
            parametrization=str(rng.choice(["pairwise", "full"])),
            preset=str(rng.choice(["paper", "real"])),
            kind=str(rng.choice(["stretched", "at_limits", "random"])),
            v_scale=float(rng.choice([0.0, 0.9, 1.0, 1.3, 3.0])),
            pattern=str(rng.choice(["extreme", "alternating", "random"])),
            seed=int(rng.integers(2**31 - 1)),
        )
        try:
            fuzz_episode(**draw)
        except AssertionError as exc:  # reported, not hidden
            failures.append({**draw, "error": str(exc)[:300]})
    wall = time.perf_counter() - start
    counts = {
        "episodes": Counts.examples,
        "steps": Counts.steps,
        "steps_with_braking_possible": Counts.braking_possible,
        "steps_with_braking_barely_possible": Counts.braking_barely,
        "steps_with_braking_impossible": Counts.braking_impossible,
        "episodes_ended_early": Counts.ended,
        "failures": len(failures),
    }
    for key, value in counts.items():
        print(f"{key:32} {value}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(
        json.dumps(
            {
                "benchmark": "fuzz",
                "settings": {"episodes": args.episodes, "seed": args.seed, "ticks_per_episode": 25},
                "counts": counts,
                "failures": failures,
                "machine": machine_info(("numpy", "mujoco", "pin", "gymnasium")),
                "wall_time_s": wall,
            },
            indent=2,
        )
    )
    print(f"\nwrote {args.out} ({wall:.0f} s)")
    if failures:
        raise SystemExit(f"{len(failures)} fuzzed episodes failed")


if __name__ == "__main__":
    main()
