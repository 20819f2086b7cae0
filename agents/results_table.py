"""The results tables of the learning set-ups, from the evaluations in ``agents/results/v2/``.

For every ``<EnvName>/results.json`` written by ``agents/scripts/evaluate.sh`` (held-out seeds
1000-1009), the env's best constant non-strict priority where ``grid/<EnvName>/held_out/`` holds
its held-out evaluation, and the learned rows of later evaluations on the same episodes
(``<EnvName>/extra_*/results.json``, for algorithms trained after the first table): one row per
policy with its IQM and 95 % stratified-bootstrap interval, mean return, joint jerk and torque
variation per episode (over every control tick), then the verdicts of the statistics protocol
(``ghc_gym.training.statistics``): does each learned policy beat the best fixed order, the tuned
rule and the best non-strict priority, is it within 5 % of them, the probability of improvement
over each (paired per episode), and its jerk against the rule's.
Writes ``agents/results/v2/tables.md`` and prints it.

Example::

    python agents/results_table.py
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from ghc_gym.training.statistics import beats, probability_of_improvement, score_matrix, summarize, within


def _fmt(x: float) -> str:
    return f"{x:.4g}" if abs(x) < 1e4 else f"{x:.3e}"


def _non_strict(path: Path, table: dict) -> dict | None:
    """The held-out evaluation of the env's best constant non-strict priority, if there is one.

    ``grid/<EnvName>/held_out/results.json`` (``agents/search_alpha.py``'s best, played through the
    continuous priority layer on the same held-out seeds).
    """
    held_out = path.parent.parent / "grid" / path.parent.name / "held_out" / "results.json"
    if not held_out.is_file():
        return None
    other = json.loads(held_out.read_text())
    if other["seeds"] != table["seeds"]:
        raise SystemExit(f"{held_out} holds other episodes than {path}")
    return other


def _extra_rows(path: Path, table: dict) -> tuple[dict, dict]:
    """Learned rows of later evaluations beside ``path`` (``extra_*/results.json``), on its episodes.

    Each must hold the same held-out seeds and env kwargs; a baseline it shares with ``path`` must
    have the same returns (the same code plays it the same way), which shows both evaluations
    comparable.
    """
    rows, returns = {}, {}
    for extra in sorted(path.parent.glob("extra_*/results.json")):
        other = json.loads(extra.read_text())
        if other["seeds"] != table["seeds"] or other["env_kwargs"] != table["env_kwargs"]:
            raise SystemExit(f"{extra} holds other episodes or env kwargs than {path}")
        for r in other["results"]:
            spec = r["policy"]
            if spec.startswith(("sb3:", "cmaes:")):
                rows[spec] = r
                returns[spec] = other["episode_returns"][spec]
            elif spec in table["episode_returns"] and not np.allclose(
                other["episode_returns"][spec], table["episode_returns"][spec], rtol=1e-9
            ):
                raise SystemExit(f"{spec} has other returns in {extra} than in {path}")
    return rows, returns


def env_table(path: Path) -> str:
    """The Markdown section of one env's evaluation (and of its ``extra_*`` evaluations)."""
    table = json.loads(path.read_text())
    rows = {r["policy"]: r for r in table["results"]}
    returns = dict(table["episode_returns"])
    extra_rows, extra_returns = _extra_rows(path, table)
    rows.update(extra_rows)
    returns.update(extra_returns)
    grid = _non_strict(path, table)
    non_strict = None
    if grid is not None:
        (row,) = grid["results"]
        non_strict = row["policy"]
        rows[non_strict] = {**row, "setup": f"env kwargs {grid['env_kwargs']}"}
        returns[non_strict] = grid["episode_returns"][non_strict]
    scores = {spec: score_matrix(returns[spec]) for spec in rows}
    summaries = {spec: summarize(s) for spec, s in scores.items()}
    learned = [s for s in rows if s.startswith(("sb3:", "cmaes:"))]
    fixed = [s for s in rows if s.startswith("fixed:")]
    rule = next((s for s in rows if s.startswith("scripted")), None)
    best_fixed = max(fixed, key=lambda s: summaries[s].iqm) if fixed else None
    lines = [
        f"## `{table['env_id']}`",
        "",
        f"Held-out seeds {table['seeds'][0]}-{table['seeds'][-1]}; env kwargs `{table['env_kwargs']}`.",
        "",
        "| policy | seeds | IQM | 95 % interval | mean return | jerk [rad/s^2] | torque variation | setup |",
        "|---|---|---|---|---|---|---|---|",
    ]
    order = sorted(rows, key=lambda s: -summaries[s].iqm)
    for spec in order:
        r, s = rows[spec], summaries[spec]
        interval = f"[{_fmt(s.low)}, {_fmt(s.high)}]" if s.low is not None else ""
        mark = (
            " (best fixed)"
            if spec == best_fixed
            else " (best constant non-strict)"
            if spec == non_strict
            else ""
        )
        lines.append(
            f"| `{spec}`{mark} | {s.seeds} | {_fmt(s.iqm)} | {interval} | {_fmt(r['return'])} | "
            f"{_fmt(r['jerk'])} | {_fmt(r.get('torque_variation', float('nan')))} | {r.get('setup', '')} |"
        )
    lines.append("")
    for spec in learned:
        s = summaries[spec]
        verdicts = []
        others = (("best fixed order", best_fixed), ("tuned rule", rule), ("best non-strict", non_strict))
        for name, other in others:
            if other is None:
                continue
            o = summaries[other].iqm
            if s.low is not None:
                verdict = "beats" if beats(s, o) else "does not beat"
            else:
                verdict = "no interval (one training seed) against"
            poi = probability_of_improvement(scores[spec], scores[other])
            close = "within 5 %" if within(s.iqm, o) else "not within 5 %"
            verdicts.append(
                f"{verdict} the {name} `{other}` (IQM {_fmt(o)}; {close}; P(improvement) {poi:.2f})"
            )
        if rule is not None:
            ratio = rows[spec]["jerk"] / rows[rule]["jerk"]
            verdicts.append(f"jerk {ratio:.2f}x the rule's")
        lines.append(f"- `{spec}`: " + "; ".join(verdicts) + ".")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write the tables; the exit status is 0."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", default="agents/results/v2", help="folder of the evaluations")
    parser.add_argument("--out", default=None, help="Markdown file (default: RESULTS/tables.md)")
    args = parser.parse_args(argv)
    root = Path(args.results)
    sections = [env_table(p) for p in sorted(root.glob("*/results.json")) if p.parent.name != "rules"]
    text = "# Results of the learning set-ups (generated by agents/results_table.py)\n\n" + "\n".join(
        sections
    )
    out = Path(args.out) if args.out else root / "tables.md"
    out.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
