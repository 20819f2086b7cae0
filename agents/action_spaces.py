r"""The action-space study: every layer's policies and the rules under mismatch, noise and delay.

One factor at a time. Evaluates the given policy specs on held-out seeds under each condition
(:func:`ghc_gym.training.evaluate.evaluate_conditions`), writes
``<out>/conditions.{csv,json,md}``, a compact ``<out>/summary.md`` (:func:`summary_table`) and one
evaluation folder per condition, and plots the return
(IQM) and the velocity-bound violations against the mass mismatch per policy
(``<out>/mass_mismatch.png``).

Usage::

    python agents/action_spaces.py --env ghc_gym/KukaObstacle-v2 \\
        --out agents/results/action_spaces/KukaObstacle-v2 \\
        --policy sb3:RUN_DIR ... --policy scripted:near=0.2 --policy "fixed:2>1>3"
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ghc_gym.machine import limit_threads  # noqa: E402
from ghc_gym.training.evaluate import evaluate_conditions, parse_condition  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import action_space_table  # noqa: E402  (agents/action_space_table.py: the layer of a run's spec)

#: One factor at a time (the study's conditions).
CONDITIONS = [
    "nominal",
    "mass_mismatch=0.1",
    "mass_mismatch=0.2",
    "mass_mismatch=0.3",
    "q_noise=0.001,v_noise=0.01",
    "delay=0.001",
    "delay=0.005",
]


def short_label(spec: str) -> str:
    """A legend label: ``PPO (torque)`` for a run of a layer (``.../<layer>/ppo/...``).

    A run under ``.../<group>_randomised/`` gets ``, randomised``; another run is
    ``PPO (hierarchies)``; the rest keep their spec.
    """
    if not spec.startswith("sb3:"):
        return spec
    layer, randomised = run_kind(spec)
    return f"PPO ({layer}{', randomised' if randomised else ''})"


def run_kind(spec: str) -> tuple[str, bool]:
    """``(layer, randomised)`` of a run's spec: a run outside the layers' folders is a hierarchy run.

    A run under ``.../<group>_randomised/`` was trained with randomisation.
    """
    layer = action_space_table.layer_of(spec) or "hierarchies"
    return layer, any(p.endswith("_randomised") for p in spec.split("/"))


#: One colour per action layer (the rule and the fixed orders in greys).
LAYER_COLOURS = {
    "hierarchies": "tab:blue",
    "task_target": "tab:orange",
    "joint_target": "tab:green",
    "torque": "tab:red",
}


def line_style(policy: str, index: int) -> dict:
    """Matplotlib style of one policy's line: colour by layer, dashed if trained randomised."""
    if policy.startswith("sb3:"):
        layer, randomised = run_kind(policy)
        return {"color": LAYER_COLOURS.get(layer, "tab:purple"), "ls": "--" if randomised else "-"}
    if policy.startswith("scripted"):
        return {"color": "black", "ls": "-."}
    return {"color": str(0.35 + 0.15 * (index % 3)), "ls": ":"}


def plot_mass_mismatch(rows: list[dict], path: Path, title: str = "") -> None:
    """Return IQM and velocity violations against the mass mismatch, one line per policy.

    The return axis is symmetric-logarithmic (linear within 100 of zero), so that policies whose
    episodes all end early (about -12,000) and the best ones (a few hundred) share one figure.
    """
    policies = list(dict.fromkeys(r["policy"] for r in rows))
    fig, (ax_r, ax_v) = plt.subplots(1, 2, figsize=(11, 5.2))
    fixed = 0
    for policy in policies:
        points = []
        for r in rows:
            if r["policy"] != policy:
                continue
            label = r["condition"]
            if label == "nominal":
                points.append((0.0, r))
            elif label.startswith("mass_mismatch=") and "," not in label:
                points.append((float(label.split("=")[1]), r))
        points.sort(key=lambda p: p[0])
        if not points:
            continue
        style = line_style(policy, fixed)
        fixed += policy.startswith("fixed:")
        x = [100 * p[0] for p in points]
        for ax, key in ((ax_r, "iqm"), (ax_v, "velocity_violations")):
            ax.plot(x, [p[1][key] for p in points], marker="o", label=short_label(policy), **style)
    ax_r.set_yscale("symlog", linthresh=100.0)
    low = min(r["iqm"] for r in rows)
    ticks = [t for t in (-20000, -10000, -5000, -2000, -1000, -500, -300, -200, -100) if t >= 1.5 * low]
    ax_r.set_yticks(ticks, [f"{t:,}" for t in ticks])
    ax_r.set_xlabel("mass and inertia mismatch m [%] (factor in [1 - m, 1 + m])")
    ax_r.set_ylabel("return, IQM over episodes [-] (symlog)")
    ax_r.set_title("return under mass mismatch")
    ax_v.set_xlabel("mass and inertia mismatch m [%] (factor in [1 - m, 1 + m])")
    ax_v.set_ylabel("control ticks above v_max per episode [-]")
    ax_v.set_title("velocity-bound violations")
    for ax in (ax_r, ax_v):
        ax.grid(alpha=0.3)
    handles, labels = ax_r.get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, frameon=False)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.15, 1, 1))
    fig.savefig(path, dpi=120)
    plt.close(fig)


def summary_table(rows: list[dict]) -> str:
    """A Markdown table: one row per condition, one column per policy.

    Each cell: the return IQM, then in brackets the control ticks per episode above ``v_max``,
    the steps per episode with a collision and the share of episodes ended early.
    """
    policies = list(dict.fromkeys(r["policy"] for r in rows))
    conditions = list(dict.fromkeys(r["condition"] for r in rows))
    cell = {(r["condition"], r["policy"]): r for r in rows}
    lines = [
        "| condition | " + " | ".join(short_label(p) for p in policies) + " |",
        "|---" * (len(policies) + 1) + "|",
    ]
    for condition in conditions:
        cells = []
        for policy in policies:
            r = cell.get((condition, policy))
            if r is None:
                cells.append("")
                continue
            collisions = r.get("collisions", "")
            collisions = f"{collisions:.1f}" if isinstance(collisions, (int, float)) else "-"
            ended = 100 * r["ended_early"]
            cells.append(f"{r['iqm']:,.0f} ({r['velocity_violations']:.0f}; {collisions}; {ended:.0f} %)")
        lines.append(f"| {condition} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def figure_title(args: argparse.Namespace) -> str:
    """The figure's title: the env, its arguments and the held-out episodes."""
    return f"{args.env} {json.dumps(args.env_kwargs)}: {args.episodes} episodes from seed {args.seed}"


def main() -> int:
    """Run the study's evaluation (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", required=True, help="env id of the deterministic policies")
    parser.add_argument("--policy", action="append", required=True, metavar="SPEC")
    parser.add_argument("--condition", action="append", default=None, help="default: the study's list")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=1000, help="first held-out seed")
    parser.add_argument("--out", required=True)
    parser.add_argument(
        "--env-kwargs",
        type=json.loads,
        default={},
        help="JSON env arguments of the rules and fixed orders (and added to the runs' set-ups), "
        'e.g. \'{"preset": "real"}\' (default: the registered set-up)',
    )
    parser.add_argument(
        "--replot", action="store_true", help="only redraw the figure and summary from <out>/conditions.json"
    )
    args = parser.parse_args()
    out = Path(args.out)
    if args.replot:
        rows = json.loads((out / "conditions.json").read_text())["results"]
        plot_mass_mismatch(rows, out / "mass_mismatch.png", figure_title(args))
        (out / "summary.md").write_text(summary_table(rows))
        return 0
    limit_threads()
    conditions = [parse_condition(c) for c in (args.condition or CONDITIONS)]
    rows = evaluate_conditions(
        args.policy,
        conditions,
        out=out,
        env_id=args.env,
        env_kwargs=args.env_kwargs,  # the rules' and fixed orders' set-up; runs keep their own too
        episodes=args.episodes,
        seed=args.seed,
        figures=False,
    )
    plot_mass_mismatch(rows, out / "mass_mismatch.png", figure_title(args))
    (out / "summary.md").write_text(summary_table(rows))
    command = {
        "env": args.env,
        "env_kwargs": args.env_kwargs,
        "policies": args.policy,
        "conditions": args.condition or CONDITIONS,
        "episodes": args.episodes,
        "seed": args.seed,
    }
    (out / "command.json").write_text(json.dumps(command, indent=2))
    print(f"wrote {out}/conditions.md and {out}/mass_mismatch.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
