r"""The action-space study's tuning at a glance: each layer's best trial, one table.

Reads ``<tuning>/<layer>.json`` (written by ``agents/tune_layer.py``) for every layer present and
writes ``<tuning>/summary.md``: trials run (complete, pruned), the best score on the selection
seeds, the settings of the best trial, and the compute spent.

Usage::

    python agents/tuning_table.py --tuning agents/results/action_spaces/tuning/ghc_gym-KukaObstacle-v2
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

#: The order of the rows.
LAYERS = ("hierarchies", "task_target", "joint_target", "torque")
#: The settings every layer has, then the layers' own.
COMMON = ("rate", "learning_rate", "ent_coef", "n_steps", "batch_size", "horizon")


def _fmt(value: object) -> str:
    return f"{value:.3g}" if isinstance(value, float) else str(value)


def summary(tuning: Path) -> str:
    """The Markdown table of the layers' tunings under ``tuning``."""
    lines = [
        "| layer | trials (complete / pruned) | best score | decision rate [Hz] | PPO: lr, ent_coef, "
        "n_steps, batch, horizon [s] | the layer's own | compute [min] |",
        "|---|---|---|---|---|---|---|",
    ]
    env, steps, seeds = "", 0, []
    for layer in LAYERS:
        path = tuning / f"{layer}.json"
        if not path.is_file():
            continue
        data = json.loads(path.read_text())
        env, steps, seeds = data["env"], data["steps"], data["selection_seeds"]
        trials = data["trials"]
        complete = sum(t["state"] == "complete" for t in trials)
        pruned = sum(t["state"] == "pruned" for t in trials)
        wall = sum(t["wall_time"] or 0.0 for t in trials) / 60.0
        best = data.get("best")
        if not best:
            lines.append(f"| {layer} | {complete} / {pruned} | none yet | | | | {wall:.0f} |")
            continue
        p = best["params"]
        ppo = ", ".join(_fmt(p[k]) for k in COMMON[1:])
        own = ", ".join(f"{k} {_fmt(v)}" for k, v in sorted(p.items()) if k not in COMMON) or "-"
        cells = [
            layer,
            f"{complete} / {pruned}",
            f"{best['score']:.1f}",
            str(p["rate"]),
            ppo,
            own,
            f"{wall:.0f}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    head = [
        f"# PPO tuning per action layer on {env}",
        "",
        f"Optuna (TPE sampler, median pruner), trials of {steps} env steps scored on the selection seeds "
        f"{seeds} (return, rewards per 0.1 s; higher is better); a layer's own table has every trial.",
        "",
    ]
    return "\n".join(head + lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write ``summary.md``."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--tuning", type=Path, default=Path("agents/results/action_spaces/tuning/ghc_gym-KukaObstacle-v2")
    )
    args = parser.parse_args(argv)
    text = summary(args.tuning)
    (args.tuning / "summary.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
