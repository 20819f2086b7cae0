"""One learned row over more training seeds than a single evaluation holds.

When some seeds' models were not kept, their held-out episode returns survive only in an earlier
``results.json``. This script joins them with a new evaluation of the other seeds into one score
matrix (training seeds x the same held-out episodes) and writes its IQM, 95 % stratified-bootstrap
interval and verdicts (``ghc_gym.training.statistics``). A seed present in both files is checked to
have the same returns in both (the code plays it as it did), and is taken once.

Example::

    python agents/merge_seeds.py --env ghc_gym/KukaObstacle-v2 \
        --stored agents/results/v2/KukaObstacle-v2/results.json \
        --stored-spec "sb3:agents/logs/v2/ppo/ghc_gym-KukaObstacle-v2_*" --stored-seeds 0 1 2 \
        --new agents/results/v2/KukaObstacle-v2/seeds_2-4/results.json \
        --new-spec "sb3:agents/results/v2/runs/ppo/ghc_gym-KukaObstacle-v2_[345]" --new-seeds 2 3 4 \
        --out agents/results/v2/KukaObstacle-v2/five_seeds.md
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from ghc_gym.training.statistics import beats, probability_of_improvement, summarize, within


def main(argv: list[str] | None = None) -> int:
    """Write the merged row; the exit status is 1 if a shared seed's returns differ."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", required=True)
    parser.add_argument("--stored", required=True, help="the earlier results.json")
    parser.add_argument("--stored-spec", required=True, help="the learned policy's spec in it")
    parser.add_argument("--stored-seeds", type=int, nargs="+", required=True, help="its training seeds")
    parser.add_argument("--new", required=True, help="the new results.json")
    parser.add_argument("--new-spec", required=True)
    parser.add_argument("--new-seeds", type=int, nargs="+", required=True)
    parser.add_argument("--out", required=True, help="the Markdown file to write")
    args = parser.parse_args(argv)
    stored, new = json.loads(Path(args.stored).read_text()), json.loads(Path(args.new).read_text())
    if stored["seeds"] != new["seeds"]:
        raise SystemExit(f"the two evaluations used other episodes: {stored['seeds']} and {new['seeds']}")
    old_rows = dict(zip(args.stored_seeds, stored["episode_returns"][args.stored_spec], strict=True))
    new_rows = dict(zip(args.new_seeds, new["episode_returns"][args.new_spec], strict=True))
    lines = [f"# `{args.env}`: the learned row over training seeds {sorted({*old_rows, *new_rows})}", ""]
    for seed in sorted(set(old_rows) & set(new_rows)):
        same = np.array_equal(old_rows[seed], new_rows[seed])
        verdict = "identical" if same else "DIFFERENT"
        lines.append(f"Seed {seed} is in both evaluations; its returns are {verdict}.")
        if not same:
            print("\n".join(lines), file=sys.stderr)
            return 1
    merged = {**old_rows, **new_rows}
    scores = np.array([merged[s] for s in sorted(merged)])
    learned = summarize(scores)
    rows = {r["policy"]: r for r in stored["results"]}
    returns = stored["episode_returns"]
    baseline = {s: summarize(np.array(returns[s])) for s in rows if not s.startswith("sb3:")}
    best_fixed = max((s for s in baseline if s.startswith("fixed:")), key=lambda s: baseline[s].iqm)
    rule = next(s for s in rows if s.startswith("scripted"))
    lines += [
        "",
        f"Held-out seeds {new['seeds'][0]}-{new['seeds'][-1]}; training seeds "
        f"{sorted(old_rows.keys() - new_rows.keys())} from `{args.stored}`, the others from `{args.new}`.",
        "",
        "| policy | training seeds | IQM | 95 % interval | mean return per seed |",
        "|---|---|---|---|---|",
        f"| learned | {scores.shape[0]} | {learned.iqm:.1f} | [{learned.low:.1f}, {learned.high:.1f}] | "
        + ", ".join(f"{np.mean(merged[s]):.1f}" for s in sorted(merged))
        + " |",
        f"| `{rule}` (tuned rule) | | {baseline[rule].iqm:.1f} | | |",
        f"| `{best_fixed}` (best fixed order) | | {baseline[best_fixed].iqm:.1f} | | |",
        "",
    ]
    for name, spec in (("the tuned rule", rule), ("the best fixed order", best_fixed)):
        other = baseline[spec].iqm
        poi = probability_of_improvement(scores, np.array(stored["episode_returns"][spec]))
        lines.append(
            f"- Against {name}: beats {beats(learned, other)}, within 5 % {within(learned.iqm, other)}, "
            f"probability of improvement {poi:.2f}."
        )
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
