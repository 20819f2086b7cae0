r"""The action-space study's tables: every layer's PPO against the rule and the best fixed orders.

Reads, per env, the held-out evaluation ``<results>/<EnvName>/results.json`` (written by
``ghc-gym evaluate`` in ``agents/scripts/action_space_study.sh evaluate``) and the learning curves
``<results>/<EnvName>/curves_<EnvName>.json`` (``agents/action_space_curves.py``), and writes
``<results>/tables.md``: per env, one row per policy with

- the return's IQM and 95 % stratified-bootstrap interval (``ghc_gym.training.statistics``),
- the share of episodes ended early, and per episode: the control ticks above ``v_max``, outside
  the position range and at the torque bound, the seconds in collision, the energy and the joint
  jerk (both over every control tick), and the mean task errors,
- for each layer's runs, the env steps at which their mean evaluation curve first reaches the
  best fixed order's and the rule's held-out IQM, and that as a multiple of the priority layer's.

Usage::

    python agents/action_space_table.py --results agents/results/action_spaces/study
"""

from __future__ import annotations

import argparse
import functools
import json
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import ghc_gym  # noqa: F401  (registers the ids)
from ghc_gym.training.statistics import probability_of_improvement, score_matrix, summarize

#: The layer whose return the others are measured against.
PRIORITY_LAYER = "hierarchies"


def layer_of(spec: str) -> str | None:
    """The layer of an action-space run's spec (``sb3:.../action_spaces/.../<layer>/ppo/...``).

    None for every other spec (the learning table's runs, rules, fixed orders).
    """
    parts = spec.split("/")
    if not spec.startswith("sb3:") or "action_spaces" not in parts or "ppo" not in parts:
        return None
    at = parts.index("ppo")
    return parts[at - 1] if at > parts.index("action_spaces") + 1 else None


def best_distinct(iqms: dict[str, float], prefix: str, k: int) -> list[str]:
    """The ``k`` specs starting with ``prefix`` of highest IQM, one per distinct IQM.

    Fixed orders that differ only in tasks below an exact one score the same: one stands for them.
    """
    out, seen = [], set()
    for spec in sorted((s for s in iqms if s.startswith(prefix)), key=lambda s: -iqms[s]):
        if round(iqms[spec], 6) not in seen and len(out) < k:
            seen.add(round(iqms[spec], 6))
            out.append(spec)
    return out


def baseline_specs(iqms: dict[str, float]) -> list[str]:
    """The best fixed order, then the rules (``scripted``), of an evaluation's ``{spec: IQM}``."""
    return best_distinct(iqms, "fixed:", 1) + [s for s in iqms if s.startswith("scripted")]


def label(spec: str) -> str:
    """A row's name: ``PPO, torque`` for a study run, ``PPO, registered set-up`` for the learning table's."""
    layer = layer_of(spec)
    if layer is not None:
        return f"PPO, {layer}"
    if spec.startswith("sb3:"):
        return "PPO, hierarchies (registered set-up and ppo.yml)"
    return f"`{spec}`"


def steps_to_reach(curves: dict[str, list[dict[str, Any]]], layer: str, target: float) -> float | None:
    """The first evaluation step at which ``layer``'s mean curve over its seeds is >= ``target``.

    The seeds' curves are cut to the shortest. None if the curve never reaches it.
    """
    runs = curves[layer]
    n = min(len(r["steps"]) for r in runs)
    mean = np.mean([r["returns"][:n] for r in runs], axis=0)
    steps = np.asarray(runs[0]["steps"][:n], dtype=float)
    reached = np.flatnonzero(mean >= target)
    return float(steps[reached[0]]) if reached.size else None


def final_return(curves: dict[str, list[dict[str, Any]]], layer: str) -> float:
    """The mean over ``layer``'s seeds of their last evaluation return."""
    return float(np.mean([r["returns"][-1] for r in curves[layer]]))


def sample_efficiency(
    curves: dict[str, list[dict[str, Any]]], baselines: list[tuple[str, float]]
) -> list[str]:
    """Markdown lines: the env steps of each layer's mean evaluation curve to each baseline's IQM.

    With that as a multiple of the priority layer's steps to the same baseline.
    """
    lines = [
        "",
        "Env steps until the mean evaluation curve over a layer's seeds (the training's evaluations, "
        "every 25k steps, 5 episodes each) first reaches a baseline's held-out IQM, and as a multiple of the "
        f"{PRIORITY_LAYER} layer's:",
        "",
        "| layer | decision rate [Hz] | seeds | final evaluation return | "
        + " | ".join(f"steps to the {name} ({_fmt(value)}) | x" for name, value in baselines)
        + " |",
        "|---" * (4 + 2 * len(baselines)) + "|",
    ]
    for layer in sorted(curves):
        runs = curves[layer]
        budget = min(r["steps"][-1] for r in runs)
        cells = [layer, f"{runs[0]['decision_rate_hz']:g}", str(len(runs)), _fmt(final_return(curves, layer))]
        for _, value in baselines:
            steps = steps_to_reach(curves, layer, value)
            own = steps_to_reach(curves, PRIORITY_LAYER, value) if PRIORITY_LAYER in curves else None
            cells.append(_fmt(steps) if steps is not None else f"not in {budget:.0f}")
            if own is None:
                cells.append("-")
            elif steps is None:
                cells.append(f"> {budget / own:.1f}")
            else:
                cells.append(f"{steps / own:.2f}")
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def decision_period(env_id: str, env_kwargs: dict[str, Any]) -> float:
    """The decision period [s] of an env set-up (one env built per distinct set-up)."""
    return _decision_period(env_id, json.dumps(env_kwargs, sort_keys=True))


@functools.cache
def _decision_period(env_id: str, env_kwargs: str) -> float:
    env = gym.make(env_id, **json.loads(env_kwargs))
    try:
        return float(env.unwrapped.dt)
    finally:
        env.close()


def _fmt(x: float) -> str:
    return f"{x:.4g}" if abs(x) < 1e4 else f"{x:.0f}"


def env_section(folder: Path) -> str:
    """The Markdown section of one env's evaluation and curves."""
    table = json.loads((folder / "results.json").read_text())
    env_id = table["env_id"]
    rows = {r["policy"]: r for r in table["results"]}
    scores = {spec: score_matrix(table["episode_returns"][spec]) for spec in rows}
    summaries = {spec: summarize(s) for spec, s in scores.items()}
    curves_path = folder / f"curves_{folder.name}.json"
    curves = json.loads(curves_path.read_text()) if curves_path.is_file() else {}
    errors = [k for k in next(iter(rows.values())) if k.startswith("error_")]
    lines = [
        f"## `{env_id}`",
        "",
        f"Held-out seeds {table['seeds'][0]}-{table['seeds'][-1]} ({len(table['seeds'])} episodes per "
        "policy and training seed). Per episode: ticks (of the 250 Hz control) above `v_max`, outside "
        "`[q_min, q_max]` and at `tau_max`; seconds in collision; energy `sum |tau . v| dt` [J]; joint "
        "jerk over every control tick; task errors averaged over the episode's steps.",
        "",
        "| policy | seeds | IQM | 95 % interval | ended early | v > v_max | q out of range | at tau_max | "
        "collision [s] | energy [J] | jerk | " + " | ".join(e.removeprefix("error_") for e in errors) + " |",
        "|---" * (11 + len(errors)) + "|",
    ]
    priority = next((s for s in rows if layer_of(s) == PRIORITY_LAYER), None)
    for spec in sorted(rows, key=lambda s: -summaries[s].iqm):
        r, s = rows[spec], summaries[spec]
        setup = table["setups"][spec]
        period = decision_period(setup["env_id"], setup["env_kwargs"])
        interval = f"[{_fmt(s.low)}, {_fmt(s.high)}]" if s.low is not None else "-"
        cells = [
            label(spec),
            str(s.seeds),
            _fmt(s.iqm),
            interval,
            f"{100 * r['ended_early']:.0f} %",
            _fmt(r["velocity_violations"]),
            _fmt(r["position_violations"]),
            _fmt(r["saturated_ticks"]),
            _fmt(r["collisions"] * period),
            _fmt(r["energy"]),
            _fmt(r["jerk"]),
            *(_fmt(r[e]) for e in errors),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    if priority is not None:
        for spec in rows:
            layer = layer_of(spec)
            if layer is None or spec == priority:
                continue
            poi = probability_of_improvement(scores[priority], scores[spec])
            lines.append(f"- P(PPO, {PRIORITY_LAYER} > {label(spec)}) per held-out episode: {poi:.2f}.")
    iqms = {spec: summaries[spec].iqm for spec in rows}
    baselines = [  # (name, held-out IQM): the thresholds of the sample-efficiency table
        (
            f"best fixed order `{spec.removeprefix('fixed:')}`"
            if spec.startswith("fixed:")
            else f"rule `{spec}`",
            iqms[spec],
        )
        for spec in baseline_specs(iqms)
    ]
    if curves and baselines:
        lines += sample_efficiency(curves, baselines)
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write and print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", type=Path, default=Path("agents/results/action_spaces/study"))
    args = parser.parse_args(argv)
    folders = sorted(p.parent for p in args.results.glob("*/results.json"))
    if not folders:
        parser.error(f"no <EnvName>/results.json under {args.results}")
    text = "# The action-space study (generated by agents/action_space_table.py)\n\n" + "\n".join(
        env_section(f) for f in folders
    )
    (args.results / "tables.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
