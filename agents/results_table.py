"""The results tables of the learning set-ups, from the evaluations in ``agents/results/v2/``.

For every ``<EnvName>/results.json`` written by ``agents/scripts/evaluate.sh`` (held-out seeds
1000-1009), the env's best constant non-strict priority where ``grid/<EnvName>/held_out/`` holds
its held-out evaluation, and the learned rows of later evaluations on the same episodes
(``<EnvName>/extra_*/results.json``, for algorithms trained after the first table): one row per
policy with its IQM and 95 % stratified-bootstrap interval, mean return, joint jerk and torque
variation per episode (over every control tick), then the verdicts of the statistics protocol
(``ghc_gym.training.statistics``): does each learned policy beat the best fixed order, the tuned
rule and the best non-strict priority, is it within 5 % of them, the probability of improvement
over each (paired per episode), and its jerk against the rule's. The file opens with the
targets (``TARGETS``): per learned policy, which of the set-up's targets it meets.
Writes ``agents/results/v2/tables.md`` and prints it.

Example::

    python agents/results_table.py
"""

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ghc_gym.training.expected_priorities import is_expected_spec
from ghc_gym.training.statistics import (
    Summary,
    beats,
    probability_of_improvement,
    score_matrix,
    summarize,
    within,
)


def _learned(spec: str) -> bool:
    """Whether a spec is a learned policy: a model's own choices, its expected priorities, a profile."""
    return spec.startswith(("sb3:", "cmaes:")) or is_expected_spec(spec)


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
            if _learned(spec):
                rows[spec] = r
                returns[spec] = other["episode_returns"][spec]
            elif spec in table["episode_returns"] and not np.allclose(
                other["episode_returns"][spec], table["episode_returns"][spec], rtol=1e-9
            ):
                raise SystemExit(f"{spec} has other returns in {extra} than in {path}")
    return rows, returns


# What each learning set-up asks of a learned policy (the targets of the results table): where the
# rule is a heuristic (a distance threshold) a learned policy should beat it; where the rule is
# optimal by construction (it reads the phase the reward follows) it should come within 5 % of it;
# on KukaForce-v2, whose best fixed order is hard to improve on, within 5 % of that order.
HEURISTIC, OPTIMAL, NEAR_FIXED = "heuristic rule", "rule optimal by construction", "best fixed order to match"
TARGETS: dict[str, str] = {
    "ghc_gym/KukaObstacle-v2": HEURISTIC,
    "ghc_gym/KukaCrossing-v1": HEURISTIC,
    "ghc_gym/KukaPrioritySwitch-v2": OPTIMAL,
    "ghc_gym/KukaPrioritySwitchRandom-v1": OPTIMAL,
    "ghc_gym/KukaLemniscate-v2": OPTIMAL,
    "ghc_gym/KukaForce-v2": NEAR_FIXED,
}
JERK_LIMIT = 1.5  # a learned policy that beats the rule may have at most this times the rule's jerk


@dataclass
class EnvRows:
    """One env's evaluated rows: returns, summaries and the baselines the verdicts compare with."""

    table: dict
    rows: dict[str, dict]
    scores: dict[str, np.ndarray]
    summaries: dict[str, Summary]
    learned: list[str]
    best_fixed: str | None
    rule: str | None
    non_strict: str | None


def env_rows(path: Path) -> EnvRows:
    """The rows of one env's evaluation, its ``extra_*`` evaluations and its best non-strict priority."""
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
    fixed = [s for s in rows if s.startswith("fixed:")]
    return EnvRows(
        table=table,
        rows=rows,
        scores=scores,
        summaries=summaries,
        learned=[s for s in rows if _learned(s)],
        best_fixed=max(fixed, key=lambda s: summaries[s].iqm) if fixed else None,
        rule=next((s for s in rows if s.startswith("scripted")), None),
        non_strict=non_strict,
    )


def env_table(e: EnvRows) -> str:
    """The Markdown section of one env's evaluation (and of its ``extra_*`` evaluations)."""
    table, rows, summaries, scores = e.table, e.rows, e.summaries, e.scores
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
            if spec == e.best_fixed
            else " (best constant non-strict)"
            if spec == e.non_strict
            else ""
        )
        lines.append(
            f"| `{spec}`{mark} | {s.seeds} | {_fmt(s.iqm)} | {interval} | {_fmt(r['return'])} | "
            f"{_fmt(r['jerk'])} | {_fmt(r.get('torque_variation', float('nan')))} | {r.get('setup', '')} |"
        )
    lines.append("")
    for spec in e.learned:
        s = summaries[spec]
        verdicts = []
        others = (
            ("best fixed order", e.best_fixed),
            ("tuned rule", e.rule),
            ("best non-strict", e.non_strict),
        )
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
        if e.rule is not None:
            ratio = rows[spec]["jerk"] / rows[e.rule]["jerk"]
            verdicts.append(f"jerk {ratio:.2f}x the rule's")
        lines.append(f"- `{spec}`: " + "; ".join(verdicts) + ".")
    return "\n".join(lines) + "\n"


def _gap(s: Summary, other: float) -> str:
    """``s``'s IQM relative to ``other`` (an IQM), signed, in percent."""
    return f"{(s.iqm - other) / abs(other):+.0%}"


def _beats_cell(s: Summary, other: float) -> tuple[str, bool]:
    """Whether ``s`` beats ``other`` (an IQM), as a table cell and a flag; one seed cannot."""
    gap = _gap(s, other)
    if s.low is None:
        return f"no interval ({gap})", False
    return (f"beats ({gap})", True) if beats(s, other) else (f"does not beat ({gap})", False)


def _within_cell(s: Summary, other: float) -> tuple[str, bool]:
    """Whether ``s`` is within 5 % of ``other`` (an IQM), as a table cell and a flag."""
    gap = _gap(s, other)
    return (f"within 5 % ({gap})", True) if within(s.iqm, other) else (f"not within 5 % ({gap})", False)


# Per kind of set-up, the test against the best fixed order, the rule and the best non-strict
# priority (None: not a target there).
_TESTS = {
    HEURISTIC: (_beats_cell, _beats_cell, _beats_cell),
    OPTIMAL: (_beats_cell, _within_cell, _beats_cell),
    NEAR_FIXED: (_within_cell, None, None),
}


def target_rows(e: EnvRows) -> list[str]:
    """The targets table's rows of one env: per learned policy, each target and whether it is met.

    The targets (``TARGETS``): against the best fixed order "beats" (within 5 % on KukaForce-v2);
    against the rule "beats" where it is a heuristic, "within 5 %" where it is optimal by
    construction (KukaForce-v2: not a target); against the best constant non-strict priority
    "beats" (not a target on KukaForce-v2); joint jerk at most ``JERK_LIMIT`` times the rule's
    wherever the policy beats the rule. An env without a target entry has no rows.
    """
    kind = TARGETS.get(e.table["env_id"])
    if kind is None:
        return []
    lines = []
    for spec in e.learned:
        s = e.summaries[spec]
        cells, met = [], []
        fixed_test, rule_test, non_strict_test = _TESTS[kind]
        for name, other, test in (
            ("best fixed order", e.best_fixed, fixed_test),
            ("rule", e.rule, rule_test),
            ("best non-strict", e.non_strict, non_strict_test),
        ):
            if test is None:
                cells.append("not a target")
            elif other is None:
                cells.append(f"no {name} evaluated")
                met.append(False)
            else:
                cell, ok = test(s, e.summaries[other].iqm)
                cells.append(cell)
                met.append(ok)
        if e.rule is None:
            cells.append("no rule evaluated")
            met.append(False)
        else:
            ratio = e.rows[spec]["jerk"] / e.rows[e.rule]["jerk"]
            if s.low is not None and beats(s, e.summaries[e.rule].iqm):
                ok = ratio <= JERK_LIMIT
                cells.append(f"{ratio:.2f}x ({'met' if ok else 'not met'})")
                met.append(ok)
            else:
                cells.append(f"{ratio:.2f}x (not a target: does not beat the rule)")
        verdict = "yes" if all(met) else "no"
        head = f"| `{e.table['env_id']}` | `{spec}` | {s.seeds} | "
        lines.append(head + " | ".join(cells) + f" | {verdict} |")
    return lines


def targets_table(envs: list[EnvRows]) -> str:
    """The Markdown section that says, per env and learned policy, which targets are met."""
    lines = [
        "## Targets",
        "",
        "Per learned policy (IQM against the baselines' IQM, gap in parentheses): the best fixed",
        "order beaten (KukaForce-v2: within 5 % of it); the rule beaten where it is a heuristic",
        "(KukaObstacle-v2, KukaCrossing-v1), within 5 % where it is optimal by construction (the switch",
        "and lemniscate envs); the best constant non-strict priority beaten; joint jerk at most",
        f"{JERK_LIMIT}x the rule's wherever the rule is beaten. A one-seed row has no interval, so it beats",
        "nothing.",
        "",
        "| env | policy | seeds | best fixed order | rule | best non-strict | jerk / rule's | all met |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for e in envs:
        lines.extend(target_rows(e))
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write the tables; the exit status is 0."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", default="agents/results/v2", help="folder of the evaluations")
    parser.add_argument("--out", default=None, help="Markdown file (default: RESULTS/tables.md)")
    args = parser.parse_args(argv)
    root = Path(args.results)
    paths = [p for p in sorted(root.glob("*/results.json")) if p.parent.name != "rules"]
    envs = [env_rows(p) for p in paths]  # each env's rows and bootstraps, once for both parts
    sections = [targets_table(envs)] + [env_table(e) for e in envs]
    text = "# Results of the learning set-ups (generated by agents/results_table.py)\n\n" + "\n".join(
        sections
    )
    out = Path(args.out) if args.out else root / "tables.md"
    out.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
