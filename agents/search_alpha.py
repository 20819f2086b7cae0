"""Grid search for the best constant non-strict priority of an env, on selection seeds.

Every pairwise value ``alpha_ij`` (``i < j``: 3 for three tasks, 6 for four) runs over ``--grid``
(default 0, 0.25, 0.5, 0.75, 1: 125 priority matrices for three tasks, the strict orders and their
blends among them; ``--grid 0,0.5,1`` gives 729 for four). Each is played on
``--episodes`` episodes from ``--seed`` (default 500: seeds that the held-out evaluation, 1000 on,
never uses). The table of all of them is written under ``--out`` by ``ghc-gym evaluate``; the best
spec is printed last, for the held-out table.

Example::

    python agents/search_alpha.py --env ghc_gym/KukaObstacle-v1 --out alpha_search
    python agents/search_alpha.py --env ghc_gym/KukaCrossing-v1 --env-kwargs "{action: priorities}" \
        --grid 0,0.5,1 --episodes 5 --out alpha_crossing
"""

import argparse
import itertools
import json
import sys
from pathlib import Path

from ghc_gym.machine import limit_threads
from ghc_gym.training.config import parse_kwargs
from ghc_gym.training.evaluate import evaluate


def main(argv: list[str] | None = None) -> int:
    """Run the search; the exit status is 0."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", required=True, help="a ghc_gym env id")
    parser.add_argument("--env-kwargs", default=None, help="env keyword arguments (YAML/JSON)")
    parser.add_argument("--max-episode-steps", type=int, default=None, help="shorter episodes")
    parser.add_argument("--grid", default="0,0.25,0.5,0.75,1", help="values of each pairwise alpha")
    parser.add_argument("--episodes", type=int, default=2, help="episodes per candidate (default: 2)")
    parser.add_argument("--seed", type=int, default=500, help="first selection seed (default: 500)")
    parser.add_argument("--out", required=True, help="output folder")
    args = parser.parse_args(argv)
    limit_threads()
    try:
        values = [float(v) for v in args.grid.split(",")]
    except ValueError:
        raise SystemExit(f"--grid must be comma-separated numbers, got {args.grid!r}") from None
    if not values or any(not 0.0 <= v <= 1.0 for v in values):
        raise SystemExit(f"--grid values must lie in [0, 1], got {args.grid!r}")
    from ghc_gym.training.evaluate import make_env

    kwargs = parse_kwargs(args.env_kwargs)
    probe = make_env(args.env, kwargs, None)
    n = len(probe.unwrapped.task_names)
    probe.close()
    pairs = n * (n - 1) // 2
    grid = itertools.product(values, repeat=pairs)
    specs = ["alpha:" + ",".join(f"{v:g}" for v in combo) for combo in grid]
    rows = evaluate(
        specs,
        args.env,
        kwargs,
        episodes=args.episodes,
        seed=args.seed,
        max_episode_steps=args.max_episode_steps,
        out=args.out,
        figures=False,
        verbose=False,
    )
    ranked = sorted(rows, key=lambda r: -r["return"])
    summary = {"grid": values, "episodes": args.episodes, "seed": args.seed, "ranked": ranked[:10]}
    Path(args.out, "best.json").write_text(json.dumps(summary, indent=2))
    for row in ranked[:5]:
        print(f"{row['policy']:>24s}  {row['return']:10.1f}")
    print(f"best: {ranked[0]['policy']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
