"""Tune the scripted rules' thresholds on selection seeds, in the env's own action layer.

Each rule (``scripted_hierarchy``) is played through the same action layer and eq. 15 transition
as the learned policies (the registered set-up of the id), for every threshold of a grid, on
``--episodes`` episodes from ``--seed`` (default 500: seeds the held-out tables, 1000 on, never
use). The table of each env goes to ``<out>/<EnvName>/`` (``ghc-gym evaluate``'s files) and the
best threshold of each to ``<out>/tuned_rules.json``, which the results tables use, with the share
of the rule's mean return that the torque-rate term takes (the weight is chosen so that it stays
below 2 %). The rules without a threshold are played as they are, for that share.

Example::

    python agents/tune_rules.py --out agents/results/v2/rules --episodes 20
"""

import argparse
import json
import sys
from pathlib import Path

import gymnasium as gym

import ghc_gym  # noqa: F401
from ghc_gym.machine import limit_threads
from ghc_gym.training.evaluate import evaluate
from ghc_gym.training.statistics import iqm

#: env id -> (rule parameter, grid): the rules whose thresholds are heuristics; the rules of the
#: other learning ids (the phases' reward weights in order) have none, and are played as they are.
GRIDS = {
    "ghc_gym/KukaObstacle-v2": ("near", [0.15, 0.2, 0.25, 0.3, 0.35]),
    "ghc_gym/KukaCrossing-v1": ("near", [0.2, 0.25, 0.3, 0.35, 0.4]),
    "ghc_gym/KukaForce-v2": ("switch_time", [0.0, 0.25, 0.5, 1.0, 2.0]),
    "ghc_gym/KukaPrioritySwitch-v2": (None, []),
    "ghc_gym/KukaPrioritySwitchRandom-v1": (None, []),
    "ghc_gym/KukaLemniscate-v2": (None, []),
}


def main(argv: list[str] | None = None) -> int:
    """Run the grids; the exit status is 0."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", action="append", choices=sorted(GRIDS), help="env ids (default: all)")
    parser.add_argument("--episodes", type=int, default=20, help="episodes per threshold (default: 20)")
    parser.add_argument("--seed", type=int, default=500, help="first selection seed (default: 500)")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument(
        "--reuse", action="store_true", help="read an env's table if it holds these specs and seeds already"
    )
    args = parser.parse_args(argv)
    limit_threads()
    out = Path(args.out)
    summary_path = out / "tuned_rules.json"
    tuned = json.loads(summary_path.read_text()) if summary_path.is_file() else {}
    for env_id in args.env or sorted(GRIDS):
        name, grid = GRIDS[env_id]
        specs = [f"scripted:{name}={value:g}" for value in grid] if name else ["scripted"]
        folder = out / env_id.split("/")[-1]
        seeds = list(range(args.seed, args.seed + args.episodes))
        table = (
            json.loads((folder / "results.json").read_text()) if (folder / "results.json").is_file() else {}
        )
        if not (args.reuse and table.get("seeds") == seeds and set(specs) <= set(table["episode_returns"])):
            evaluate(specs, env_id, episodes=args.episodes, seed=args.seed, out=folder, figures=False)
            table = json.loads((folder / "results.json").read_text())
        scores = {spec: iqm(table["episode_returns"][spec]) for spec in specs}
        best = max(scores, key=scores.get)
        row = next(r for r in table["results"] if r["policy"] == best)
        weight = gym.spec(env_id).kwargs["torque_rate_weight"]
        tuned[env_id] = {
            "spec": best,
            "parameter": name,
            "value": float(best.split("=")[1]) if name else None,
            "selection_iqm": scores[best],
            "grid_iqm": scores,
            "seeds": table["seeds"],
            # what the torque-rate term takes of the rule's mean return
            "torque_rate_share": weight * row["torque_variation"] / abs(row["return"]),
        }
        last = args.seed + args.episodes - 1
        print(f"{env_id}: {best} (IQM {scores[best]:.1f} on seeds {args.seed}-{last})")
        summary_path.parent.mkdir(parents=True, exist_ok=True)
        summary_path.write_text(json.dumps(tuned, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
